r"""The direct NLP's objective, constraints and derivatives assembled from the compiled kernels.

The NLP is the one :mod:`redres.solvers.direct` builds: variables w, the objective
Σ_k Σ c_k + ``f_rest`` and the constraints x_{k+1} − F_k (each state of ``step``, all k), then
``g_rest``. Its gradient, constraint Jacobian and Lagrangian Hessian come from the kernels of
:mod:`redres.solvers.kernels.build` mapped over the intervals; the terms outside the intervals
(D and the extra constraint groups) are differentiated by CasADi as on the interpreted path. It
is the interpreted NLP evaluated by compiled code: the same values (to 1e-15), the same sparsity,
the same iterates and optimum (Q* equal to rounding).
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import casadi as ca
import numpy as np

__all__ = ["Kernels", "kernel_nlp"]


class Kernels(NamedTuple):
    """The loaded kernels of one problem (:mod:`redres.solvers.kernels.build`).

    Attributes:
        v: ``(z (nz,), t) -> (cost (nc,), F (nF,))``, differentiable once (reverse mode).
        adj: ``(z, t, cost, F, sigma (nc,), mu (nF,)) -> (σᵀ∇c + (∂F/∂z)ᵀμ (nz,), ∂/∂t)``.
        hv: ``(z, t, mu, sigma, d (nz,)) -> ∇²_z(σ Σc + μᵀF) d (nz,)``.
        step: ``step`` of the model (its inputs and outputs) evaluated by ``v``.
        path: The shared library they were loaded from.
        jac_pattern: The structural nonzeros (rows, cols) of ∂F/∂z, as CasADi finds them.
        hess_pattern: The structural nonzeros (rows <= cols) of the Hessian block.
        quick: Whether they are the quick entry (compiled at
            :data:`~redres.solvers.kernels.build.QUICK_FLAGS` before a long solve).
    """

    v: ca.Function
    adj: ca.Function
    hv: ca.Function
    step: ca.Function
    path: Path
    jac_pattern: tuple[tuple[int, ...], tuple[int, ...]]
    hess_pattern: tuple[tuple[int, ...], tuple[int, ...]]
    quick: bool = False


def _scatter(
    nrow: int, ncol: int, rows, cols, src=None, n_in: int | None = None
) -> tuple[ca.Sparsity, ca.DM]:
    """The sparsity of the entries (rows[i], cols[i]) and the 0/1 matrix A that maps a vector v of
    n_in values to its nonzeros: entry i takes v[src[i]] (default src = 0, 1, ...); duplicate
    entries are summed."""
    rows, cols = np.asarray(rows, int).ravel(), np.asarray(cols, int).ravel()
    src = np.arange(rows.size) if src is None else np.asarray(src, int).ravel()
    sp, nz = ca.Sparsity.triplet(nrow, ncol, rows.tolist(), cols.tolist(), True)  # entry -> its nonzero
    n_in = rows.size if n_in is None else n_in
    return sp, ca.DM(ca.Sparsity.triplet(sp.nnz(), n_in, nz, src.tolist()), 1.0)


def _positions(w: ca.MX, parts: list[ca.MX]) -> np.ndarray:
    """The index in w of every entry of ``parts`` stacked (each a selection of w, (size, N)),
    shape (Σ sizes, N): the selection evaluated at w = 0, 1, 2, ..."""
    nw = int(w.numel())
    at = np.array(ca.Function("positions", [w], [ca.vertcat(*parts)])(np.arange(nw, dtype=float)), float)
    idx = np.rint(at).astype(int)
    if not np.array_equal(idx, at) or idx.min(initial=0) < 0 or idx.max(initial=0) >= nw:
        raise ValueError("the kernel NLP's interval inputs must be entries of the decision variables")
    return idx


class _Grid(NamedTuple):
    """Where the kernels' numbers go in the NLP, and their mapped values."""

    N: int
    nw: int
    idx: np.ndarray  # index in w of each entry of z_k, (nz, N); increasing down each column
    nxt: np.ndarray  # index in w of each next state x_{k+1}, (nF, N)
    row: np.ndarray  # row in g of F_k[i], (nF, N): the shooting blocks one state after the other
    Z: ca.MX  # z_k in column k
    tk: np.ndarray  # the intervals' start times (N,)
    cV: ca.MX  # the running cost's terms per interval (nc, N)
    FV: ca.MX  # the next states per interval (nF, N)
    par: tuple  # map options: serial, or threads

    def mapped(self, times: int, *args):
        """The arguments of a kernel mapped over every interval ``times`` times (column k repeated)."""
        cols = np.repeat(np.arange(self.N), times).tolist()
        return [a[:, cols] if isinstance(a, ca.MX) and a.size2() == self.N else a for a in args]


def _jacobian(kernels: Kernels, grid: _Grid) -> ca.MX:
    """∂(x_{k+1} − F_k)/∂w of the shooting rows: row i of ∂F_k/∂z from the reverse kernel with
    seeds (0, e_i), on CasADi's pattern (no explicit zeros)."""
    nF, nz, N = grid.row.shape[0], grid.idx.shape[0], grid.N
    nc, n_shoot = int(kernels.v.numel_out(0)), nF * N
    P = np.array(kernels.adj.sparsity_out(0).row(), int)  # its structural nonzeros
    seeds = ca.DM(np.tile(np.eye(nF), N))
    t_rep = ca.DM(np.repeat(grid.tk, nF)).T
    JA = kernels.adj.map(N * nF, *grid.par)(
        *grid.mapped(nF, grid.Z, t_rep, grid.cV, grid.FV), ca.DM.zeros(nc, 1), seeds
    )[0]
    K, i_row = np.repeat(np.arange(N), nF), np.tile(np.arange(nF), N)  # interval and row of each column
    Kq, Iq, Pq = np.repeat(K, P.size), np.repeat(i_row, P.size), np.tile(P, K.size)  # each nonzero of JA
    structural = np.zeros((nF, nz), bool)
    structural[kernels.jac_pattern] = True
    keep = np.flatnonzero(structural[Iq, Pq])
    idx, row = grid.idx, grid.row
    sp, A = _scatter(n_shoot, grid.nw, row[Iq[keep], Kq[keep]], idx[Pq[keep], Kq[keep]], keep, Pq.size)
    lin = ca.DM(
        ca.Sparsity.triplet(n_shoot, grid.nw, row.T.ravel().tolist(), grid.nxt.T.ravel().tolist()), 1.0
    )
    return lin - ca.MX(sp, ca.mtimes(A, JA.nz[:]))


def _hessian(kernels: Kernels, grid: _Grid, lam_f: ca.MX, mu: ca.MX) -> ca.MX:
    """The upper triangle of the intervals' part of the Lagrangian's Hessian.

    Column j of block k is kernel_hv at z_k times e_j, for the j whose column has structural
    nonzeros (a variable that enters linearly, as θ_{n+1}, has none); its upper triangle
    (rows <= j) lands in the upper triangle of the NLP's (idx increases in z).
    """
    nz, N = grid.idx.shape[0], grid.N
    Ph = np.array(kernels.hv.sparsity_out(0).row(), int)
    used = np.array(sorted(set(kernels.hess_pattern[1])), int)  # the columns with upper entries
    nd = used.size
    dirs = ca.DM(np.tile(np.eye(nz)[:, used], N))
    Zh, th, muh = grid.mapped(nd, grid.Z, ca.DM(np.repeat(grid.tk, nd)).T, mu)
    HV = kernels.hv.map(N * nd, *grid.par)(Zh, th, muh, lam_f, dirs)
    K, J = np.repeat(np.arange(N), nd), np.tile(used, N)  # the interval and the direction of each column
    Kq, Jq, Rq = np.repeat(K, Ph.size), np.repeat(J, Ph.size), np.tile(Ph, K.size)  # each nonzero
    structural = np.zeros((nz, nz), bool)
    structural[kernels.hess_pattern] = True
    upper = np.flatnonzero(structural[Rq, Jq])  # the upper triangle, CasADi's pattern
    idx = grid.idx
    sp, A = _scatter(grid.nw, grid.nw, idx[Rq[upper], Kq[upper]], idx[Jq[upper], Kq[upper]], upper, Rq.size)
    return ca.MX(sp, ca.mtimes(A, HV.nz[:]))


def kernel_nlp(
    kernels: Kernels,
    w: ca.MX,
    inputs: list[ca.MX],
    nexts: list[ca.MX],
    tk: np.ndarray,
    f_rest: ca.MX,
    g_rest: list[ca.MX],
    threads: int = 1,
    p: ca.MX | None = None,
) -> tuple:
    """The direct NLP's objective, constraints and derivatives (nlpsol options), from the kernels.

    Args:
        kernels: The problem's kernels.
        w: The decision variables (MX column).
        inputs: Per input of ``step`` but ``t`` (its order), that input on every interval, an
            MX selection of w of shape (size, N).
        nexts: Per state output of ``step`` (``*_next``, its order), the variables it must equal
            at the end of every interval, selections of w of shape (size, N).
        tk: The intervals' start times, shape (N,).
        f_rest: The objective's terms outside the intervals (D), MX scalar.
        g_rest: The constraint groups after the shooting rows, MX column vectors.
        threads: Threads evaluating the Jacobian rows and the Hessian products (1: serially).
        p: The NLP's parameters (MX symbol) that ``f_rest`` and ``g_rest`` may depend on; default none.

    Returns:
        ``(f, g, options)``: the objective and constraints (MX, for the nlp dict) and the
        nlpsol options ``grad_f``, ``jac_g`` and ``hess_lag``.
    """
    N, nw = int(tk.size), int(w.numel())
    Z = ca.vertcat(*inputs)
    nc, nF = int(kernels.v.numel_out(0)), sum(int(x.size1()) for x in nexts)
    sizes = [int(x.size1()) for x in nexts]
    offsets = np.cumsum([0, *sizes])
    k = np.arange(N)
    row = np.vstack(
        [N * off + k * s + i for off, s in zip(offsets[:-1], sizes, strict=True) for i in range(s)]
    )
    cV, FV = kernels.v.map(N, "serial")(Z, ca.DM(np.asarray(tk, float)).T)
    par = ("thread", threads) if threads > 1 else ("serial",)
    grid = _Grid(
        N, nw, _positions(w, inputs), _positions(w, nexts), row, Z, np.asarray(tk, float), cV, FV, par
    )
    rest = ca.vertcat(*g_rest) if g_rest else ca.MX(0, 1)
    n_shoot = nF * N
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_shoot + int(rest.numel()))
    f = ca.sum2(ca.sum1(cV)) + f_rest
    ends = zip(nexts, offsets[:-1], offsets[1:], strict=True)
    g = ca.vertcat(*[ca.vec(x - FV[int(a) : int(b), :]) for x, a, b in ends], rest)

    # gradient: the reverse kernel with seeds (1, 0)
    P = np.array(kernels.adj.sparsity_out(0).row(), int)  # its structural nonzeros
    gK = kernels.adj.map(N, "serial")(Z, grid.tk[None, :], cV, FV, ca.DM.ones(nc, 1), ca.DM.zeros(nF, 1))[0]
    sp, A = _scatter(nw, 1, grid.idx[P, :].T, np.zeros(P.size * N))
    grad = ca.MX(sp, ca.mtimes(A, gK.nz[:])) + ca.gradient(f_rest, w)
    jac = ca.vertcat(_jacobian(kernels, grid), ca.jacobian(rest, w))
    mu = -ca.reshape(lam_g[row.T.ravel().tolist()], nF, N)
    L_rest = lam_f * f_rest + ca.dot(lam_g[n_shoot:], rest)
    hess = _hessian(kernels, grid, lam_f, mu) + ca.triu(ca.hessian(L_rest, w)[0])
    p = ca.MX.sym("p", 0) if p is None else p
    return (
        f,
        g,
        {
            "grad_f": ca.Function("grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad"]),
            "jac_g": ca.Function("jac_g", [w, p], [g, jac], ["x", "p"], ["g", "jac"]),
            "hess_lag": ca.Function(
                "hess_lag", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess"]
            ),
        },
    )
