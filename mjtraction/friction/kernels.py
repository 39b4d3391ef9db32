"""The built-in friction models' equations, one scalar kernel each (see mjtraction.scalar.kernel).

Plain Python on floats: ``math``, ``abs``, ``if``. Parameters first, in the order of the
model's ``kernel_fields``, then (v_s, z, v, hold) for a force, (v_s, z) for a state rate,
(v_s, z, dt) for a state step, (v_s,) for a steady state. Helpers shared by several
kernels are ``register_jitable``: plain functions for Python, compiled inside numba.
"""

from __future__ import annotations

import math

from mjtraction.friction.base import exp_step
from mjtraction.scalar.jit import register_jitable
from mjtraction.scalar.kernel import Kernel, kernel


@register_jitable
def _sgn(x: float, eps: float) -> float:
    """sgn(x), smoothed as tanh(x/eps) when eps > 0."""
    if eps > 0:
        return math.tanh(x / eps)
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@register_jitable
def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


@register_jitable
def magic_formula(B, C, E, rho):
    """Pacejka's curve with peak 1, sin(C atan(Bρ − E(Bρ − atan Bρ))): the adhesion
    model's shape, also what the friction estimator and the MPC assume."""
    br = B * rho
    return math.sin(C * math.atan(br - E * (br - math.atan(br))))


adhesion_shape = Kernel(magic_formula, 4)  # (B, C, E, ρ) -> φ1(ρ), over lanes: .lanes


@register_jitable
def burckhardt(c1, c2, c3, lam):
    """Burckhardt's curve μ(λ) = c1 (1 − e^{−c2 λ}) − c3 λ [-] at slip ratio λ in [0, 1]."""
    return -c1 * math.expm1(-c2 * lam) - c3 * lam


@register_jitable
def burckhardt_peak_slip(c1, c2, c3):
    """λ* [-], where Burckhardt's μ peaks on [0, 1]: μ'(λ) = c1 c2 e^{−c2 λ} − c3 = 0 at
    λ = ln(c1 c2 / c3) / c2 (μ'' < 0: a maximum); 1 where that lies beyond 1 or c3 = 0
    (μ rises over the whole range, as on Burckhardt's ice)."""
    if c3 <= 0.0:
        return 1.0
    lam = math.log(c1 * c2 / c3) / c2
    return lam if lam < 1.0 else 1.0


# --------------------------------------------------------------------------- kernels
@kernel(9)
def _adhesion_force(level, B, C, E, v_min, vs, z, v, hold):
    return level * magic_formula(B, C, E, vs / max(abs(v), v_min))


@kernel(9)
def _burckhardt_force(level, c1, c2, c3, v_min, vs, z, v, hold):
    rho = vs / max(abs(v), v_min)
    lam = min(abs(rho), 1.0)  # the curve's own range; held at its λ = 1 value beyond
    mu = burckhardt(c1, c2, c3, lam) / burckhardt(c1, c2, c3, burckhardt_peak_slip(c1, c2, c3))
    return level * mu if rho >= 0.0 else -(level * mu)


@kernel(8)
def _coulomb_force(level, stiction, eps, stick_rate, vs, z, v, hold):
    b = stiction * level if abs(vs) < eps else level
    return _clip(hold + stick_rate * vs, -b, b)


@kernel(6)
def _soft_coulomb_force(level, sharpness, vs, z, v, hold):
    return level * math.tanh(sharpness * vs)


@register_jitable
def _hysteresis_branches(level, breakaway, v_peak, vs):
    s = abs(vs) / v_peak
    psi = s * math.exp(1.0 - s)
    return level * psi, level * (breakaway + (1.0 - breakaway) * psi)


@kernel(9)
def _hysteresis_force(level, breakaway, v_peak, eps, stick_rate, vs, z, v, hold):
    lo, hi = _hysteresis_branches(level, breakaway, v_peak, vs)
    if abs(vs) < eps:
        return _clip(hold + stick_rate * vs, -hi, hi)  # hi ≈ a·level near zero slip
    sgn = 1.0 if vs > 0 else -1.0  # for v_s < 0 the loop is mirrored: [-hi, -lo]
    return sgn * _clip(sgn * hold, lo, hi)


@kernel(5)
def _hysteresis_lower(level, breakaway, v_peak, eps, vs):
    return _hysteresis_branches(level, breakaway, v_peak, vs)[0]


@kernel(5)
def _hysteresis_upper(level, breakaway, v_peak, eps, vs):
    return _hysteresis_branches(level, breakaway, v_peak, vs)[1]


@kernel(8)
def _friedland_force(level, decay, K, eps, vs, z, v, hold):
    return 0.5 * level * (_sgn(vs, eps) + _sgn(K * z, eps)) * math.exp(-decay * abs(vs))


@kernel(6)
def _friedland_dz(level, decay, K, eps, vs, z):
    return -K * z + vs


@kernel(7)
def _friedland_advance(level, decay, K, eps, vs, z, dt):
    return exp_step(z, vs, K, dt)


@kernel(5)
def _friedland_steady(level, decay, K, eps, vs):
    return vs / K


@register_jitable
def _lugre_rate(sigma0, stiction, v_stribeck, vs):
    """σ0 |v_s| / g(v_s), g(v) = 1 + (Fs/Fc − 1) e^{−(v/vs)²} [1/s]."""
    q = vs / v_stribeck
    return sigma0 * abs(vs) / (1.0 + (stiction - 1.0) * math.exp(-q * q))


@register_jitable
def _fading(damping, v_damping, vs):
    """Olsson et al.'s velocity-dependent damping, damping·e^{−(v_s/v_damping)²} [s/m]
    (v_damping = inf: constant damping, the 1995 form)."""
    q = vs / v_damping
    return damping * math.exp(-q * q)


@kernel(11)
def _lugre_force(level, sigma0, sigma1, sigma2, stiction, v_stribeck, v_damping, vs, z, v, hold):
    zdot = vs - _lugre_rate(sigma0, stiction, v_stribeck, vs) * z
    return level * (sigma0 * z + _fading(sigma1, v_damping, vs) * zdot + sigma2 * vs)


@kernel(9)
def _lugre_dz(level, sigma0, sigma1, sigma2, stiction, v_stribeck, v_damping, vs, z):
    return vs - _lugre_rate(sigma0, stiction, v_stribeck, vs) * z


@kernel(10)
def _lugre_advance(level, sigma0, sigma1, sigma2, stiction, v_stribeck, v_damping, vs, z, dt):
    return exp_step(z, vs, _lugre_rate(sigma0, stiction, v_stribeck, vs), dt)


@kernel(8)
def _lugre_steady(level, sigma0, sigma1, sigma2, stiction, v_stribeck, v_damping, vs):
    b = _lugre_rate(sigma0, stiction, v_stribeck, vs)
    return vs / b if b > 0 else 0.0


@register_jitable
def _reset_held(z_max, vs, z):
    return abs(z) >= z_max and z * vs > 0


@kernel(9)
def _reset_force(level, z_max, damping, stiction, v_damping, vs, z, v, hold):
    boost = stiction if abs(z) < z_max else 1.0
    zdot = 0.0 if _reset_held(z_max, vs, z) else vs
    return level * (boost * _clip(z / z_max, -1.0, 1.0) + _fading(damping, v_damping, vs) * zdot)


@kernel(7)
def _reset_dz(level, z_max, damping, stiction, v_damping, vs, z):
    return 0.0 if _reset_held(z_max, vs, z) else vs


@kernel(8)
def _reset_advance(level, z_max, damping, stiction, v_damping, vs, z, dt):
    return _clip(z + vs * dt, -z_max, z_max)


@kernel(6)
def _reset_steady(level, z_max, damping, stiction, v_damping, vs):
    return z_max if vs > 0 else (-z_max if vs < 0 else 0.0)


@register_jitable
def lugre_tyre_mu(sigma0, sigma2, mu_c, mu_s, v_stribeck, alpha, patch, v_min, vr, w):
    """The distributed LuGre tyre's steady-state μ = F/F_n [-] at slip velocity v_r [m/s]
    and rim speed w = |ω r| [m/s] (uniform normal load over the patch; module doc of
    :mod:`mjtraction.friction.tyres`): sgn(v_r) g(v_r) Φ(x) + σ2 v_r, Φ(x) = 1 − (1 − e^{−x})/x,
    x = σ0 |v_r| L / (g(v_r) max(w, v_min)), g(v) = μc + (μs − μc) e^{−|v/vs|^α}; the
    viscous term's |v_r| is held at 100 m/s (so the traction is bounded)."""
    avr = abs(vr)
    if avr == 0.0:
        return 0.0
    g = mu_c + (mu_s - mu_c) * math.exp(-((avr / v_stribeck) ** alpha))
    x = sigma0 * avr * patch / (g * max(w, v_min))
    phi = x * (0.5 - x / 6.0) if x < 1e-6 else 1.0 + math.expm1(-x) / x
    visc = sigma2 * (avr if avr < 100.0 else 100.0)
    mu = g * phi + visc
    return mu if vr > 0.0 else -mu


@kernel(13)
def _lugre_tyre_force(
    level, sigma0, sigma2, mu_c, mu_s, v_stribeck, alpha, patch, v_min, vs, z, v, hold
):
    mu = lugre_tyre_mu(sigma0, sigma2, mu_c, mu_s, v_stribeck, alpha, patch, v_min, vs, abs(v + vs))
    return level * mu / mu_s
