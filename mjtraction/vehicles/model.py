"""The four-wheel cart's MjModel, built from :class:`Cart4Params` with mujoco.MjSpec.

:func:`build_cart4` loads models/scene4.xml (which includes models/cart4.xml) and sets

- the geometry and masses of the params: the chassis at the vehicle's centre-of-mass
  height h, the wheels at (l_f, ±track/2) and (−l_r, ±track/2), r − h below it, the
  chassis' own inertial offset so that chassis plus wheels balance at its origin;
- the suspension: stiffness k and damping per wheel, and ``springref`` so that each spring
  carries its corner's static sprung load at q = 0 (a preloaded spring: the geometry at
  rest is the nominal one, up to the contacts' millimetre of softness). A corner's load is
  N_f/2 or N_r/2 with N_f = m g l_r / L, N_r = m g l_f / L; the wheel's own weight is on
  the ground, so the spring carries N/2 − m_w g and springref = −(N/2 − m_w g)/k;
- the drive: ``drive`` front, rear or all axles; ``differential`` "open" (per driven axle
  a fixed tendon 0.5·(q_left + q_right) with a motor ``drive_front``/``drive_rear`` on
  it, so each wheel gets half the axle torque whatever their speeds: an ideal open
  differential with massless gears) or "independent" (the MJCF's per-wheel motors
  ``motor_<wheel>`` of the driven wheels). Undriven wheels lose their motor. The
  armature (motor rotor) sits on driven wheels only. Each actuator gets an
  ``actuatorfrc`` sensor ``torque_<actuator>``;
- the torque limit: ``u_max`` [m/s²] of the normalized drive u = r τ / J (J the drive
  inertia, τ the total drive torque) gives each actuator the ctrlrange/forcerange of its
  share of τ_max = J u_max / r;
- a brake: ``brake`` [N m], a dry-friction torque on every wheel hinge (joint
  ``frictionloss``): it opposes rotation and holds a locked wheel while holding needs
  less than ``brake``;
- the contact: "native" (condim 3, each wheel's μ; ``split`` (left, right) scales the
  left and right wheels' μ: a split-μ road) or "injected" (condim 1: normal force only,
  the traction comes from mjtraction.vehicles.cart4).
"""

from __future__ import annotations

import math

import mujoco

from mjtraction import assets
from mjtraction.engines import callback
from mjtraction.engines.cartmodel import (
    CONES,
    CONTACTS,
    GEOM_CONTACT,
    INTEGRATORS,
    NativeContact,
)
from mjtraction.engines.contactpairs import set_pair
from mjtraction.params import check_positive
from mjtraction.vehicles.params import (
    WHEELS,
    Cart4Params,
    check_differential,
    check_split,
    driven_wheels,
)

__all__ = ["actuator_wheels", "build_cart4"]

AXLES = {"front": ("fl", "fr"), "rear": ("rl", "rr")}


def actuator_wheels(drive: str, differential: str) -> dict[str, tuple[str, ...]]:
    """The actuators a drive has and the wheels each turns (an axle's two for "open")."""
    wheels = driven_wheels(drive)
    if check_differential(differential) == "independent":
        return {f"motor_{w}": (w,) for w in wheels}
    return {f"drive_{a}": ws for a, ws in AXLES.items() if ws[0] in wheels}


def build_cart4(
    params: Cart4Params | None = None,
    *,
    drive: str = "rear",
    differential: str = "open",
    contact: str = "injected",
    mu: float = 1.0 / 9.81,
    split: tuple[float, float] | None = None,
    brake: float = 0.0,
    u_max: float | None = None,
    dt: float = 1e-3,
    integrator: str = "Euler",
    native: NativeContact | None = None,
) -> mujoco.MjModel:
    """Compile models/scene4.xml with ``params`` (see the module doc for each option).

    mu: the road's friction coefficient [-] (native contact); split: (left, right) scale
    factors of it; brake: dry-friction brake torque per wheel [N m]; u_max: drive limit
    [m/s²] (None: unlimited); dt: time step [s]; native: the native mode's contact settings
    (default :class:`~mjtraction.engines.cartmodel.NativeContact`, the one-axle cart's), set
    on the wheel-floor pairs. Injected friction keeps the frictionless condim-1 normal of
    before issue 24 (:data:`~mjtraction.engines.cartmodel.GEOM_CONTACT`'s solref/solimp):
    it carries no friction, so nothing there hops.
    """
    p = Cart4Params() if params is None else params
    if not isinstance(p, Cart4Params):
        raise ValueError(f"params must be a Cart4Params, got {p!r}")
    acts = actuator_wheels(drive, differential)
    if contact not in CONTACTS:
        raise ValueError(f"contact must be one of {', '.join(CONTACTS)}, got {contact!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    split = check_split(split)
    mu = check_positive("mu", mu)
    if mu * max(split or (1.0,)) > 10.0:
        raise ValueError(f"mu = {mu:g} (times the split scale) is not a friction coefficient")
    brake = check_positive("brake", brake, allow_zero=True)
    dt = check_positive("dt", dt)
    if u_max is not None:
        u_max = check_positive("u_max", u_max)
    # the wheel-floor pairs collide; injected friction keeps the stiff frictionless normal
    native = NativeContact.of(native) if contact == "native" else GEOM_CONTACT
    L, lf, lr, h, r = p.wheelbase, p.cg_front, p.cg_rear, p.cg_height, p.radius

    spec = mujoco.MjSpec.from_file(str(assets.scene4_path()))
    opt = spec.option
    opt.timestep = dt
    opt.integrator = INTEGRATORS[integrator]
    opt.gravity = [0.0, 0.0, -p.g]
    opt.impratio = native.impratio
    opt.noslip_iterations = int(native.noslip_iterations) if contact == "native" else 0
    opt.cone = CONES[native.cone]

    chassis = spec.body("chassis")
    chassis.pos = [0.0, 0.0, h]
    cx, cz = p.chassis_com()
    chassis.ipos = [cx, 0.0, cz]
    chassis.mass = p.chassis_mass
    chassis.inertia = [p.chassis_ixx, p.chassis_iyy, p.chassis_izz]
    half = 0.5 * p.track
    for name, x in (("front_axle", lf), ("rear_axle", -lr)):
        g = spec.geom(name)
        g.fromto = [x, -half + 0.02, r - h, x, half - 0.02, r - h]
    box = spec.geom("chassis_box")
    box.size = [0.5 * L + 0.05, max(0.5 * half, 0.02), box.size[2]]
    box.pos = [0.5 * (lf - lr), 0.0, box.pos[2]]

    driven = driven_wheels(drive)
    for w in WHEELS:
        front, left = w[0] == "f", w[1] == "l"
        body = spec.body(f"wheel_{w}")
        body.pos = [lf if front else -lr, half if left else -half, r - h]
        body.mass = p.wheel_mass
        body.inertia = [p.wheel_inertia] * 3
        load = (p.static_front if front else p.static_rear) / 2.0
        susp = spec.joint(f"susp_{w}")
        susp.stiffness = [p.stiffness, 0.0, 0.0]
        susp.damping = [p.damping, 0.0, 0.0]
        susp.springref = -(load - p.wheel_mass * p.g) / p.stiffness
        spin = spec.joint(f"spin_{w}")
        spin.armature = p.armature if w in driven else 0.0
        spin.frictionloss = brake
        geom = spec.geom(f"contact_{w}")
        geom.size = [r, 0.0, 0.0]
        geom.solref = list(native.applied(dt).solref)
        geom.solimp = list(native.solimp)
        if contact == "native":
            geom.condim = native.condim
            scale = 1.0 if split is None else split[0 if left else 1]
            geom.friction = [mu * scale, 0.0, 0.0]
        else:
            geom.condim = 1
            geom.friction = [0.0, 0.0, 0.0]
        set_pair(spec.pair(f"contact_{w}_floor"), geom, native)
        tyre = spec.geom(f"tyre_{w}")
        tyre.size = [r, tyre.size[1], 0.0]
        spoke = spec.geom(f"spoke_{w}")
        spoke.size = [0.85 * r, spoke.size[1], spoke.size[2]]

    # Actuators: keep or add the drive's, drop the rest.
    tau_max = None if u_max is None else p.drive_inertia(drive) * u_max / r
    for w in WHEELS:
        if f"motor_{w}" not in acts:
            spec.delete(spec.actuator(f"motor_{w}"))
    for name, wheels in acts.items():
        if name.startswith("drive_"):
            tendon = spec.add_tendon(name=f"diff_{name[6:]}")
            for w in wheels:
                tendon.wrap_joint(f"spin_{w}", 0.5)
            act = spec.add_actuator(
                name=name, target=tendon.name, trntype=mujoco.mjtTrn.mjTRN_TENDON
            )
            act.set_to_motor()
        act = spec.actuator(name)
        if tau_max is None:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        else:
            share = tau_max * len(wheels) / len(driven)
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-share, share]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-share, share]
        spec.add_sensor(
            name=f"torque_{name}",
            type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
            objname=name,
        )
    home = spec.key("home")
    qpos = [0.0, 0.0, h, 1.0, 0.0, 0.0, 0.0] + [0.0] * 8
    home.qpos = qpos
    with callback.exclusive():  # the compiler runs mj_forward: no Python callback there
        model = spec.compile()
    if model.nu != len(acts) or not math.isclose(model.body("chassis").subtreemass[0], p.mass):
        raise ValueError("models/cart4.xml does not have the structure build_cart4 expects")
    return model
