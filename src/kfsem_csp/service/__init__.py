"""``kfsem serve``: the JSON API and the operator's console (the ``serve`` extra).

``api`` holds the route table, ``app`` builds the Starlette application over a model store
(:func:`~kfsem_csp.service.app.create_app`, :class:`~kfsem_csp.service.app.Settings`),
``pool`` runs each request in a warm worker process, ``work`` is what a request does there,
and ``openapi`` is the generated OpenAPI 3.1 document. ``docs/service.md`` describes it all.
Importing this package loads nothing; :mod:`~kfsem_csp.service.app` needs Starlette.
"""
