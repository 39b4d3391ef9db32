"""The batched analytic ROS2 steps for numba: the template :mod:`.analytic_compiled` compiles.

Not used as it is: :func:`.analytic_compiled.build` writes a copy of this file per
structure (:func:`.codegen.specialise`: the structure block below replaced by that
structure's constants) and runs it with its kernels bound (``_force_py``, ``_dz_py``,
``_law_py``, ``_obs_py``: plain Python scalar functions, compiled here by ``numba.njit``)
and ``CACHE`` (:func:`.codegen.load`). numba reads the constants as compile-time values,
so a branch of a structure that lacks the piece is compiled away.

:func:`steps` is :func:`.analytic_batch.ros2_step` and :meth:`ClosedLoop.rhs
<mjtraction.closedloop.ClosedLoop.rhs>` (with :meth:`~mjtraction.closedloop.ClosedLoop.
forces`: the road and the brake of a sampled law) for one lane, operation for operation in
NumPy's order (see :mod:`.analytic_compiled`). Imports are absolute: the copy lives outside the
package.
"""

from __future__ import annotations

import math

import numba
from numba.np.unsafe.ndarray import to_fixed_tuple

from mjtraction.control.observer import slip_estimate, slip_rate


def _zero(*args):
    """A default kernel (the template imported on its own)."""
    return 0.0


# NZ: a friction state z (0/1); HW: an observer state w (0/1); CONT: the law evaluated in
# continuous time (else u is held, given per lane); USES_SLIP: the law reads v_s; N_FP,
# N_LP, N_OP: the friction's, law's and observer friction's parameter counts (>= 1);
# EXT: a road or a brake (ClosedLoop.forces' extended branch, sampled laws only): BRAKE a
# brake, RESISTS a resistance e(v), SCALED a friction level scaled along the road or by
# the grade (GRADE: × cos θ)
# <structure>
NZ, HW, CONT, USES_SLIP = 1, 1, True, False
N_FP, N_LP, N_OP = 1, 1, 1
EXT, BRAKE, RESISTS, SCALED, GRADE = False, False, False, False, False
CACHE = False
_force_py = _dz_py = _law_py = _obs_py = _scale_py = _resist_py = _zero
# </structure>

NS = 1 + NZ + HW  # stiff columns: v_s, z, w
NY = 2 + NS
GAMMA = 1.0 + 1.0 / math.sqrt(2.0)

_force = numba.njit(_force_py)
_dz = numba.njit(_dz_py)
_law = numba.njit(_law_py)
_obs = numba.njit(_obs_py)
_scale = numba.njit(_scale_py)
_resist = numba.njit(_resist_py)


@numba.njit
def _maximum(a, b):  # np.maximum of floats (NaN propagates, -0.0 kept as NumPy does)
    return a if (a >= b or a != a) else b


@numba.njit
def _minimum(a, b):  # np.minimum of floats
    return a if (a <= b or a != a) else b


@numba.njit
def forces(fp, c, u, y, ex, xs):
    # ClosedLoop.forces for one lane: (a, e, hold); ex = (brake_rate, cos θ, the road's
    # resistance_params), xs the road profile's kernel parameters
    z = y[3] if NZ else 0.0
    if not EXT:
        hold = u / c
        return _force(*fp, y[2], z, y[1], hold), 0.0, hold
    if BRAKE:  # ClosedLoop.actuation: no drive, b = clip(k_b rω, −B, B), B = max(u, 0)
        drive = 0.0 * u
        cap = _maximum(u, 0.0)
        b = _minimum(_maximum(ex[0] * (y[1] + y[2]), -cap), cap)
    else:
        drive = u
        b = 0.0 * u
    e = _resist(ex[2:8], y[1]) if RESISTS else 0.0 * y[1]
    hold = (drive - b + e) / c
    if SCALED:  # the road's s(x) (× cos θ on a grade) on the level, the first parameter
        sc = _scale(y[0], xs)
        if GRADE:
            sc = sc * ex[1]
        return _force(fp[0] * sc, *fp[1:], y[2], z, y[1], hold), e, hold
    return _force(*fp, y[2], z, y[1], hold), e, hold


@numba.njit
def rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, xs, y):
    # ClosedLoop.rhs for one lane: y = (x, v, v_s, [z], [w]) -> dy
    y0, y1, y2, y3, y4 = y[0], y[1], y[2], y[3], y[4]
    z = y3 if NZ else 0.0
    w = y4 if NZ else y3
    if CONT:  # ClosedLoop.drive
        if HW:
            vh = slip_estimate(K1, K2, y0, y1, w)
            u = _law(*lp, x_r, y0, y1, vh)
        else:
            seen = y2 if USES_SLIP else 0.0
            u = _law(*lp, x_r, y0, y1, seen)
        u = -u_max if u < -u_max else (u_max if u > u_max else u)  # np.clip
    else:
        u = uh
    a, e, hold = forces(fp, c, u, y, ex, xs)
    d1 = a - e if EXT else a
    d2 = c * (hold - a)
    d3 = _dz(*fp, y2, z) if NZ else 0.0
    dw = 0.0
    if HW:
        vh = slip_estimate(K1, K2, y0, y1, w)
        o_hold = u / oc
        a_hat = _obs(*op, vh, 0.0, y1, o_hold)
        dw = slip_rate(oc, K1, K2, y1, u, a_hat)
    if NZ:
        return y1, d1, d2, d3, dw
    return y1, d1, d2, dw, 0.0


@numba.njit
def column(f0, g, d):  # (F(y + d e_j) − F(y)) / d
    return (
        (g[0] - f0[0]) / d,
        (g[1] - f0[1]) / d,
        (g[2] - f0[2]) / d,
        (g[3] - f0[3]) / d,
        (g[4] - f0[4]) / d,
    )


@numba.njit
def bump(y, j, d):  # y with y_j + d (the other entries untouched)
    return (
        y[0],
        y[1],
        y[2] + d if j == 2 else y[2],
        y[3] + d if j == 3 else y[3],
        y[4] + d if j == 4 else y[4],
    )


@numba.njit
def solve(W, J0, J1, J2, gh, r):  # ros2_step's solve: k_s = W r_s, k_xv = r_xv + γh J k_s
    # the sums of einsum, from index 0 up (unused terms of W are never added)
    k2 = 0.0 + W[0] * r[2]
    k3 = k4 = 0.0
    if NS > 1:
        k2 += W[1] * r[3]
        k3 = 0.0 + W[3] * r[2]
        k3 += W[4] * r[3]
    if NS > 2:
        k2 += W[2] * r[4]
        k3 += W[5] * r[4]
        k4 = 0.0 + W[6] * r[2]
        k4 += W[7] * r[3]
        k4 += W[8] * r[4]
    s0 = 0.0 + (gh * J0[0]) * k2
    s1 = 0.0 + (gh * J0[1]) * k2
    if NS > 1:
        s0 += (gh * J1[0]) * k3
        s1 += (gh * J1[1]) * k3
    if NS > 2:
        s0 += (gh * J2[0]) * k4
        s1 += (gh * J2[1]) * k4
    return (r[0] + s0, r[1] + s1, k2, k3, k4)


@numba.njit
def step(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, xs, h, y):
    gh = GAMMA * h
    f0 = rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, xs, y)
    zero = (0.0, 0.0, 0.0, 0.0, 0.0)
    d = 1e-7 * max(1.0, abs(y[2]))
    J0 = column(f0, rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, xs, bump(y, 2, d)), d)
    J1 = J2 = zero
    if NS > 1:
        d = 1e-7 * max(1.0, abs(y[3]))
        J1 = column(f0, rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, xs, bump(y, 3, d)), d)
    if NS > 2:
        d = 1e-7 * max(1.0, abs(y[4]))
        J2 = column(f0, rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, xs, bump(y, 4, d)), d)
    W = _inverse(NS, gh, J0, J1, J2)
    k1 = solve(W, J0, J1, J2, gh, f0)
    hk = h
    y1 = (
        y[0] + hk * k1[0],
        y[1] + hk * k1[1],
        y[2] + hk * k1[2],
        y[3] + hk * k1[3],
        y[4] + hk * k1[4],
    )
    f1 = rhs(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, xs, y1)
    r2 = (
        f1[0] - 2.0 * k1[0],
        f1[1] - 2.0 * k1[1],
        f1[2] - 2.0 * k1[2],
        f1[3] - 2.0 * k1[3],
        f1[4] - 2.0 * k1[4],
    )
    k2 = solve(W, J0, J1, J2, gh, r2)
    a1, a2 = 1.5 * h, 0.5 * h
    return (
        y[0] + a1 * k1[0] + a2 * k2[0],
        y[1] + a1 * k1[1] + a2 * k2[1],
        y[2] + a1 * k1[2] + a2 * k2[2],
        y[3] + a1 * k1[3] + a2 * k2[3],
        y[4] + a1 * k1[4] + a2 * k2[4],
    )


@numba.njit(cache=CACHE)  # the entry point: its cache holds the helpers' code too
def steps(consts, FP, LP, OP, EX, XS, y, alive, bad, u_held, h, m, bound):
    for i in range(y.shape[0]):
        if not alive[i]:
            continue
        fp = to_fixed_tuple(FP[i], N_FP)  # type: ignore[call-arg,var-annotated]  # numba
        lp = to_fixed_tuple(LP[i], N_LP)
        op = to_fixed_tuple(OP[i], N_OP)
        c, x_r, u_max = consts[i, 0], consts[i, 1], consts[i, 2]
        K1 = consts[i, 3] if HW else 0.0
        K2 = consts[i, 4] if HW else 0.0
        oc = consts[i, 5] if HW else 1.0
        uh = u_held[i]
        ex = EX[i]
        yy = (
            y[i, 0],
            y[i, 1],
            y[i, 2],
            y[i, 3] if NY > 3 else 0.0,
            y[i, 4] if NY > 4 else 0.0,
        )
        for _s in range(m):
            r = step(fp, lp, op, c, x_r, u_max, K1, K2, oc, uh, ex, XS, h, yy)
            code = 0  # recording.stop_codes: 2 (FAILED) if any NaN/inf, else 1 past bound
            for q in range(NY):
                if not math.isfinite(r[q]):
                    code = 2
                elif abs(r[q]) > bound and code == 0:
                    code = 1
            if code:
                bad[i] = code
                break
            yy = r
        for q in range(NY):
            y[i, q] = yy[q]


@numba.njit
def _inverse(ns, gh, J0, J1, J2):
    """analytic_batch._inverse of I − γh J_ss for one lane (ns <= 3), the same operations;
    J0..J2: the Jacobian's columns 2.. (J_ss[a][b] = J_b[2 + a]). Row-major 3 × 3 result."""
    a00, a01, a02 = 1.0 - gh * J0[2], 0.0 - gh * J1[2], 0.0 - gh * J2[2]
    a10, a11, a12 = 0.0 - gh * J0[3], 1.0 - gh * J1[3], 0.0 - gh * J2[3]
    a20, a21, a22 = 0.0 - gh * J0[4], 0.0 - gh * J1[4], 1.0 - gh * J2[4]
    z = 0.0
    if ns == 1:
        return (1.0 / a00, z, z, z, z, z, z, z, z)
    if ns == 2:
        det = a00 * a11 - a01 * a10
        return (a11 / det, -a01 / det, z, -a10 / det, a00 / det, z, z, z, z)
    # c_r = cross(row p, row q), (p, q) = (1, 2), (2, 0), (0, 1); adj's column r is c_r
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    c10, c11, c12 = a21 * a02 - a22 * a01, a22 * a00 - a20 * a02, a20 * a01 - a21 * a00
    c20, c21, c22 = a01 * a12 - a02 * a11, a02 * a10 - a00 * a12, a00 * a11 - a01 * a10
    det = 0.0 + a00 * c00
    det += a01 * c01
    det += a02 * c02
    return (
        c00 / det, c10 / det, c20 / det,
        c01 / det, c11 / det, c21 / det,
        c02 / det, c12 / det, c22 / det,
    )  # fmt: skip
