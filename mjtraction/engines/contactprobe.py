"""How well native contact keeps a spinning wheel on the ground (issue 24).

:func:`probe` drives the one-axle cart from rest with a constant drive ``demand`` times what
the road can take (u = demand·c·g·μ, so that the wheel slips at (demand − 1)·c·g·μ) on
native contact, and measures over the last ``window`` seconds, every physics step:

- ``contact``: the share of steps in which every drive wheel has a contact pushing
  (normal force > 0) [-];
- ``normal_rms``: the RMS of (Σ normal force − m g cos θ) over m g [-] (θ = 0 here);
- ``peak_traction``: max over steps of Σ |tangential force| / (μ m g) [-] (the static
  load's friction; 1 on a Coulomb contact that stays down);
- ``cone``: max over contacts and steps of |f_t| / (μ f_n) [-] (the solver's cone);
- ``slip``: the slip velocity r ω − v at the end [m/s], and ``slip_coulomb``, the same on
  the injected engine with Coulomb friction (constant torque from rest, same dt), so
  ``slip_error`` = slip / slip_coulomb − 1 [-];
- ``accel``: the cart's mean acceleration over the window over g μ [-] (1: Coulomb).

``variant`` edits the compiled model before it settles (what the MJCF does not expose as
a :class:`~.cartmodel.NativeContact` setting): :data:`GEOMS` (the wheels' collision shape),
``lift_armature`` [kg] (extra vertical inertia on the lift joint), ``lift_damping`` [N s/m].
scripts/bench_native_contact.py tabulates it; docs/mujoco.md has the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from mjtraction.case import Case
from mjtraction.engines import callback
from mjtraction.engines.cartmodel import NativeContact, build_model, physical_params, rest_pose
from mjtraction.engines.contactpairs import friction_schedule
from mjtraction.params import check_positive

__all__ = ["GEOMS", "Probe", "Variant", "probe", "probe4"]

GEOMS = ("sphere", "cylinder", "capsule", "ellipsoid")
_HALF_WIDTH = 0.02  # [m] the cylinder/capsule's half width (the visual tyre's)


@dataclass(frozen=True)
class Variant:
    """Model edits outside NativeContact (see the module doc).

    geom: the wheels' collision shape, one of :data:`GEOMS` (cylinder/capsule axis on the axle)
    lift_armature: added vertical inertia on the lift joint [kg], >= 0
    lift_damping: damping on the lift joint [N s/m], >= 0
    """

    geom: str = "sphere"
    lift_armature: float = 0.0
    lift_damping: float = 0.0

    def __post_init__(self) -> None:
        if self.geom not in GEOMS:
            raise ValueError(f"geom must be one of {', '.join(GEOMS)}, got {self.geom!r}")
        for name in ("lift_armature", "lift_damping"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True)
class Probe:
    """What :func:`probe` measured (module doc for each field)."""

    contact: float
    normal_rms: float
    peak_traction: float
    cone: float
    slip: float
    slip_coulomb: float
    accel: float
    extra: dict = field(default_factory=dict)

    @property
    def slip_error(self) -> float:
        return self.slip / self.slip_coulomb - 1.0


def _edit(model: mujoco.MjModel, variant: Variant, r: float) -> None:
    wheels = [model.geom(f"wheel_{s}").id for s in ("left", "right")]
    if variant.geom != "sphere":
        kind = {
            "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
            "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
            "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
        }[variant.geom]
        for g in wheels:
            model.geom_type[g] = kind
            if variant.geom == "ellipsoid":  # radius r in x and z, thin along the axle
                model.geom_size[g] = [r, _HALF_WIDTH, r]
            else:  # the axis along the axle (y): z rotated onto y
                model.geom_size[g] = [r, _HALF_WIDTH, 0.0]
                model.geom_quat[g] = [math.sqrt(0.5), -math.sqrt(0.5), 0.0, 0.0]
            model.geom_rbound[g] = r + _HALF_WIDTH
    lift = model.joint("lift")
    model.dof_armature[lift.dofadr[0]] += variant.lift_armature
    model.dof_damping[lift.dofadr[0]] = variant.lift_damping


def _contacts(model, data, wheels: set[int], f6: np.ndarray) -> tuple[int, float, float, float]:
    """(wheels pushing, Σ f_n, Σ |f_t|, max |f_t|/(μ f_n)) at the present step."""
    touching, fn, ft, cone = set(), 0.0, 0.0, 0.0
    for j in range(data.ncon):
        c = data.contact[j]
        w = c.geom1 if c.geom1 in wheels else (c.geom2 if c.geom2 in wheels else -1)
        if w < 0:
            continue
        mujoco.mj_contactForce(model, data, j, f6)
        t = math.hypot(f6[1], f6[2])
        if f6[0] > 0.0:
            touching.add(w)
            cone = max(cone, t / (c.friction[0] * f6[0]))
        fn += f6[0]
        ft += t
    return len(touching), fn, ft, cone


def _coulomb_slip(case: Case, torque: float, n: int, dt: float) -> float:
    """The injected engine's slip after n steps of constant torque from rest (Coulomb)."""
    from mjtraction.engines.cart import Cart  # lazy: cart imports this package's modules

    cart = Cart(case, contact="injected", physics_dt=dt, compiled=False)
    for _ in range(n):
        obs = cart.step(torque)
    return cart.r * obs["axle_vel"] - obs["cart_vel"]


def probe(
    mu: float,
    demand: float,
    *,
    native: NativeContact | None = None,
    variant: Variant | None = None,
    dt: float = 1e-3,
    integrator: str = "Euler",
    c: float = 1.0,
    duration: float = 3.0,
    window: float = 2.0,
    coulomb: bool = True,
) -> Probe:
    """Constant drive ``demand``·c·g·μ from rest on native contact (module doc).

    mu: the road's friction coefficient [-] > 0; demand: drive over the road's limit [-] > 0
    dt: physics step [s]; duration, window: run length and the measured tail [s]
    coulomb: also run the injected Coulomb engine for ``slip_coulomb`` (else NaN)
    """
    check_positive("mu", mu)
    check_positive("demand", demand)
    check_positive("duration", duration)
    if not 0.0 < window <= duration:
        raise ValueError(f"window must be in (0, duration = {duration:g}] [s], got {window!r}")
    variant = variant or Variant()
    g = 9.81
    case = Case.from_specs(c=c, g_mu_max=g * mu, output_dt=dt, duration=duration)
    phys = physical_params(case)
    model = build_model(phys, "native", dt=dt, integrator=integrator, native=native)
    _edit(model, variant, phys.r)
    data = mujoco.MjData(model)
    home, sink = rest_pose(model, data, 0.3)
    r_eff = phys.r - 0.5 * sink  # the contact point sits at mid-penetration
    mujoco.mj_resetData(model, data)
    data.qpos[:] = home
    u = demand * phys.c * g * mu
    torque = phys.torque_from_u(u)
    data.ctrl[0] = torque
    iv = int(model.jnt_dofadr[model.joint("slide").id])
    iw = int(model.jnt_dofadr[model.joint("axle").id])
    wheels = {int(model.geom(f"wheel_{s}").id) for s in ("left", "right")}
    schedule = friction_schedule(model, native or NativeContact(), phys.c * g * mu)
    n, tail = round(duration / dt), round(window / dt)
    weight = phys.m * g
    f6 = np.zeros(6)
    ok = 0
    normal = np.empty(tail)
    traction = np.empty(tail)
    cone = 0.0
    with callback.exclusive():  # no passive callback: native contact needs none
        for i in range(n):
            if schedule is not None:
                schedule(phys.r * data.qvel[iw] - data.qvel[iv], u)
            mujoco.mj_step(model, data)
            k = i - (n - tail)
            if k < 0:
                continue
            if k == 0:
                v0 = float(data.qvel[iv])
            touching, normal[k], traction[k], cone_k = _contacts(model, data, wheels, f6)
            ok += touching == len(wheels)
            cone = max(cone, cone_k)
    slip = r_eff * float(data.qvel[iw]) - float(data.qvel[iv])
    accel = (float(data.qvel[iv]) - v0) / ((tail - 1) * dt) / (g * mu)
    return Probe(
        contact=ok / tail,
        normal_rms=float(np.sqrt(np.mean((normal - weight) ** 2)) / weight),
        peak_traction=float(traction.max() / (mu * weight)),
        cone=cone,
        slip=slip,
        slip_coulomb=_coulomb_slip(case, torque, n, dt) if coulomb else math.nan,
        accel=accel,
    )


def probe4(
    mu: float,
    demand: float,
    *,
    native: NativeContact | None = None,
    drive: str = "rear",
    duration: float = 3.0,
    window: float = 2.0,
    coulomb: bool = True,
) -> Probe:
    """The four-wheel cart's :func:`probe`: constant total torque demand·c·g·μ·J/r on the
    ``drive`` wheels from rest. contact = share of steps with every driven wheel pushing,
    normal_rms over the whole cart's m g, peak_traction = max Σ|F_i| / (μ m g), cone = max
    over steps of Σ_driven |F_i| / (μ Σ_driven N_i) (1: the driven wheels slide on the cone),
    slip = the driven wheels' mean slip at the end, slip_coulomb the same on the injected
    engine with Coulomb friction (``coulomb``), accel over g μ, extra["yaw"] the largest
    |yaw| [rad] (a spinning rear axle has no lateral grip: the car spins out, e-folding at
    m l_f v / (I_z + m l_f²), docs/vehicles.md; the grid keeps its runs short of that)."""
    from mjtraction.vehicles.cart4 import Cart4  # lazy: vehicles imports the engines

    check_positive("mu", mu)
    check_positive("demand", demand)
    if not 0.0 < window <= duration:
        raise ValueError(f"window must be in (0, duration = {duration:g}] [s], got {window!r}")
    g = 9.81
    case = Case.from_specs(g_mu_max=g * mu, output_dt=1e-3, duration=duration)
    cart = Cart4(case, drive=drive, contact="native", native=native)
    torque = cart.torque_per_u * demand * cart.c * g * mu
    n, tail = round(duration / 1e-3), round(window / 1e-3)
    weight = cart.mass * g
    driven = list(cart.driven)
    ok, normal, traction = 0, np.empty(tail), np.empty(tail)
    cone = yaw = 0.0
    for i in range(n):
        obs = cart.step(torque)
        yaw = max(yaw, abs(obs["yaw"]))
        k = i - (n - tail)
        if k < 0:
            continue
        if k == 0:
            v0 = obs["v"]
        ok += all(cart.normal[j] > 0.0 for j in driven)
        normal[k] = cart.normal.sum()
        traction[k] = np.abs(cart.traction).sum()
        n_d = sum(cart.normal[j] for j in driven)
        if n_d > 0.0:
            cone = max(cone, sum(abs(cart.traction[j]) for j in driven) / (mu * n_d))
    slip = float(np.mean([cart.slip[j] for j in driven]))
    slip_c = math.nan
    if coulomb:
        ref_case = Case.from_specs(
            friction="coulomb", g_mu_max=g * mu, output_dt=1e-3, duration=duration
        )
        ref = Cart4(ref_case, drive=drive, contact="injected")
        for _ in range(n):
            ref.step(torque)
        slip_c = float(np.mean([ref.slip[j] for j in driven]))
    return Probe(
        contact=ok / tail,
        normal_rms=float(np.sqrt(np.mean((normal - weight) ** 2)) / weight),
        peak_traction=float(traction.max() / (mu * weight)),
        cone=cone,
        slip=slip,
        slip_coulomb=slip_c,
        accel=(obs["v"] - v0) / ((tail - 1) * 1e-3) / (g * mu),
        extra={"yaw": yaw},
    )
