"""``python -m c3dxr``: the command line (see :mod:`c3dxr.cli`).

Surface layer; imports :mod:`c3dxr.cli`.
"""

import sys

from .cli import main

sys.exit(main())
