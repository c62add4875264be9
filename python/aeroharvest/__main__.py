"""``python -m aeroharvest``: the ``aeroharvest`` command, for a checkout on PYTHONPATH or a venv
whose scripts are not on PATH."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
