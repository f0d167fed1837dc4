"""``python -m kfsem_csp.cli``: the ``kfsem`` command."""

import sys

from . import main

sys.exit(main())
