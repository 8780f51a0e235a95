"""Small symmetric positive-definite solves written out in SX: the Cholesky factor and its two
triangular substitutions (the pseudoinverse of the task Jacobian and the null-space basis use an
m × m factor, so no symbolic solve against n right-hand sides is formed)."""

from __future__ import annotations

import casadi as ca

__all__ = ["cholesky", "cholesky_solve", "solve_lower", "solve_upper"]


def cholesky(A: ca.SX) -> list[list]:
    """The lower Cholesky factor of a symmetric positive-definite k×k SX matrix, written out.

    Only the lower triangle of ``A`` is read.
    """
    k = A.size1()
    L: list[list] = [[None] * k for _ in range(k)]
    for j in range(k):
        L[j][j] = ca.sqrt(A[j, j] - sum((L[j][i] ** 2 for i in range(j)), ca.SX(0)))
        for i in range(j + 1, k):
            L[i][j] = (A[i, j] - sum((L[i][q] * L[j][q] for q in range(j)), ca.SX(0))) / L[j][j]
    return L


def solve_lower(L: list[list], B: ca.SX) -> ca.SX:
    """L⁻¹B by forward substitution, for the factor of :func:`cholesky` and B (k, c)."""
    k, cols = len(L), []
    for c in range(B.size2()):
        y: list = [None] * k
        for i in range(k):
            y[i] = (B[i, c] - sum((L[i][q] * y[q] for q in range(i)), ca.SX(0))) / L[i][i]
        cols.append(ca.vertcat(*y))
    return ca.horzcat(*cols)


def solve_upper(L: list[list], B: ca.SX) -> ca.SX:
    """L⁻ᵀB by back substitution, for the factor of :func:`cholesky` and B (k, c)."""
    k, cols = len(L), []
    for c in range(B.size2()):
        x: list = [None] * k
        for i in reversed(range(k)):
            x[i] = (B[i, c] - sum((L[q][i] * x[q] for q in range(i + 1, k)), ca.SX(0))) / L[i][i]
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def cholesky_solve(L: list[list], B: ca.SX) -> ca.SX:
    """(LLᵀ)⁻¹B for the factor of :func:`cholesky`: two triangular substitutions, B (k, c)."""
    return solve_upper(L, solve_lower(L, B))
