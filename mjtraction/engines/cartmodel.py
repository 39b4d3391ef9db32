"""The MJCF cart as the engines compile it: parameters through mujoco.MjSpec.

:func:`build_model` loads models/scene.xml (which includes models/cart.xml) and sets the
physical parameters (m, J, r, g, μ), the contact mode, the time step and integrator, and the
torque limit as the motor's ``ctrlrange``/``forcerange``. :func:`physical_params` maps a
normalized :class:`~mjtraction.case.Case` to a physical cart. Two contact modes:

- ``"injected"``: the traction of ``case.friction`` is added by the engine (passive
  callback or ``qfrc_applied``), +m·a on the slide joint and −r·m·a on the axle, with the
  normal force m·g cos θ (the paper's assumption, section 3.1; θ the grade). By default
  contact-free (``wheel_contacts=False``): the ``lift`` joint is removed, so the chassis
  rides at the road's height on its ``slide`` joint alone, and MuJoCo's contact pipeline is
  disabled (``mjDSBL_CONTACT``): no collision, no constraint, nefc = 0. With
  ``wheel_contacts=True`` the wheels keep frictionless contacts (condim 1: normal force
  only) that carry the weight on the ``lift`` joint. Both give the same x and axle
  dynamics (derived in :func:`build_model`; docs/mujoco.md).
- ``"native"``: MuJoCo's own frictional contact with μ = g·μmax / g. :class:`NativeContact`
  holds the settings that make it as Coulomb-like as MuJoCo allows (docs/mujoco.md).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from mjtraction import assets
from mjtraction.case import Case
from mjtraction.engines import callback
from mjtraction.engines.contactpairs import set_pair
from mjtraction.params import PhysicalParams, check_finite, check_positive

__all__ = [
    "CONTACTS",
    "C_ONE",
    "GEOM_CONTACT",
    "INTEGRATORS",
    "SENSORS",
    "SLIP_RED",
    "NativeContact",
    "build_model",
    "check_model",
    "has_contacts",
    "physical_params",
    "rest_pose",
    "rest_rgba",
    "slip_rgba",
]

CONTACTS = ("injected", "native")
CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
}
SENSORS = ("cart_pos", "cart_vel", "axle_vel", "drive_torque")
C_ONE = 1.0 + 1e-3
"""The c a case with c = 1 (J → ∞) is simulated with: J = 1000·m r². Eq. (17)'s slip rate
differs by 0.1%, and rolling acceleration u/c by 0.1% (docs/mujoco.md)."""

DEFAULT_M = 1.0  # [kg]
DEFAULT_R = 0.1  # [m]
DEFAULT_G = 9.81  # [m/s²]
AXLE_MASS_FRACTION = 0.1  # the drive axle and wheels' share of m
FRICTION_SOLREF = (0.3, 1.0)
"""The wheel-floor pairs' solreffriction (time constant [s], damping ratio): b = 222 1/s at
solimp d = 0.03, about the old contact's 200 (scripts/bench_native_contact.py, docs/mujoco.md
"Why a spinning wheel hopped")."""
FRICTION_CEILING = 1.2
"""NativeContact.friction_ceiling's default [-]: above 1 so that a regripping wheel stays on
the cone (the drive against the slip is added on top, friction_schedule)."""


# --------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class NativeContact:
    """Contact settings of the native-friction mode (docs/mujoco.md says why each).

    condim: 3 (sliding friction in the contact plane; the sphere has one contact point)
    impratio: frictional-to-normal impedance ratio [-], > 0 (larger: stiffer friction)
    noslip_iterations: post-solver iterations that remove tangential creep [-], >= 0
    solref: (time constant [s], damping ratio [-]) of the contact; the time constant is
        raised to 2·dt when smaller (MuJoCo's own stability floor)
    solimp: (d0, dwidth, width [m], midpoint, power) impedance of the contact
    cone: friction cone, 'elliptic' (|f_t| <= μ f_n, the MJCF's) or 'pyramidal'
    solreffriction: (time constant [s], damping ratio [-]) of the friction rows alone (the
        wheel-floor <pair>s' solreffriction): their reference is −b·v_s with
        b = 2/(d_max·time constant), so a longer time constant asks a spinning wheel for
        less deceleration, which the convex solver would partly buy with normal force (the
        hop, docs/mujoco.md); (0, 0): the contact's solref (MuJoCo's own default)
    margin: contact margin [m], >= 0 (the pairs' margin; 0: contact at touch)
    friction_ceiling: the most deceleration the friction rows may ask of a slipping wheel,
        in units of the road's c·g·μ [-], >= 0 (0: MuJoCo's fixed reference −b·v_s). The
        engine lengthens the pairs' friction time constant each step so that
        b·|v_s| <= ceiling·c·g·μ (:func:`.contactpairs.friction_schedule`): b stays the
        static one near zero slip (stiction as before), and a ceiling above 1 keeps a
        regripping wheel on the cone, so its slip falls at the Coulomb rate
    """

    condim: int = 3
    impratio: float = 1e6
    noslip_iterations: int = 0
    solref: tuple[float, float] = (0.005, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.03, 0.03, 0.001, 0.5, 2.0)
    cone: str = "elliptic"
    solreffriction: tuple[float, float] = FRICTION_SOLREF
    margin: float = 0.0
    friction_ceiling: float = FRICTION_CEILING

    def __post_init__(self) -> None:
        if self.cone not in CONES:
            raise ValueError(f"cone must be one of {', '.join(CONES)}, got {self.cone!r}")
        if self.condim not in (3, 4, 6):
            raise ValueError(f"condim must be 3, 4 or 6 for frictional contact, got {self.condim}")
        check_positive("impratio", self.impratio)
        if int(self.noslip_iterations) != self.noslip_iterations or self.noslip_iterations < 0:
            raise ValueError(
                f"noslip_iterations must be an integer >= 0, got {self.noslip_iterations}"
            )
        if len(self.solref) != 2 or len(self.solimp) != 5:
            raise ValueError("solref needs 2 numbers and solimp 5")
        check_positive("solref time constant", self.solref[0])
        check_positive("solref damping ratio", self.solref[1])
        if not all(math.isfinite(float(x)) for x in (*self.solref, *self.solimp)):
            raise ValueError(f"solref and solimp must be finite, got {self.solref}, {self.solimp}")
        d0, dw, width, mid, power = (float(x) for x in self.solimp)
        if not (0 < d0 < 1 and 0 < dw < 1):
            raise ValueError(f"solimp d0 and dwidth must be in (0, 1), got {self.solimp[:2]}")
        if not width > 0:
            raise ValueError(f"solimp width must be > 0 [m], got {width!r}")
        if not 0 < mid < 1:
            raise ValueError(f"solimp midpoint must be in (0, 1), got {mid!r}")
        if not power >= 1:
            raise ValueError(f"solimp power must be >= 1, got {power!r}")
        if len(self.solreffriction) != 2:
            raise ValueError(f"solreffriction needs 2 numbers, got {self.solreffriction!r}")
        tf, zf = (float(x) for x in self.solreffriction)
        if not (
            (tf == 0.0 and zf == 0.0)
            or (tf > 0.0 and zf > 0.0 and math.isfinite(tf) and math.isfinite(zf))
        ):
            raise ValueError(
                "solreffriction must be (0, 0) (the contact's solref) or a positive finite "
                f"(time constant [s], damping ratio), got {self.solreffriction!r}"
            )
        if not (math.isfinite(float(self.margin)) and self.margin >= 0.0):
            raise ValueError(f"margin must be >= 0 [m], got {self.margin!r}")
        if not (math.isfinite(float(self.friction_ceiling)) and self.friction_ceiling >= 0.0):
            raise ValueError(f"friction_ceiling must be >= 0, got {self.friction_ceiling!r}")

    @classmethod
    def of(cls, value: object, default: NativeContact | None = None) -> NativeContact:
        """``value`` as contact settings: a NativeContact as it is, a mapping of its fields
        as ``NativeContact(**value)``, None as ``default`` (else the defaults); anything else
        (or an unknown field) is refused with a TypeError or ValueError naming ``native``."""
        if value is None:
            return default if default is not None else cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            fields = [f.name for f in dataclasses.fields(cls)]
            unknown = sorted(str(k) for k in value if k not in fields)
            if unknown:
                raise ValueError(
                    f"native: unknown NativeContact field(s) {', '.join(unknown)}; "
                    f"allowed: {', '.join(fields)}"
                )
            return cls(**value)
        raise TypeError(
            f"native must be a NativeContact or a mapping of its fields, got {type(value).__name__}"
        )

    def applied(self, dt: float) -> NativeContact:
        """These settings as a model with time step ``dt`` [s] gets them: the solref time
        constant raised to 2·dt when smaller (MuJoCo's own stability floor); itself if
        nothing changes. What a record of a run names (the requested value may differ)."""
        floor = 2.0 * check_positive("dt", dt)
        if self.solref[0] >= floor:
            return self
        return replace(self, solref=(floor, self.solref[1]))


GEOM_CONTACT = NativeContact(
    impratio=100.0,
    solref=(0.01, 1.0),
    solimp=(0.99, 0.999, 0.001, 0.5, 2.0),
    solreffriction=(0.0, 0.0),
    friction_ceiling=0.0,
)
"""The native settings before issue 24 (stiff normal, impratio 100, MuJoCo's fixed friction
reference): the hop's failure side in the tests, and the injected four-wheel cart's
frictionless condim-1 normal (build_cart4 puts its solref/solimp on the pairs)."""


def physical_params(case: Case, physical: PhysicalParams | None = None) -> PhysicalParams:
    """The physical cart for ``case``: m = 1 kg, r = 0.1 m, g = 9.81 m/s² by default.

    J = m r²/(c − 1), with c = 1 (the paper's case study) simulated as :data:`C_ONE`;
    μ = g·μmax / g. A given ``physical`` must have the case's c (any c in (1, 1.01] for a
    case with c = 1) and g·μmax (relative 1e-9): the friction models' levels come from the
    case.
    """
    c, gmu = case.plant.c, case.plant.g_mu_max
    if physical is None:
        c_sim = C_ONE if c == 1.0 else c
        m, r, g = DEFAULT_M, DEFAULT_R, case.road.g
        return PhysicalParams(m=m, J=m * r * r / (c_sim - 1.0), r=r, g=g, mu_max=gmu / g)
    if not isinstance(physical, PhysicalParams):
        raise ValueError(f"physical must be a PhysicalParams, got {physical!r}")
    if c == 1.0:
        if not physical.c <= 1.01:
            raise ValueError(
                f"the case has c = 1; a physical cart for it needs c = 1 + m r²/J <= 1.01, "
                f"got {physical.c:.6g}"
            )
    elif abs(physical.c - c) > 1e-9 * c:
        raise ValueError(f"physical c = {physical.c:.12g} does not match the case's c = {c:g}")
    if abs(physical.g_mu_max - gmu) > 1e-9 * gmu:
        raise ValueError(
            f"physical g·mu_max = {physical.g_mu_max:.12g} does not match the case's "
            f"g_mu_max = {gmu:g}"
        )
    if case.road.resists and abs(physical.g - case.road.g) > 1e-12 * case.road.g:
        raise ValueError(
            f"physical g = {physical.g:g} differs from the road's g = {case.road.g:g}, which "
            "its grade and rolling resistance use: make them equal"
        )
    return physical


def _check_physical(p: PhysicalParams) -> None:
    """Refuse carts MuJoCo would accept but simulate badly (PhysicalParams refuses the rest)."""
    if not isinstance(p, PhysicalParams):
        raise ValueError(f"physical must be a PhysicalParams, got {p!r}")
    for name, value, lo, hi in (
        ("m", p.m, 1e-3, 1e6),
        ("r", p.r, 1e-3, 10.0),
        ("g", p.g, 1e-2, 1e3),
    ):
        if not lo <= value <= hi:
            raise ValueError(
                f"{name} = {value:g} is outside the range the model supports [{lo:g}, {hi:g}]"
            )
    if not p.mu_max <= 10.0:
        raise ValueError(f"mu_max = {p.mu_max:g} is not a friction coefficient (allowed <= 10)")
    if not p.c <= 1e4:
        raise ValueError(f"c = 1 + m r²/J = {p.c:g} is too large (J too small); allowed c <= 1e4")


# --------------------------------------------------------------------------- model
def build_model(
    physical: PhysicalParams,
    contact: str = "injected",
    *,
    dt: float = 1e-3,
    integrator: str = "Euler",
    native: NativeContact | None = None,
    u_max: float | None = None,
    grade: float = 0.0,
    wheel_contacts: bool | None = None,
) -> mujoco.MjModel:
    """Compile models/scene.xml with the cart's parameters set through mujoco.MjSpec.

    physical: the cart (m [kg], J [kg m²], r [m], g [m/s²], μ [-])
    contact: 'injected' (the engine applies the traction) or 'native' (condim 3, μ)
    dt: physics time step [s]; integrator: 'Euler', 'implicitfast' or 'RK4'
    u_max: drive limit [m/s²]: the motor's ctrlrange and forcerange ±J u_max / r [N m]
        (None: unlimited)
    grade: the road's slope [%], positive uphill in +x: gravity tilts to
        g (−sin θ, 0, −cos θ), θ = atan(grade/100), so the road stays the x axis and the
        contacts carry m g cos θ
    wheel_contacts: whether MuJoCo's wheel-floor contacts are simulated. None (default):
        False for 'injected', True for 'native' (its friction is the contact's, so False is
        refused there). False: no ``lift`` joint and ``mjDSBL_CONTACT`` (see below); True
        with 'injected': frictionless condim-1 contacts on the ``lift`` joint.

    Why contact-free injected mode has the same dynamics. With contacts, q = (x, z, φ)
    (slide, lift, axle). The mass matrix is diag(m, m, J): the slides are orthogonal and
    the axle body's centre of mass lies on the hinge axis (tests/test_mujoco.py reads it
    back). The generalized forces are gravity (−m g sin θ, −m g cos θ, 0), the drive
    (0, 0, τ), the injected traction (m a, 0, −r m a) and, on a road, −m e on x and the
    brake on φ. A frictionless contact pushes f_n ≥ 0 along the floor's normal ẑ at the
    contact point p, directly below the wheel centre w on the axle: its generalized force
    is J_pᵀ ẑ f_n with ∂p_z/∂x = 0, ∂p_z/∂z = 1, ∂p_z/∂φ = (ŷ × (p − w))_z = −(p − w)_x = 0,
    i.e. (0, f_n, 0). With M diagonal, f_n enters only z̈: the x and φ equations,
    m ẍ = −m g sin θ + m a − m e and J φ̈ = τ − r m a − brake, do not contain it, on any
    grade. The traction itself reads only (v, ω, x, the friction state, hold), and hold
    (:mod:`.roadforces`) reads the forces on the slide and the axle, which are the same
    terms. Removing z (the chassis held at the road's height; the reaction it needs is the
    m g cos θ the traction's level already assumes) and the contacts leaves those two
    equations unchanged; gravity stays the tilted vector, so its along-road component
    still acts through MuJoCo's bias force. What differs is arithmetic: with contacts
    MuJoCo's solver computes qacc for all three dofs together (to its tolerance 1e-10),
    without them qacc = M⁻¹ qfrc_smooth directly (tests: equal to 1e-9 relative).
    """
    _check_physical(physical)
    if contact not in CONTACTS:
        raise ValueError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
    if wheel_contacts not in (None, True, False):
        raise ValueError(f"wheel_contacts must be True, False or None, got {wheel_contacts!r}")
    if wheel_contacts is None:
        wheel_contacts = contact == "native"
    if contact == "native" and not wheel_contacts:
        raise ValueError(
            "wheel_contacts=False needs contact='injected': the native mode's traction is "
            "MuJoCo's contact friction"
        )
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    dt = check_positive("dt", dt)
    native = NativeContact.of(native)
    m, r, J = physical.m, physical.r, physical.J

    spec = mujoco.MjSpec.from_file(str(assets.scene_path()))
    opt = spec.option
    opt.timestep = dt
    opt.integrator = INTEGRATORS[integrator]
    theta = math.atan(check_finite("grade", grade) / 100.0)
    opt.gravity = [-physical.g * math.sin(theta), 0.0, -physical.g * math.cos(theta)]

    # Masses: the axle (with wheels) is a share of m; its inertia about the axle, a solid
    # sphere pair's 0.4 m_w r² or J/2 if that is smaller, plus armature (the motor rotor,
    # which the paper counts in J) make J exactly.
    m_w = AXLE_MASS_FRACTION * m
    i_w = min(0.4 * m_w * r * r, 0.5 * J)
    cart, axle = spec.body("cart"), spec.body("drive_axle")
    cart.mass = m - m_w
    axle.mass = m_w
    axle.inertia = [i_w, i_w, i_w]
    spec.joint("axle").armature = J - i_w

    # Geometry: wheel radius r sets the axle height; the idler is visual only.
    cart.pos = [0.0, 0.0, r]
    for side in ("left", "right"):
        wheel = spec.geom(f"wheel_{side}")
        wheel.size = [r, 0.0, 0.0]
        tyre = spec.geom(f"tyre_{side}")
        tyre.size = [r, tyre.size[1], 0.0]
        spoke = spec.geom(f"spoke_{side}")
        spoke.size = [0.85 * r, spoke.size[1], spoke.size[2]]
        wheel.solref = list(native.applied(dt).solref)
        wheel.solimp = list(native.solimp)
        if contact == "native":
            wheel.condim = native.condim
            wheel.friction = [physical.mu_max, 0.0, 0.0]
        else:
            wheel.condim = 1
            wheel.friction = [0.0, 0.0, 0.0]
        set_pair(spec.pair(f"wheel_{side}_floor"), wheel, native)
    idler = spec.geom("idler")
    idler.size = [0.5 * r, 0.0, 0.0]
    idler.pos = [idler.pos[0], 0.0, -0.5 * r]
    if contact == "native":
        opt.impratio = native.impratio
        opt.noslip_iterations = int(native.noslip_iterations)
        opt.cone = CONES[native.cone]
    else:
        opt.noslip_iterations = 0
    if not wheel_contacts:  # the weight carried analytically: no lift, no contact pipeline
        spec.delete(spec.joint("lift"))
        home = spec.key("home")
        home.qpos = [0.0] * (len(home.qpos) - 1)
        opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    if u_max is not None:  # the torque limit is the motor's, in the MJCF
        drive = spec.actuator("drive")
        tau = physical.torque_from_u(u_max)
        drive.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        drive.ctrlrange = [-tau, tau]
        drive.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        drive.forcerange = [-tau, tau]
    with callback.exclusive():  # the compiler runs mj_forward: no Python callback there
        model = spec.compile()
    check_model(model)
    return model


def check_model(model: mujoco.MjModel) -> None:
    """Refuse a compiled cart that differs from what the engines assume (a tampered MJCF).

    The engines take u = r τ / J with the motor's torque on the axle alone (gear 1), the
    axle and slide free of damping, friction loss and stiffness, and the cart on the slide
    joint ``slide`` with the drive on ``axle``; with contacts, the weight on ``lift``.
    """
    for name in ("slide", "lift", "axle") if has_contacts(model) else ("slide", "axle"):
        try:
            j = model.joint(name)
        except KeyError:
            raise ValueError(f"models/cart.xml: joint '{name}' is missing") from None
        for what in ("damping", "frictionloss", "stiffness"):
            val = float(np.ravel(getattr(j, what))[0])
            if val != 0.0:
                raise ValueError(
                    f"models/cart.xml: joint '{name}' has {what} = {val:g}; the engines "
                    "assume 0 (the paper's plant has no joint losses)"
                )
    try:
        drive = model.actuator("drive")
    except KeyError:
        raise ValueError("models/cart.xml: actuator 'drive' is missing") from None
    gear = np.asarray(drive.gear, dtype=float)
    if gear[0] != 1.0 or np.any(gear[1:] != 0.0):
        raise ValueError(f"models/cart.xml: actuator 'drive' has gear {gear.tolist()}; 1 assumed")
    if int(model.actuator_trnid[drive.id, 0]) != model.joint("axle").id:
        raise ValueError("models/cart.xml: actuator 'drive' must act on joint 'axle'")
    for name in SENSORS:
        try:
            model.sensor(name)
        except KeyError:
            raise ValueError(f"models/cart.xml: sensor '{name}' is missing") from None


def has_contacts(model: mujoco.MjModel) -> bool:
    """Whether MuJoCo simulates the cart's wheel contacts (False: contact-free injected)."""
    return not model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def rest_pose(
    model: mujoco.MjModel, data: mujoco.MjData, settle_time: float
) -> tuple[np.ndarray, float]:
    """(qpos, δ): the cart at rest, x and the axle angle 0, and the wheels' depth δ [m] in
    their soft contacts after ``settle_time`` [s] of steps without torque or traction (the
    lift joint's −z). Contact-free (no lift), the model's own pose: the wheels touch the
    floor, δ = 0, with nothing to step. ``data`` is reset and left at that pose."""
    mujoco.mj_resetData(model, data)
    if not has_contacts(model):
        return data.qpos.copy(), 0.0
    with callback.exclusive():  # no passive callback at all, a foreign one included
        for _ in range(max(1, round(settle_time / model.opt.timestep))):
            mujoco.mj_step(model, data)
    home = data.qpos.copy()
    home[model.jnt_qposadr[model.joint("slide").id]] = 0.0
    home[model.jnt_qposadr[model.joint("axle").id]] = 0.0
    return home, max(0.0, -float(home[model.jnt_qposadr[model.joint("lift").id]]))


def rest_rgba(model: mujoco.MjModel, geoms: list[int]) -> np.ndarray:
    """The colour each geom shows at rest, (n, 4): its material's where it has one. A geom
    rgba other than the default grey overrides the material, so slip colouring must blend
    from this, not from ``geom_rgba`` (a dark tyre turned light grey at the slightest slip)."""
    return np.array(
        [
            model.mat_rgba[model.geom_matid[g]] if model.geom_matid[g] >= 0 else model.geom_rgba[g]
            for g in geoms
        ]
    )


SLIP_RED = np.array([0.9, 0.1, 0.1, 1.0])  # the wheels' rgba at |v_s| >= slip_full


def slip_rgba(rest: np.ndarray, v_s: float, slip_full: float) -> np.ndarray:
    """The wheels' colours at slip velocity v_s [m/s], the shape of ``rest``: their rest
    colours (:func:`rest_rgba`) blended linearly towards :data:`SLIP_RED` with the share
    min(1, |v_s| / slip_full), slip_full [m/s] > 0; the video scene and the viewer both
    colour the wheels with this, so a slight slip is a slight change of colour."""
    share = min(1.0, abs(float(v_s)) / slip_full)
    return (1.0 - share) * np.asarray(rest, dtype=float) + share * SLIP_RED
