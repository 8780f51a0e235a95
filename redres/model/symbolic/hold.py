r"""How the node controls are held between the nodes: first order, or a cubic that keeps q̈ continuous.

The controls are null-space coordinates v_k at the N + 1 nodes. On interval k, with s = (τ − t_k)/h:

- ``hold="linear"`` (first-order hold): v(s) = (1 − s)v_k + s v_{k+1}. The joint rates are
  continuous at the nodes, their derivative (the accelerations) jumps there: the slope of v does.
- ``hold="cubic"`` (Catmull–Rom): the cubic Hermite interpolant of the nodes with slopes
  w_k = (v_{k+1} − v_{k−1})/(2h), so that v is C¹ and the accelerations are continuous at the
  nodes. Interval k then depends on v_{k−1}, v_k, v_{k+1}, v_{k+2}; at the ends of a cycle that
  closes its rates (``boundary="periodic"``) the neighbours wrap around (v_{−1} = v_{N−1},
  v_{N+1} = v_1, so that with v_N = v_0 the accelerations are continuous across the seam too),
  otherwise the end nodes are their own neighbours (a slope of half the one-sided difference).

Both are linear in V, and every interval's inputs are node values (selections of V): the interval
kernels, the NLP and the adjoint recursion treat them alike (:class:`Hold` gives the names, the
node of each interval's input and the value at s).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

__all__ = ["HOLDS", "Hold"]

HOLDS = ("linear", "cubic")


class Hold:
    """The hold of one problem's grid.

    Args:
        kind: ``"linear"`` or ``"cubic"``.
        N: The number of intervals.
        wrap: Whether a cubic hold's neighbours wrap around the cycle (its rates close).
    """

    def __init__(self, kind: str, N: int, wrap: bool = False):
        self.kind, self.N, self.wrap = kind, N, bool(wrap)

    @property
    def names(self) -> tuple[str, ...]:
        """The names of an interval's control inputs, in order."""
        return ("v", "v_next") if self.kind == "linear" else ("v_prev", "v", "v_next", "v_after")

    def indices(self) -> tuple[np.ndarray, ...]:
        """The node of each control input of every interval, shapes (N,) in :attr:`names`' order."""
        k, N = np.arange(self.N), self.N
        if self.kind == "linear":
            return k, k + 1
        if self.wrap:
            return (k - 1) % N, k, k + 1, (k + 2) % N + (k + 2 == N) * N  # v_{N+1} = v_1, v_N itself
        return np.maximum(k - 1, 0), k, k + 1, np.minimum(k + 2, N)

    def symbols(self, r: int) -> list[ca.SX]:
        """Fresh SX symbols (r,) of an interval's control inputs."""
        return [ca.SX.sym(name, r) for name in self.names]

    def value(self, controls: Sequence, s):
        """The held coordinates v(s) of an interval from its control inputs, s ∈ [0, 1]."""
        if self.kind == "linear":
            v0, v1 = controls
            return (1 - s) * v0 + s * v1
        vp, v0, v1, va = controls
        m0, m1 = 0.5 * (v1 - vp), 0.5 * (va - v0)  # h·w_k and h·w_{k+1}
        s2, s3 = s * s, s * s * s
        return (2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * v1 + (s3 - s2) * m1

    def of(self, V: np.ndarray, reverse: bool = False) -> list[np.ndarray]:
        """Every interval's control inputs from the node controls V (N+1, r): arrays (r, N) (the
        intervals in reverse order with ``reverse``)."""
        order = slice(None, None, -1) if reverse else slice(None)
        return [V[idx[order]].T for idx in self.indices()]

    def of_mx(self, V: ca.MX) -> dict[str, ca.MX]:
        """Every interval's control inputs as selections of the NLP's V (r, N+1), by name."""
        return {name: V[:, idx.tolist()] for name, idx in zip(self.names, self.indices(), strict=True)}

    def gather(self, parts: Sequence[np.ndarray], reverse: bool = False) -> np.ndarray:
        """∂Q/∂V (N+1, r) from each input's per-interval gradient (N, r) (reversed with ``reverse``)."""
        out = np.zeros((self.N + 1, parts[0].shape[1]))
        for idx, g in zip(self.indices(), parts, strict=True):
            np.add.at(out, idx, g[::-1] if reverse else g)
        return out
