"""``python -m redres.reports.expert``: one timed solve, or ``--bench`` (see ``main``)."""

import time

from .timing import main

if __name__ == "__main__":
    main(t_after_imports=time.perf_counter())
