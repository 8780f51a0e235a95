"""The direct solve watched at every iteration: a solve that runs away is stopped with the reason,
and a long one says how it is going.

IPOPT calls :class:`IterationWatch` after each iteration with its iterate. The watch unpacks the
node poses and stops the solve (``"diverged"``) when they leave the problem by orders of
magnitude: a joint :data:`RUNAWAY_JOINT` rad past its limit, the end effector
:data:`RUNAWAY_TRACKING` of the robot's reach off the path at a node of a consistent iterate (its
constraints met to :data:`CONSISTENT`: the motion itself is off, not an iterate between two), or
a non-finite iterate. A
0.4 solve of a closed square on too coarse a grid ran an hour to end 1.35 m off the path and
21.5 rad past a joint limit; the watch stops it at the first such iterate. After
:data:`PROGRESS_AFTER` seconds it prints a line every :data:`PROGRESS_EVERY` seconds (iteration,
objective, the largest shooting gap) to stderr, unless a job that reports its own progress runs
(a stage-2 search: :func:`redres._quiet.quiet_solves`). Threads share a built NLP: each solve's state is
the calling thread's. A Ctrl-C that arrives while the watch runs stops IPOPT like one IPOPT sees
itself (:func:`interrupts` counts them).
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..._quiet import solves_quiet

__all__ = [
    "CONSISTENT",
    "PROGRESS_AFTER",
    "PROGRESS_EVERY",
    "RUNAWAY_JOINT",
    "RUNAWAY_TRACKING",
    "IterationWatch",
    "Runaway",
    "interrupts",
]

#: A node joint this far past its limit [rad] (2π: a whole turn) stops the solve.
RUNAWAY_JOINT = 2 * np.pi
#: A node's end effector this share of the robot's reach off the path stops the solve.
RUNAWAY_TRACKING = 0.25
#: The largest constraint violation of an iterate whose nodes are the motion (the tracking test
#: waits for it: while the shooting gaps are open a node may be anywhere).
CONSISTENT = 1e-3
#: Seconds a solve runs silently before it reports its progress.
PROGRESS_AFTER = 10.0
#: Seconds between two progress lines.
PROGRESS_EVERY = 10.0


_COUNT = threading.Lock()
_INTERRUPTS = 0


def interrupts() -> int:
    """How many Ctrl-C a watch has stopped a solve on in this process (each then raised by the
    solve's caller, :func:`redres.solvers.ipopt_call.call_nlpsol`, as KeyboardInterrupt)."""
    return _INTERRUPTS


@dataclass(frozen=True)
class Runaway:
    """Why a watched solve was stopped: at which iteration, and what left the problem."""

    iteration: int
    reason: str


class IterationWatch(ca.Callback):
    """IPOPT's ``iteration_callback`` for one built direct NLP.

    Args:
        name: The Callback's name.
        sizes: ``(nx, ng, np)`` of the NLP.
        nodes: ``x -> θ`` at the nodes, shape (n, N+1) (the NLP's unpack, first output).
        lower, upper: The joint limits [rad], shape (n,) (±inf where none).
        tracking: ``θ (n, N+1) -> |position error|`` at the nodes [length units], shape (N+1,),
            or None.
        reach: The robot's reach [length units].
        bounds: ``(lbg, ubg)`` of the constraints, shape (ng,) each.
    """

    def __init__(self, name: str, sizes, nodes, lower, upper, tracking, reach: float, bounds):
        ca.Callback.__init__(self)
        self.lbg, self.ubg = (np.asarray(b, float).ravel() for b in bounds)
        self.nx, self.ng, self.np = (int(s) for s in sizes)
        self.nodes, self.tracking, self.reach = nodes, tracking, float(reach)
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.local = threading.local()
        self.construct(name, {})

    # -- the Callback's interface (CasADi calls these) -------------------------------------------
    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        size = {"x": self.nx, "f": 1, "g": self.ng, "lam_x": self.nx, "lam_g": self.ng, "lam_p": self.np}
        return ca.Sparsity.dense(size[ca.nlpsol_out(i)], 1)

    def eval(self, arg):
        try:
            return self._watch(arg)
        except KeyboardInterrupt:  # a Ctrl-C inside the solve: IPOPT stops, call_nlpsol raises it
            global _INTERRUPTS
            with _COUNT:
                _INTERRUPTS += 1
            return [1]

    def _watch(self, arg):
        state = self._state()
        state["iteration"] += 1
        x = np.array(arg[0], float).ravel()
        reason = self.runaway(x, np.array(arg[2], float).ravel())
        if reason is not None:
            state["runaway"] = Runaway(state["iteration"], reason)
            return [1]
        now = time.perf_counter()
        due = now - state["start"] > PROGRESS_AFTER and now - state["shown"] > PROGRESS_EVERY
        if due and not solves_quiet():
            state["shown"] = now
            gap = float(np.max(np.abs(np.array(arg[2], float)), initial=0.0))
            print(
                f"redres: direct solve, iteration {state['iteration']}, objective {float(arg[1]):.6g}, "
                f"largest constraint residual {gap:.3g}, {now - state['start']:.0f} s",
                file=sys.stderr,
                flush=True,
            )
        return [0]

    # -- per solve -------------------------------------------------------------------------------
    def begin(self) -> None:
        """Start watching a solve in this thread."""
        now = time.perf_counter()
        self.local.state = {"iteration": -1, "start": now, "shown": now, "runaway": None}

    def result(self) -> Runaway | None:
        """Why this thread's last solve was stopped, or None."""
        return self._state()["runaway"]

    def _state(self) -> dict:
        if not hasattr(self.local, "state"):
            self.begin()
        return self.local.state

    def runaway(self, x: np.ndarray, g: np.ndarray | None = None) -> str | None:
        """What in the iterate ``x`` (with its constraint values ``g``; None: consistent) left
        the problem, or None."""
        if not np.all(np.isfinite(x)):
            return "a non-finite iterate"
        th = np.array(self.nodes(x), float)
        excess = np.maximum(th - self.upper[:, None], self.lower[:, None] - th)
        if np.max(excess, initial=-np.inf) > RUNAWAY_JOINT:
            j, k = np.unravel_index(int(np.argmax(excess)), excess.shape)
            return f"joint {j + 1} {excess[j, k]:.3g} rad past its limit at node {k}"
        violation = 0.0 if g is None else float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0))
        if self.tracking is not None and violation <= CONSISTENT:
            off = np.array(self.tracking(th), float).ravel()
            if np.max(off, initial=0.0) > RUNAWAY_TRACKING * self.reach:
                at = int(np.argmax(off))
                return f"the end effector {off[at]:.3g} off the path at node {at}"
        return None
