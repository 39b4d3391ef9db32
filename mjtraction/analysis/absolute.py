"""Absolute stability of the slip loop: its Lur'e form, sector bounds of friction, and the
circle and Popov criteria in the frequency domain (python-control's frequency responses).

Derivation (docs/stability.md has it in full). With e = x − x_r and the state
ξ = (e, v, v_s), eqs. (15)-(17) with law (18) (G3 = 0) or (22), unsaturated, are

    ξ' = A ξ + B a,   a = φ(v_s) = g·μ(v_s),   v_s = C ξ,
    A = [[0, 1, 0], [0, 0, 0], [−G1, −G2, −G3]],   B = (0, 1, −c),   C = (0, 0, 1)

(:class:`mjtraction.analysis.sliploop.SlipLoop`: A, B_a, C_a),

a linear system in negative feedback with the friction: with w = −a, v_s = G(s) w and
G(s) = C (sI − A)⁻¹ (−B) = (c s² + G2 s + G1) / (s² (s + G3)), the slip loop of
:func:`mjtraction.analysis.interop.slip_loop_tf`. A friction characteristic in the sector
[k1, k2] (k1 v_s² <= φ(v_s) v_s <= k2 v_s²) is written φ = k1 v_s + ψ, ψ in [0, δ],
δ = k2 − k1, around the loop closed with k1: G_T = G / (1 + k1 G) (loop transformation).

- **Circle criterion** (any φ in the sector, time-varying or with memory): G_T Hurwitz and
  1/δ + Re G_T(jω) > 0 for all ω (strictly, also as ω → ∞). With k2 = ∞ (1/δ = 0) it is
  the non-strict form: G_T strictly positive real, i.e. Hurwitz, Re G_T(jω) > 0 for every
  finite ω and lim ω² Re G_T(jω) > 0 (Khalil, Nonlinear Systems, Lemma 6.1 and Thm 7.1; for
  law (18) that is k1 > G2/c² when G2² >= 2 G1 c, else k1 > 4 G1²/(G2 (4 G1 c − G2²))).
- **Popov criterion** (time-invariant, memoryless φ): G_T Hurwitz and, for some q >= 0,
  1/δ + Re[(1 + jωq) G_T(jω)] > 0 for all ω, the limit ω → ∞ being 1/δ + q c (G_T ~ c/s).

These are *global* statements for a friction that lies in the sector for all slip. Friction
saturates (|φ| <= K), so k1 = 0 globally and neither criterion holds (the loop of law (18)
has a triple pole at 0). On |v_s| <= V the sector is [k1(V), k2] with k1(V) > 0, and
the frequency test says whether absolute stability holds *for that sector*; the region of
steps that stay inside |v_s| <= V (and inside the torque limit) needs the Lyapunov function
behind the criterion, which :mod:`mjtraction.analysis.regions` finds and checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import minimize_scalar

from mjtraction.analysis.interop import require_control
from mjtraction.analysis.sliploop import SlipLoop
from mjtraction.friction import Coulomb, FrictionModel, Hysteresis, SoftCoulomb

__all__ = [
    "FrequencyCertificate",
    "Sector",
    "frequency_test",
    "friction_sector",
    "popov_margin",
    "slip_system",
]


@dataclass(frozen=True)
class Sector:
    """k1 v² <= φ(v)·v <= k2 v² for |v| <= v_max.

    lower: k1 [1/s], >= 0; upper: k2 [1/s], > k1 (inf: no upper bound);
    v_max: the slip range the bounds hold on [m/s] (inf: everywhere);
    memoryless: φ is a time-invariant function of v alone (Popov applies); False for a
    characteristic with memory (hysteresis: the circle criterion only).
    """

    lower: float
    upper: float
    v_max: float = math.inf
    memoryless: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lower) and self.lower >= 0):
            raise ValueError(f"sector lower bound must be finite and >= 0, got {self.lower!r}")
        if not (self.upper > self.lower):
            raise ValueError(
                f"sector upper bound must exceed the lower one ({self.lower!r}), got {self.upper!r}"
            )
        if not (self.v_max > 0):
            raise ValueError(f"sector v_max must be > 0 [m/s], got {self.v_max!r}")

    @property
    def width(self) -> float:
        """δ = k2 − k1 [1/s] (inf without an upper bound)."""
        return self.upper - self.lower


def friction_sector(model: FrictionModel, v_max: float) -> Sector:
    """The tightest sector of a static friction characteristic on |v_s| <= v_max [m/s].

    Closed forms (φ(v)/v is decreasing in |v| for each, so its extremes are at the ends):

    - ``coulomb``, ideal (set-valued at 0, any stiction): φ = K sgn v, [K/V, ∞];
    - ``soft-coulomb``: φ = K tanh(s v), [K tanh(sV)/V, K s];
    - ``hysteresis``: between its branches K ψ(|v|) <= |φ| <= K (b + (1 − b) ψ(|v|)) with
      ψ(s)/s = e^{1 − s/v_p}/v_p decreasing, so [K e^{1 − V/v_p}/v_p, ∞], with memory.

    Other models are refused: adhesion depends on the cart velocity too (φ(v_s/|v|)), and
    LuGre, eqs. (8)-(9) and the reset integrator have a state (no sector in v_s alone).
    """
    if not isinstance(model, FrictionModel):
        raise ValueError(f"model must be a FrictionModel, got {model!r}")
    v = float(v_max)
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"v_max must be finite and > 0 [m/s], got {v_max!r}")
    K = model.level
    if type(model) is Coulomb:
        return Sector(K / v, math.inf, v)
    if type(model) is SoftCoulomb:
        s = model.sharpness
        return Sector(K * math.tanh(s * v) / v, K * s, v)
    if type(model) is Hysteresis:
        return Sector(K * math.exp(1.0 - v / model.v_peak) / model.v_peak, math.inf, v, False)
    raise ValueError(
        f"no sector bound for {model.name} friction: proved regions cover the static models "
        "coulomb, soft-coulomb and hysteresis (adhesion depends on the cart velocity, the "
        "others have a state)"
    )


def slip_system(loop: SlipLoop, k1: float = 0.0):
    """control.StateSpace of G_T = G/(1 + k1 G): input w = −ψ [m/s²], output v_s [m/s]."""
    ct = require_control()
    return ct.ss(
        loop.transformed(k1),
        -loop.B_a[:, None],
        loop.C_a[None, :],
        [[0.0]],
        inputs="w",
        outputs="v_s",
        states=["e", "v", "v_s"],
    )


@dataclass(frozen=True)
class FrequencyCertificate:
    """The frequency-domain test of a sector.

    criterion: 'circle' (q = 0) or 'popov'; q: Popov multiplier [s]; sector: the sector;
    margin: min over ω of (1/δ + Re Z)/(1/δ + |Z|), Z = (1 + jωq) G_T(jω), in [−1, 1]
    (the limit ω → ∞ included; > 0 exactly where the criterion's inequality holds);
    omega: where the minimum is [rad/s] (inf: at the limit);
    hurwitz: G_T is Hurwitz; holds: hurwitz and margin > 0 (absolute stability in the sector).
    """

    criterion: str
    q: float
    sector: Sector
    margin: float
    omega: float
    hurwitz: bool

    @property
    def holds(self) -> bool:
        return self.hurwitz and self.margin > 0


DEFAULT_OMEGA = np.geomspace(1e-4, 1e4, 4001)  # [rad/s]


def popov_margin(
    sys, sector: Sector, q: float = 0.0, omega: ArrayLike | None = None
) -> tuple[float, float, bool]:
    """(margin, ω of the minimum [rad/s], G_T Hurwitz) of the criterion's inequality.

    With Z(jω) = (1 + jωq) G_T(jω), the inequality is 1/δ + Re Z > 0; the margin is its
    scale-free form min over ω of (1/δ + Re Z)/(1/δ + |Z|), in [−1, 1], positive exactly
    where the inequality holds (1: Z real and positive). sys: any SISO python-control
    system G (input w, negative feedback w = −φ(y)); G_T is ``control.feedback(sys,
    sector.lower)``, its frequency response python-control's ``frequency_response`` on
    ``omega`` (default 1e-4..1e4 rad/s, 4001 log points), plus the limit ω → ∞, where
    Z → q C B (relative degree >= 1): margin 1 if 1/δ + q C B > 0, else 0. For the circle
    criterion with an unbounded sector (1/δ = 0, q = 0) the limit is the non-strict one,
    strict positive realness: margin 1 there if C B > 0 and lim ω² Re G_T = −C A B > 0; the
    grid's margin Re Z/|Z| then falls towards 0 at high ω (like 1/ω), so its size says little.
    """
    ct = require_control()
    if not (q >= 0 and math.isfinite(q)):
        raise ValueError(f"Popov multiplier q must be finite and >= 0 [s], got {q!r}")
    w = DEFAULT_OMEGA if omega is None else np.asarray(omega, dtype=float)
    if w.ndim != 1 or w.size < 2 or not np.all(w > 0):
        raise ValueError("omega must be a 1-D array of at least two frequencies > 0 [rad/s]")
    gt = ct.ss(ct.feedback(ct.ss(sys), sector.lower))
    if float(np.abs(gt.D).max()) > 0:
        raise ValueError("popov_margin needs a strictly proper G (D = 0)")
    hurwitz = bool(np.all(np.real(gt.poles()) < 0))
    z = (1.0 + 1j * w * q) * np.asarray(gt.frequency_response(w).complex).ravel()
    inv = 0.0 if math.isinf(sector.upper) else 1.0 / sector.width
    vals = (inv + z.real) / (inv + np.abs(z))
    cb = float((gt.C @ gt.B).item())
    if inv == 0.0 and q == 0.0:  # non-strict circle: Re G_T ~ −C A B/ω², CB > 0 (module doc)
        tail = 1.0 if cb > 0 and -float((gt.C @ gt.A @ gt.B).item()) > 0 else 0.0
    else:
        tail = 1.0 if inv + q * cb > 0 else 0.0
    k = int(np.argmin(vals))
    if tail < vals[k]:
        return tail, math.inf, hurwitz
    return float(vals[k]), float(w[k]), hurwitz


def frequency_test(
    loop: SlipLoop,
    sector: Sector,
    criterion: str = "popov",
    *,
    q: float | None = None,
    omega: ArrayLike | None = None,
) -> FrequencyCertificate:
    """Circle or Popov criterion for the slip loop (no saturation) with friction in ``sector``.

    Popov without ``q``: the q in [0, 1e3] s with the largest margin (bounded scalar search
    on log q after a coarse scan). A memory sector (hysteresis) admits the circle test only.
    """
    if criterion not in ("circle", "popov"):
        raise ValueError(f"criterion must be 'circle' or 'popov', got {criterion!r}")
    if criterion == "popov" and not sector.memoryless:
        raise ValueError("the Popov criterion needs a memoryless friction; use 'circle'")
    sys = slip_system(loop, 0.0)
    if criterion == "circle":
        q = 0.0
    if q is not None:
        m, w, h = popov_margin(sys, sector, q, omega)
        return FrequencyCertificate(criterion, float(q), sector, m, w, h)
    scan = np.concatenate([[0.0], np.geomspace(1e-3, 1e3, 25)])
    margins = [popov_margin(sys, sector, float(x), omega)[0] for x in scan]
    i = int(np.argmax(margins))
    lo = math.log(scan[max(i - 1, 1)])
    hi = math.log(scan[min(i + 1, len(scan) - 1)])
    best = minimize_scalar(
        lambda z: -popov_margin(sys, sector, math.exp(z), omega)[0],
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-4},
    )
    q_best = math.exp(best.x) if -best.fun > margins[i] else float(scan[i])
    m, w, h = popov_margin(sys, sector, q_best, omega)
    return FrequencyCertificate(criterion, q_best, sector, m, w, h)
