"""Small convex programs handed to Clarabel directly: the MPC's QP (:mod:`mjtraction.control.mpc`)
and
the proved regions' LMI (:mod:`mjtraction.analysis.regions`).

Clarabel (an interior-point solver, Apache-2.0) solves

    minimise ½ xᵀPx + qᵀx   subject to   A x + s = b,  s in K

with K a product of cones: zero (equalities), nonnegative, and positive semidefinite
triangles (a symmetric n×n matrix S as its upper triangle, column by column, the
off-diagonal entries times √2: :func:`svec`). Each constraint here is affine in x,
g(x) = g0 + G x in a cone, so A = −G and b = g0 (:func:`affine_rows` finds g0 and G by
evaluating g at 0 and at each unit vector; every g here is affine, so that is exact).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Cone", "ConicResult", "affine_rows", "require_clarabel", "solve", "svec"]


def require_clarabel(hint: str) -> Any:
    """The imported clarabel module, or an ImportError carrying ``hint``."""
    try:
        import clarabel
    except ImportError as e:
        raise ImportError(hint) from e
    return clarabel


def svec(S: NDArray) -> NDArray:
    """Clarabel's PSD-triangle vector of the symmetric matrix S: its upper triangle column by
    column, off-diagonal entries × √2 (so that svec(X)·svec(Y) = trace(XY))."""
    S = np.asarray(S, dtype=float)
    n = S.shape[0]
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))  # column-major: by column, then row
    r, c = rows[order], cols[order]
    return S[r, c] * np.where(r == c, 1.0, math.sqrt(2.0))


@dataclass(frozen=True)
class Cone:
    """One block of K: kind 'zero', 'nonneg' or 'psd'; size: entries (zero, nonneg) or the
    matrix order n (psd: n(n+1)/2 entries)."""

    kind: str
    size: int

    def __post_init__(self) -> None:
        if self.kind not in ("zero", "nonneg", "psd") or self.size < 1:
            raise ValueError(f"cone must be zero, nonneg or psd of size >= 1, got {self!r}")

    @property
    def rows(self) -> int:
        return self.size * (self.size + 1) // 2 if self.kind == "psd" else self.size


def affine_rows(g: Callable[[NDArray], NDArray], n: int) -> tuple[NDArray, NDArray]:
    """(A, b) with A x + s = b ⇔ s = g(x), for an affine g of n variables."""
    g0 = np.asarray(g(np.zeros(n)), dtype=float)
    G = np.column_stack([np.asarray(g(e), dtype=float) - g0 for e in np.eye(n)])
    return -G, g0


@dataclass(frozen=True)
class ConicResult:
    """x: the solution (None unless solved); status: Clarabel's status name; solved: True
    for 'Solved' and 'AlmostSolved' (the caller checks the answer itself); time: the
    solver's own time [s]."""

    x: NDArray | None
    status: str
    solved: bool
    time: float


def solve(
    P: NDArray | None,
    q: NDArray,
    blocks: Sequence[tuple[Cone, NDArray, NDArray]],
    hint: str,
) -> ConicResult:
    """Solve the conic program with objective (P, q) (P None: linear) and constraint blocks
    [(cone, A_i, b_i)], each A_i x + s_i = b_i with s_i in its cone; ``hint``: the
    ImportError's message when clarabel is missing."""
    clarabel = require_clarabel(hint)
    from scipy import sparse

    n = len(q)
    A = np.vstack([a for _, a, _ in blocks])
    b = np.concatenate([bb for _, _, bb in blocks])
    for cone, a, bb in blocks:
        if a.shape != (cone.rows, n) or bb.shape != (cone.rows,):
            raise ValueError(f"{cone}: A must be ({cone.rows}, {n}), got {a.shape}")
    make = {
        "zero": clarabel.ZeroConeT,
        "nonneg": clarabel.NonnegativeConeT,
        "psd": clarabel.PSDTriangleConeT,
    }
    cones = [make[c.kind](c.size) for c, _, _ in blocks]
    Pm = sparse.csc_matrix((n, n)) if P is None else sparse.triu(sparse.csc_matrix(P), 0, "csc")
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    sol = clarabel.DefaultSolver(
        Pm, np.asarray(q, float), sparse.csc_matrix(A), b, cones, settings
    ).solve()
    status = str(sol.status)
    solved = status in ("Solved", "AlmostSolved")
    x = np.array(sol.x, dtype=float) if solved else None
    return ConicResult(x=x, status=status, solved=solved, time=float(sol.solve_time))
