"""``python -m redres``: the same as the ``redres`` command."""

import sys

from .cli import main

if __name__ == "__main__":  # not when a spawned worker (a dask nanny's) re-imports the main module
    sys.exit(main())
