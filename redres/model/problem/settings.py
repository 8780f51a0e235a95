"""The groups of a :class:`~redres.Problem`'s settings that belong together.

- :class:`Numerics`: how the problem is integrated and conditioned (substeps, tolerances of the
  start pose, the damping of the pseudoinverse, the null-space directions). A Problem takes each
  of these as a flat keyword (``Problem(..., damping=0.01)``) or in the group
  (``Problem(..., numerics=rr.Numerics(damping=0.01))``); both make the same problem, and
  ``problem.numerics`` reads the group back.
- :class:`Penalties`: deprecated (redres < 0.5). The penalty weights have one spelling, the
  Problem's keywords (``state_penalty_weights``, ``velocity_penalty_weights``, ...), with the
  paper's symbols (φ, K_t, K_f, k_f) in their documentation.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from ...exceptions import InvalidProblemError

__all__ = ["Numerics", "Penalties", "group_fields", "merge_group", "penalties_of"]


@dataclass(frozen=True)
class Penalties:
    """Deprecated (redres < 0.5): the penalty weights of eqs. 12, 15, 25 and 28 as one group; give
    them to the :class:`~redres.Problem` as the keywords named below.

    Attributes:
        state: φᵢ >= 0 (``state_penalty_weights``), scalar or one per state constraint.
        velocity: diag(K_t) >= 0 (``velocity_penalty_weights``), scalar or shape (2n,).
        periodic: diag(K_f) >= 0 (``periodic_weights``), scalar or shape (n,).
        terminal: k_f >= 0 (``state_terminal_weight``).
        periodic_rate: diag(K_r) >= 0 (``rate_periodic_weights``), scalar or shape (n,).
        acceleration: diag(K_a) >= 0 (``acceleration_penalty_weights``), scalar or shape (2n,).
    """

    state: Any = 100.0
    velocity: Any = 100.0
    periodic: Any = 1000.0
    terminal: float = 1000.0
    periodic_rate: Any = 100.0
    acceleration: Any = 100.0

    #: The Problem field of each attribute.
    FIELDS: ClassVar[dict[str, str]] = {
        "state": "state_penalty_weights",
        "velocity": "velocity_penalty_weights",
        "periodic": "periodic_weights",
        "terminal": "state_terminal_weight",
        "periodic_rate": "rate_periodic_weights",
        "acceleration": "acceleration_penalty_weights",
    }

    def __post_init__(self):
        warnings.warn(
            "redres.Penalties is deprecated: give the penalty weights to the Problem as keywords "
            "(state_penalty_weights=, velocity_penalty_weights=, periodic_weights=, ...)",
            DeprecationWarning,
            stacklevel=3,
        )


@dataclass(frozen=True)
class Numerics:
    """How a problem is integrated and conditioned (validated by the Problem).

    Attributes:
        substeps: RK4 steps per control interval.
        hold: ``"linear"`` or ``"cubic"`` (:mod:`redres.model.symbolic.hold`).
        pose_tolerance: Largest accepted |f(θ0) − x(t0)| before projection [length units].
        damping: λ >= 0 of the damped least-squares pseudoinverse.
        singularity_threshold: det(JJᵀ) below which a Solution warns.
        null_directions: The n − m joints whose projected directions are the null-space
            coordinates (n − m >= 2), or None for the best conditioned choice.
    """

    substeps: int = 1
    hold: str = "linear"
    pose_tolerance: float = 1e-2
    damping: float = 0.0
    singularity_threshold: float = 1e-6
    null_directions: Sequence[int] | None = None

    #: The Problem field of each attribute.
    FIELDS: ClassVar[dict[str, str]] = {
        "substeps": "substeps",
        "hold": "hold",
        "pose_tolerance": "pose_tolerance",
        "damping": "damping",
        "singularity_threshold": "singularity_threshold",
        "null_directions": "null_directions",
    }


def group_fields(group: type[Penalties] | type[Numerics]) -> dict[str, str]:
    """``{group attribute: Problem field}`` of a group class."""
    return dict(group.FIELDS)


def merge_group(
    name: str, group, cls: type[Penalties] | type[Numerics], flat: dict[str, Any], defaults: dict[str, Any]
) -> dict[str, Any]:
    """The Problem fields that a group sets: ``{field: value}``.

    Args:
        name: The Problem's keyword of the group (for messages).
        group: A ``cls`` instance, a dict of its attributes, or None (sets nothing).
        cls: :class:`Penalties` or :class:`Numerics`.
        flat: The Problem's current values of the group's fields.
        defaults: Their defaults.

    Raises:
        InvalidProblemError: Not a group; a field given both flat and in the group (with another
            value than the default).
    """
    if group is None:
        return {}
    own = {f.name: f.default for f in fields(cls)}  # the group's defaults
    if isinstance(group, dict):
        bad = sorted(set(group) - set(own))
        if bad:
            raise InvalidProblemError(f"{name} has no field(s) {bad}; fields: {list(own)}")
        group = _quiet(cls, own | group)
    if not isinstance(group, cls):
        raise InvalidProblemError(
            f"{name} must be a redres {cls.__name__} or a dict, got {type(group).__name__}"
        )
    out = {}
    for attr, fld in group_fields(cls).items():
        value = getattr(group, attr)
        if value is own[attr] or _same(value, own[attr]):
            continue  # the group leaves this one at its default: the flat keyword decides
        if not _same(flat[fld], defaults[fld]) and not _same(flat[fld], value):
            raise InvalidProblemError(
                f"{fld} is given twice, as a keyword ({flat[fld]!r}) and in {name}.{attr} ({value!r})"
            )
        out[fld] = value
    return out


def _same(a, b) -> bool:
    try:
        return bool(a == b) if not hasattr(a, "shape") and not hasattr(b, "shape") else False
    except (TypeError, ValueError):
        return False


def _quiet(cls, values: dict):
    """A group of ``{attribute: value}`` made without its constructor (a Penalties without its
    deprecation warning)."""
    group = object.__new__(cls)
    for k, v in values.items():
        object.__setattr__(group, k, v)
    return group


def penalties_of(values: dict[str, Any]) -> Penalties:
    """The :class:`Penalties` of a Problem's penalty fields ``{field: value}``, without the warning
    (what the deprecated ``problem.penalties`` returns)."""
    return _quiet(Penalties, {attr: values[fld] for attr, fld in Penalties.FIELDS.items()})
