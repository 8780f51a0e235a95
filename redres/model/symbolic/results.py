"""The result types of the :class:`~redres.Model`'s evaluations: the motion of
:meth:`~redres.Model.rollout` (a :class:`Rollout`, the nodes only: a controller's trajectory is
:class:`~redres.SampledTrajectory`), Q* of :meth:`~redres.Model.cost`, its gradient of
:meth:`~redres.Model.gradient` and the paper's costates of :meth:`~redres.Model.costates`."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import numpy as np

__all__ = ["Cost", "Costates", "Gradient", "Rollout"]


class Rollout(NamedTuple):
    """States on the grid from :meth:`Model.rollout` (redres < 0.5: ``Trajectory``).

    Attributes:
        theta: Joint angles θ(t_k) [rad], shape (N+1, n).
        penalty_state: θ_{n+1}(t_k), shape (N+1,).
        running_cost: The running-cost terms of each interval, shape (N, 3): velocity term,
            pose term, velocity-limit penalty.
    """

    theta: np.ndarray
    penalty_state: np.ndarray
    running_cost: np.ndarray


class Cost(NamedTuple):
    """Q* of eq. (14) from :meth:`Model.cost`.

    Attributes:
        value: Q*.
        terms: ``velocity``, ``pose``, ``velocity_limit``, ``state_penalty``, ``periodic``.
        rollout: The motion it was computed on.
    """

    value: float
    terms: dict[str, float]
    rollout: Rollout

    @property
    def trajectory(self) -> Rollout:
        """Deprecated name of :attr:`rollout` (redres < 0.5)."""
        warnings.warn("Cost.trajectory is now Cost.rollout", DeprecationWarning, stacklevel=2)
        return self.rollout


class Gradient(NamedTuple):
    """Q*(U) and its exact gradient from :meth:`Model.gradient`.

    Attributes:
        value: Q*.
        controls: ∂Q*/∂V, the gradient in the null-space node controls, shape (N+1, n − m).
        costates: The discrete costates λ_k = ∂Q*/∂θ_k (θ(t₀) in D held fixed), shape (N+1, n).
        initial_pose: dQ*/dθ(t₀) including D's dependence on θ(t₀), shape (n,).
        terms: The parts of Q* (as in :class:`Cost`).
        rollout: The motion.
    """

    value: float
    controls: np.ndarray
    costates: np.ndarray
    initial_pose: np.ndarray
    terms: dict[str, float]
    rollout: Rollout

    @property
    def trajectory(self) -> Rollout:
        """Deprecated name of :attr:`rollout` (redres < 0.5)."""
        warnings.warn("Gradient.trajectory is now Gradient.rollout", DeprecationWarning, stacklevel=2)
        return self.rollout


class Costates(NamedTuple):
    """The continuous costates of the paper's first stage from :meth:`Model.costates`.

    Attributes:
        psi: ψ(t_k), shape (N+1, n).
        penalty_costate: ψ_{n+1} (constant, eq. 20).
        dH_du: ∂𝓗/∂v, the Hamiltonian's gradient in the null-space node controls at the nodes
            t_0 … t_N (∂𝓗/∂u projected on the null-space basis), shape (N+1, n − m).
        T_c: Σ_k h w_k ‖∂𝓗/∂v(t_k)‖² (eq. 31 by the quadrature weights w_k of the node grid).
    """

    psi: np.ndarray
    penalty_costate: float
    dH_du: np.ndarray
    T_c: float
