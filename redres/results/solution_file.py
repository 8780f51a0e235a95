"""The ``.npz`` file of a :class:`~redres.Solution`, and everything checked when one is read.

A file is a zip archive of ``.npy`` members (never a pickle): the arrays ``t``, ``theta``,
``theta_e``, ``u``, ``v`` (and ``psi``, ``history.<key>``) and ``meta``, a JSON document.
Reading trusts nothing in it:

- **sizes first**, before any array is decompressed: the members' declared uncompressed sizes
  together at most :data:`MAX_FILE_BYTES`; each ``.npy`` header's shape and dtype (numbers and
  text only, no Python objects) must fit in its member; with a problem, the motion's arrays must
  have the problem's shapes;
- **the metadata**: every field of its type (the message names the field);
- **the motion**, with a problem: the stored controls ``v`` are integrated from the stored θ(t₀)
  by the problem's model, and the nodes ``theta``, ``theta_e`` and joint controls ``u`` they give
  must be the stored ones within :data:`STATE_TOLERANCE`, the cost and its terms within
  :data:`COST_TOLERANCE` (relative). A file that was edited, or written by another model, is
  refused: its success is never judged on numbers that its controls do not produce. (A solve
  always stores the integration of its own controls, so a file it wrote agrees to round-off.)

**Flags are earned, not read** (:func:`establish`): the file's ``converged``, ``status``,
``solver_status`` and ``message`` are kept only as claims, in ``extras["file_claims"]``. The
loaded Solution's own come from a first-order check at the loaded controls, by the model's exact
gradient of the discretized Q* (:meth:`Model.gradient <redres.model.symbolic.Model.gradient>`, the
indirect solver's): T_c = Σ_k ‖∂Q*/∂v_k‖² / (h w_k) (eq. 33's test on the discrete costates) at
most :data:`STATIONARITY_TOLERANCE`, and for a free-initial-pose solve also ‖Z(θ₀) ∂Q*/∂θ₀‖² (the
pose's gradient along Γ). What that establishes, per formulation:

- **penalty** (the direct ``"penalty"`` with the penalty closure, the indirect variants
  ``"paper"``, ``"armijo"``, ``"lbfgs"``, any solver's motion judged on Q*): the check is the
  optimality condition itself. It holds: ``converged=True``, status ``"converged"``; it fails:
  ``converged=False``, status ``"not_stationary"`` (the message gives T_c).
- **hard** (``"hard"``, or ``closure="exact"``): the optimum is stationary only together with the
  constraints' multipliers, which a file cannot establish. Where the check holds anyway (no
  constraint active, the closure met to the verdict's tolerance) the point is a KKT point with zero
  multipliers: ``converged=True``; else ``converged=False``, status ``"unverified"`` (re-solve warm
  from it to re-establish: ``solve_direct(problem, constraints="hard", initial_guess=sol)``).
- **no problem given**: nothing can be checked: ``converged=False``, status ``"unverified"``.

The verdict is always recomputed from the motion (never read), so ``success`` (converged and
feasible) of a loaded Solution rests only on what was checked at load.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .._io import access_error
from ..exceptions import FileFormatError
from ..model.problem import describe_differences

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = [
    "COST_TOLERANCE",
    "FILE_KIND",
    "FILE_VERSION",
    "MAX_FILE_BYTES",
    "STATE_TOLERANCE",
    "STATIONARITY_TOLERANCE",
    "Established",
    "establish",
    "read",
]

FILE_KIND = "redres.Solution"
FILE_VERSION = 2  # 2: first-order-hold node controls v (redres 0.2)
#: Largest total uncompressed size [bytes] that the members of a Solution file may declare: 1 GiB.
#: A direct solve writes about 0.5 kB per interval for the paper's arm and 1.0 kB for the Panda
#: (measured at N = 100 and N = 40, most of it the metadata), so 1 GiB is ~10⁶ intervals.
MAX_FILE_BYTES = 2**30
#: Largest difference [rad] between a stored node (θ, θ_{n+1}, u) and its re-integration.
STATE_TOLERANCE = 1e-9
#: Largest relative difference between a stored cost (or cost term) and its re-integration.
COST_TOLERANCE = 1e-9
#: Largest first-order measure T_c (and ‖Z ∂Q*/∂θ₀‖² for a free pose) at which a loaded motion is
#: ``converged``: the paper's ε of eq. (33), the loosest convergence test of any redres solver
#: (measured on the paper's example at N = 20 / 100: IPOPT's optimum 5e-17 / 2e-18, L-BFGS's
#: 6e-10 / 8e-10, the paper's descent 9.7e-5 / 9.3e-5; IPOPT stopped after 3 iterations 8.4e3 /
#: 2.2e5).
STATIONARITY_TOLERANCE = 1e-4

#: The arrays every file has, and the metadata fields every file has.
ARRAYS = ("t", "theta", "theta_e", "u", "v")
FIELDS = (
    "cost",
    "cost_terms",
    "success",
    "status",
    "message",
    "solver",
    "iterations",
    "solve_time",
    "build_time",
    "psi_e",
    "history_keys",
    "extras",
)


def _number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and not math.isnan(v)


#: What each metadata field must be: ``{field: (in words, test)}`` (optional fields included).
_FIELD_TYPES = {
    "cost": ("a number", _number),
    "cost_terms": (
        "an object of numbers",
        lambda v: isinstance(v, dict) and all(isinstance(k, str) and _number(x) for k, x in v.items()),
    ),
    "success": ("true, false or null", lambda v: v is None or isinstance(v, bool)),
    "converged": ("true or false", lambda v: isinstance(v, bool)),
    "status": ("a string", lambda v: isinstance(v, str)),
    "solver_status": ("a string", lambda v: isinstance(v, str)),
    "message": ("a string", lambda v: isinstance(v, str)),
    "solver": ("a string", lambda v: isinstance(v, str)),
    "method": ("a string", lambda v: isinstance(v, str)),  # the formulation, in files of redres <= 0.4
    "formulation": ("a string", lambda v: isinstance(v, str)),
    "iterations": ("an integer >= 0", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0),
    "solve_time": ("a number >= 0", lambda v: _number(v) and v >= 0),
    "build_time": ("a number >= 0", lambda v: _number(v) and v >= 0),
    "psi_e": ("a number or null", lambda v: v is None or _number(v)),
    "history_keys": ("a list of names", lambda v: isinstance(v, list) and all(isinstance(k, str) for k in v)),
    "extras": ("an object", lambda v: isinstance(v, dict)),
    "problem": ("a problem description (an object) or null", lambda v: v is None or isinstance(v, dict)),
    "problem_fingerprint": ("a string or null", lambda v: v is None or isinstance(v, str)),
}


def read(path: str | os.PathLike, problem: Problem | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and the metadata of a Solution file, every check of the module passed.

    Args:
        path: The ``.npz`` file.
        problem: The problem the file must solve (shapes, fingerprint, re-integration), or None.

    Raises:
        FileFormatError: The file is not a Solution file of this version, is truncated, declares
            more than :data:`MAX_FILE_BYTES`, has a bad metadata field, does not fit ``problem``, or
            its stored motion is not what its controls give (the message names what differs).
        FileAccessError: The file does not exist or cannot be read.
    """
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, EOFError, ValueError) as e:
        raise FileFormatError(f"{path}: not a redres Solution file, truncated or not an .npz ({e})") from e
    except OSError as e:
        raise access_error(path, e, "read the Solution file") from e
    with archive:
        headers = _headers(path, archive)
        meta = _metadata(path, archive, headers)
        if problem is not None:
            _check_fingerprint(path, meta, problem)
            _check_shapes(path, headers, problem)
        data = {key: _array(path, archive, info) for key, (info, _, _) in headers.items() if key != "meta"}
    if problem is not None:
        _check_grid(path, data, problem)
        _check_motion(path, data, meta, problem)
    return data, meta


def _headers(path, archive: zipfile.ZipFile) -> dict[str, tuple[zipfile.ZipInfo, tuple, np.dtype]]:
    """``{array name: (member, shape, dtype)}`` from the zip directory and the ``.npy`` headers
    only, refusing a file whose declared sizes exceed :data:`MAX_FILE_BYTES` or their members."""
    infos = archive.infolist()
    total = sum(info.file_size for info in infos)
    if total > MAX_FILE_BYTES:
        raise FileFormatError(
            f"{path}: its members declare {total / 2**20:,.1f} MiB uncompressed, more than MAX_FILE_BYTES = "
            f"{MAX_FILE_BYTES / 2**20:,.0f} MiB; not a Solution file that redres wrote (nothing was "
            "decompressed)"
        )
    out = {}
    for info in infos:
        name = info.filename
        if not name.endswith(".npy"):
            raise FileFormatError(f"{path}: its member {name!r} is not an .npy array (not a Solution file)")
        try:
            with archive.open(info) as f:
                version = np.lib.format.read_magic(f)
                if version not in ((1, 0), (2, 0)):
                    raise ValueError(f".npy format version {version}")
                reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else None
                reader = reader or np.lib.format.read_array_header_2_0
                shape, _, dtype = reader(f)
                room = info.file_size - f.tell()
        except (ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
            raise FileFormatError(
                f"{path}: not a readable redres Solution file, truncated or not an .npz (its member "
                f"{name!r}: {e})"
            ) from e
        key = name[: -len(".npy")]
        if dtype.hasobject or dtype.kind not in ("U" if key == "meta" else "fiub"):
            raise FileFormatError(
                f"{path}: its array {key!r} has dtype {dtype}; a Solution file holds "
                + ("text" if key == "meta" else "numbers")
                + " there"
            )
        size = math.prod(shape) * dtype.itemsize
        if size > room:
            raise FileFormatError(
                f"{path}: its array {key!r} claims shape {shape} ({size:,} bytes) in a member of "
                f"{room:,} bytes: truncated or not an .npz that redres wrote"
            )
        out[key] = (info, tuple(shape), dtype)
    return out


def _array(path, archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> np.ndarray:
    try:
        with archive.open(info) as f:
            return np.lib.format.read_array(f, allow_pickle=False)
    except (ValueError, EOFError, OSError, zipfile.BadZipFile, zlib.error) as e:
        raise FileFormatError(
            f"{path}: not a readable redres Solution file, truncated or not an .npz "
            f"({info.filename}: {type(e).__name__}: {e})"
        ) from e


def _metadata(path, archive: zipfile.ZipFile, headers: dict) -> dict:
    """The metadata, every field of its type; then the arrays it names checked present."""
    if "meta" not in headers:
        raise FileFormatError(f"{path}: not a redres Solution file (no metadata)")
    info, shape, _ = headers["meta"]
    if shape != ():
        raise FileFormatError(f"{path}: not a redres Solution file (its metadata is not one text)")
    try:
        meta = json.loads(str(_array(path, archive, info)))
    except ValueError as e:
        raise FileFormatError(f"{path}: not a redres Solution file (its metadata is not JSON: {e})") from e
    kind = meta.get("kind") if isinstance(meta, dict) else None
    if kind != FILE_KIND:
        raise FileFormatError(f"{path}: not a redres Solution file (kind {kind!r})")
    if meta.get("version") != FILE_VERSION:
        raise FileFormatError(
            f"{path}: Solution file version {meta.get('version')!r}; this redres reads {FILE_VERSION}"
        )
    missing = [k for k in FIELDS if k not in meta]
    if missing:
        raise FileFormatError(f"{path}: the Solution file has no {', '.join(missing)} in its metadata")
    for key, (what, ok) in _FIELD_TYPES.items():
        if key in meta and not ok(meta[key]):
            raise FileFormatError(
                f"{path}: the Solution file's metadata field {key!r} must be {what}, got {meta[key]!r:.60}"
            )
    missing = [k for k in (*ARRAYS, *(f"history.{k}" for k in meta["history_keys"])) if k not in headers]
    if missing:
        raise FileFormatError(f"{path}: the Solution file has no array(s) {', '.join(missing)}")
    return meta


def _check_fingerprint(path, meta: dict, problem: Problem) -> None:
    """Refuse a file saved with another problem (by fingerprint, then named key by key)."""
    stored = meta.get("problem")
    if stored is None or meta.get("problem_fingerprint") == problem.fingerprint():
        return
    diffs = describe_differences(stored, problem.describe())
    if diffs:
        raise FileFormatError(
            f"{path}: the file holds a solution of another problem (file vs given: {'; '.join(diffs)})"
        )


def _check_shapes(path, headers: dict, problem: Problem) -> None:
    """The motion's arrays must have the problem's shapes (read from their headers)."""
    K, n, r = problem.N + 1, problem.n, problem.n - problem.m
    needs = {"theta": (K, n), "theta_e": (K,), "t": (K,), "u": (K, n), "v": (K, r), "psi": (K, n)}
    for name, shape in needs.items():
        if name in headers and headers[name][1] != shape:
            raise FileFormatError(f"{path}: {name} has shape {headers[name][1]}, the problem needs {shape}")


def _check_grid(path, data: dict, problem: Problem) -> None:
    if not np.allclose(data["t"], problem.t, rtol=0, atol=1e-12 * max(1.0, abs(problem.tf))):
        raise FileFormatError(
            f"{path}: the file's grid [{data['t'][0]:g}, {data['t'][-1]:g}] is not the problem's "
            f"[{problem.t0:g}, {problem.tf:g}] with N = {problem.N}"
        )
    if not np.all(np.isfinite(data["v"])):
        raise FileFormatError(f"{path}: its controls v are not finite")


def _check_motion(path, data: dict, meta: dict, problem: Problem) -> None:
    """Refuse a file whose nodes, joint controls or cost are not what its controls give."""
    model = problem.model
    Q, terms, traj = model.cost(data["theta"][0], data["v"])
    t = problem.t
    why = "the file was edited, or written by another model; it is refused"
    for name, stored, actual in (
        ("theta", data["theta"], traj.theta),
        ("theta_e", data["theta_e"], traj.penalty_state),
        ("u", data["u"], model.joint_controls(traj.theta, data["v"])),
    ):
        gap = np.abs(np.reshape(stored - actual, (t.size, -1))).max(axis=1)
        if not gap.max() <= STATE_TOLERANCE:  # NaN included
            k = int(np.argmax(np.where(np.isnan(gap), np.inf, gap)))
            raise FileFormatError(
                f"{path}: its {name} is not the motion its controls v give from its θ(t₀) (by "
                f"{gap[k]:.3g} at t = {t[k]:.6g} s, more than STATE_TOLERANCE = {STATE_TOLERANCE:g}): {why}"
            )
    close = lambda a, b: abs(a - b) <= COST_TOLERANCE * abs(Q)  # terms too: relative to Q*
    if not close(meta["cost"], Q):
        raise FileFormatError(
            f"{path}: its cost Q* = {meta['cost']:.10g} is not the cost of its motion, {Q:.10g} "
            f"(relative tolerance COST_TOLERANCE = {COST_TOLERANCE:g}): {why}"
        )
    wrong = [k for k in terms if not close(meta["cost_terms"].get(k, math.nan), terms[k])]
    if wrong or set(meta["cost_terms"]) != set(terms):
        term = (wrong or sorted(set(meta["cost_terms"]) ^ set(terms)))[0]
        raise FileFormatError(
            f"{path}: its cost term {term!r} = {meta['cost_terms'].get(term)!r} is not its motion's "
            f"{terms.get(term)!r}: {why}"
        )


class Established(NamedTuple):
    """The flags of a loaded Solution, from the check at load (:func:`establish`).

    Attributes:
        converged: Whether the loaded motion passed the first-order check.
        status: ``"converged"``, ``"not_stationary"`` or ``"unverified"`` (:data:`redres.STATUSES`).
        message: What was checked, with the numbers.
        stationarity: T_c at the loaded controls (None without a problem).
        pose_stationarity: ‖Z(θ₀) ∂Q*/∂θ₀‖² for a free-initial-pose solve, else None.
    """

    converged: bool
    status: str
    message: str
    stationarity: float | None = None
    pose_stationarity: float | None = None


def establish(
    data: dict[str, np.ndarray], meta: dict, problem: Problem | None, formulation: str, closure: str | None
) -> Established:
    """The ``converged``, ``status`` and ``message`` of a loaded file, re-established (module docstring).

    Args:
        data: The file's arrays (``theta``, ``v``), already checked against ``problem``.
        meta: The file's metadata (only its claims are quoted in the message).
        problem: The problem the file solves, or None.
        formulation: The file's formulation (``"penalty"``, ``"hard:free-pose"``, ``"lbfgs"``...).
        closure: The direct solve's closure (``"penalty"`` or ``"exact"``), or None.

    Returns:
        The flags, never the file's: converged only where the check at the loaded controls holds.
    """
    claim = f"the file says converged={meta.get('converged', meta['success'])}, status {meta['status']!r}"
    if problem is None:
        return Established(
            False,
            "unverified",
            f"loaded without a problem, unverified ({claim}): load it with its problem to check it",
        )
    model = problem.model
    theta0, V = np.asarray(data["theta"][0], float), np.asarray(data["v"], float)
    grad = model.gradient(theta0, V)
    tc = float(np.sum(grad.controls**2 / (model.h * model.node_weights[:, None])))
    pose = None
    if formulation.endswith(":free-pose"):
        z = np.array(model.null_basis(theta0))
        pose = float(np.sum((z @ grad.initial_pose) ** 2))
    measured = f"T_c = {tc:.3g}" + ("" if pose is None else f", ‖Z ∂Q*/∂θ₀‖² = {pose:.3g}")
    tol = STATIONARITY_TOLERANCE
    if tc <= tol and (pose is None or pose <= tol):  # NaN fails
        return Established(
            True,
            "converged",
            f"loaded; first-order optimal at the loaded controls ({measured} <= STATIONARITY_TOLERANCE "
            f"= {tol:g}); {claim}",
            tc,
            pose,
        )
    if formulation.startswith("hard") or closure == "exact":
        hard = formulation.startswith("hard")
        again = f"constraints={'hard' if hard else 'penalty'!r}, closure={closure or 'penalty'!r}"
        return Established(
            False,
            "unverified",
            f"loaded, unverified: {'a hard-constraint' if hard else 'an exact-closure'} optimum is "
            f"stationary only with its constraints' multipliers, which a file cannot establish "
            f"({measured} of Q* alone; {claim}); re-solve warm from it to re-establish it: "
            f"solve_direct(problem, {again}, initial_guess=sol)",
            tc,
            pose,
        )
    return Established(
        False,
        "not_stationary",
        f"loaded; not first-order optimal at the loaded controls ({measured} > STATIONARITY_TOLERANCE "
        f"= {tol:g}; {claim}): re-solve warm from it, e.g. solve_direct(problem, initial_guess=sol)",
        tc,
        pose,
    )
