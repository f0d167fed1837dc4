"""``kfsem serve``: the JSON API and the operator's console over a model store
(the ``serve`` extra: Starlette and uvicorn; docs/service.md).

Binds 127.0.0.1 unless told otherwise, and refuses any other address without a token
(``--token`` or the environment variable ``KFSEM_TOKEN``). Once the workers are warm and
the socket is listening it prints ``listening on http://HOST:PORT`` (the port the system
gave for ``--port 0``) and serves until interrupted.
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import socket

from ..errors import KfsemError
from .console import EXIT_OK

__all__ = ["TOKEN_VARIABLE", "_serve"]

TOKEN_VARIABLE = "KFSEM_TOKEN"


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _listening(host: str, port: int) -> socket.socket:
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # IPPROTO_TCP named, not 0: asyncio sets TCP_NODELAY only on sockets that say so, and
    # without it every answer on a kept-alive connection waited ~40 ms for Nagle's delayed ACK.
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as error:
        sock.close()
        raise KfsemError(f"cannot listen on {host}:{port}: {error.strerror or error}; "
                         "choose another --port (0: any free one) or --host") from None
    sock.listen(128)
    return sock


def _serve(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from ..service.app import Settings, create_app
    except ImportError as error:
        raise KfsemError(f"kfsem serve needs the serve extra ({error.name} is missing): "
                         "pip install 'kfsem-csp[serve]'") from None
    token = args.token or os.environ.get(TOKEN_VARIABLE) or None
    if not _loopback(args.host) and token is None:
        raise KfsemError(f"--host {args.host} lets other machines in: give a token (--token "
                         f"or the environment variable {TOKEN_VARIABLE}) that every request "
                         "must carry, or keep the default --host 127.0.0.1")
    settings = Settings(store=args.store, token=token, workers=args.workers,
                        time_limit=args.time_limit, max_body=args.max_body, queue=args.queue)
    sock = _listening(args.host, args.port)
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    config = uvicorn.Config(create_app(settings), log_level=args.log_level, access_log=False,
                            timeout_graceful_shutdown=5)
    server = uvicorn.Server(config)

    original_startup = server.startup

    async def startup(sockets: list[socket.socket] | None = None) -> None:
        await original_startup(sockets=sockets)  # runs the lifespan: the workers are warm
        print(f"listening on http://{shown}:{port} (store {args.store}, {args.workers} "
              f"worker{'s' if args.workers != 1 else ''}"
              f"{', token required' if token else ''})", flush=True)

    server.startup = startup  # type: ignore[method-assign]
    server.run(sockets=[sock])
    return EXIT_OK if server.started else 1
