"""``python -m redres``: the same as the ``redres`` command."""

import sys

from .cli import main

sys.exit(main())
