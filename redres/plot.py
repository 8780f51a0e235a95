"""``redres.plot``: the plotting module :mod:`redres.reports.plot` under its short name.

``import redres.plot`` and ``from redres import plot`` give that very module (matplotlib is
imported then, not by ``import redres``).
"""

import sys

from .reports import plot

sys.modules[__name__] = plot
