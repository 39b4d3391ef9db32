"""Contact-free injected mode (the default) against the same cart with its wheel contacts.

cartmodel.build_model derives why the two give the same dynamics: the frictionless wheel
contacts push only on the ``lift`` joint, and the mass matrix is diagonal, so removing the
lift and the contacts leaves the slide's and the axle's equations unchanged, on any grade
and with the road's forces. The two runs are therefore the same computation but for
MuJoCo's constraint solver, which with contacts finds qacc for the three dofs together
(Newton, tolerance 1e-10) where the contact-free step takes M⁻¹ qfrc_smooth directly: the
difference is rounding, a few ulp of the acceleration per step, which the closed loop
carries on. TOL allows 1e-9 of each signal's scale. Measured over 6 s on every model × law
(18) at steps 3.1 and 3.5 and law (22), Python, compiled and on the road below: at most
5.2e-11 (x of hysteresis under law (22): a 2e-11 m/s velocity difference from its
sticking phases, integrated; 7.7e-11 at 30 s), elsewhere 1.3e-12 or less.
A stick/slip decision flipped by that rounding would move a signal by one step of the
traction (dt · level = 1e-3) and fail.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.engines.cart import Cart
from mjtraction.engines.cart_batch import simulate_batch_mujoco
from mjtraction.engines.cartmodel import build_model, has_contacts, physical_params
from mjtraction.friction import FRICTION_MODELS

FIELDS = ("x", "v", "v_s", "u", "f")
TOL = 1e-9  # relative to max(1, max |signal|): see the module docstring
LAWS = {
    # law (18) at the paper's Figure 6 step (converges) and law (22) at step 50, |u| <= 10
    "pd": dict(controller="pd", x_r=3.1),
    "slip": dict(controller="slip", x_r=50.0, u_max=10.0),
}
ROAD = dict(road="patch:start=0.3,length=0.5,scale=0.3", grade=8.0)


def case_of(friction: str, law: str, duration: float = 3.0, **kw) -> Case:
    return Case.from_specs(friction=friction, duration=duration, **LAWS[law], **kw)


def assert_same(a, b) -> None:
    """Two trajectories (or batch results) equal to TOL of each signal's scale."""
    for f in FIELDS:
        xa, xb = np.asarray(getattr(a, f)), np.asarray(getattr(b, f))
        scale = max(1.0, float(np.max(np.abs(xa))))
        np.testing.assert_allclose(xb, xa, rtol=0, atol=TOL * scale, err_msg=f)


def run_both(case: Case, **options):
    """(contact-free, with contacts) runs and their carts."""
    free = Cart(case, **options)
    held = Cart(case, wheel_contacts=True, **options)
    return free, held, free.run(), held.run()


def check_pair(free, held, a, b) -> None:
    assert not free.wheel_contacts and held.wheel_contacts
    assert free.data.ncon == 0 and free.data.nefc == 0  # MuJoCo saw no contact at all
    assert held.data.ncon == 2  # the two drive wheels
    assert_same(b, a)
    # the wheel speed itself, MuJoCo's axle velocity at the end
    w_free, w_held = free.data.qvel[free._iw], held.data.qvel[held._iw]
    assert abs(w_free - w_held) <= TOL * max(1.0, abs(w_held))
    # the cart went somewhere: not a comparison of two rests (the least, 0.149 m: the LuGre
    # tyre on the 8 % grade's low-μ patch, whose traction at small slip is the softest)
    assert np.ptp(a.x) > 0.1


FAST = [("lugre", "slip"), ("coulomb", "pd"), ("adhesion", "slip"), ("hysteresis", "pd")]


@pytest.mark.parametrize("friction, law", FAST)
def test_contact_free_equals_contacts_python_path(friction, law):
    check_pair(*run_both(case_of(friction, law), compiled=False))


@pytest.mark.parametrize("friction, law", FAST[:2])
def test_contact_free_equals_contacts_compiled_path(friction, law):
    check_pair(*run_both(case_of(friction, law), compiled=True))


@pytest.mark.parametrize("friction, law", FAST[:2])
def test_contact_free_equals_contacts_on_a_grade_and_a_patch(friction, law):
    # The road's closure (engines.roadforces): hold from MuJoCo's bias and passive forces,
    # the level × cos θ, the grade as tilted gravity. Uphill 8 %: g sin θ = 0.78 m/s².
    check_pair(*run_both(case_of(friction, law, **ROAD)))


@pytest.mark.slow
@pytest.mark.parametrize("friction", sorted(FRICTION_MODELS))
@pytest.mark.parametrize("law", sorted(LAWS))
@pytest.mark.parametrize("path", ["python", "compiled", "road"])
def test_every_model_and_law_contact_free_equals_contacts(friction, law, path):
    if path == "road":
        check_pair(*run_both(case_of(friction, law, duration=6.0, **ROAD)))
    else:
        check_pair(*run_both(case_of(friction, law, duration=6.0), compiled=path == "compiled"))


def test_batched_contact_free_equals_contacts():
    cases = [
        case_of(f, law, duration=2.0, output_dt=0.002)
        for f in ("lugre", "coulomb", "soft-coulomb", "friedland")
        for law in LAWS
    ]
    free = simulate_batch_mujoco(cases, nthread=2, physics_dt=0.002)
    held = simulate_batch_mujoco(cases, nthread=2, physics_dt=0.002, wheel_contacts=True)
    assert not np.any(np.isfinite(free.runaway_time))
    assert_same(held, free)
    assert np.min(np.ptp(free.x, axis=1)) > 0.5


def test_the_model_without_contacts():
    case = case_of("lugre", "slip")
    p = physical_params(case)
    free, held = build_model(p, "injected"), build_model(p, "injected", wheel_contacts=True)
    native = build_model(p, "native")
    assert not has_contacts(free) and has_contacts(held) and has_contacts(native)
    assert (free.nq, free.nv) == (2, 2) and (held.nv, native.nv) == (3, 3)
    # gravity is still the physical vector: its along-road part acts through the bias
    tilted = build_model(p, "injected", grade=8.0)
    np.testing.assert_array_equal(
        tilted.opt.gravity, build_model(p, "native", grade=8.0).opt.gravity
    )
    d = mujoco.MjData(tilted)
    mujoco.mj_forward(tilted, d)
    theta = np.arctan(0.08)
    slide = tilted.joint("slide").dofadr[0]
    assert d.qfrc_bias[slide] == pytest.approx(p.m * p.g * np.sin(theta), rel=1e-12)
    # the slide and the axle keep their masses, uncoupled (M diagonal: the derivation's premise)
    M = np.zeros((2, 2))
    data = mujoco.MjData(free)
    mujoco.mj_forward(free, data)
    mujoco.mj_fullM(free, data, M)
    np.testing.assert_allclose(M, np.diag([p.m, p.J]), rtol=1e-12, atol=0)


def test_native_and_the_four_wheel_cart_keep_their_contacts():
    case = case_of("coulomb", "pd", duration=0.1)
    native = Cart(case, contact="native")
    native.closed_loop_step(10)
    assert native.wheel_contacts and native.data.ncon == 2
    from mjtraction.vehicles import Cart4, Cart4Params

    four = Cart4(case, Cart4Params())
    assert four.data.ncon >= 4


def test_contact_free_cart_rests_on_the_floor():
    """The chassis never moves vertically: the wheels touch the floor (z = 0) at every step,
    which is what rendering and the viewer show (render.scene builds this same cart)."""
    case = case_of("lugre", "slip", duration=1.0, **ROAD)
    cart = Cart(case)
    m, d = cart.model, cart.data
    wheels = [m.geom(f"wheel_{s}").id for s in ("left", "right")]
    for _ in range(20):
        cart.closed_loop_step(50)
        for g in wheels:
            assert d.geom_xpos[g, 2] - m.geom_size[g, 0] == pytest.approx(0.0, abs=1e-15)
    assert d.qpos[cart._ix] > 0.1
    from mjtraction.render.scene import _scene_model

    sm, sd, r = _scene_model(simulate(case_of("coulomb", "pd", duration=0.1), "mujoco"))
    mujoco.mj_forward(sm, sd)
    assert sd.geom_xpos[sm.geom("wheel_left").id, 2] == pytest.approx(r, abs=1e-15)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"wheel_contacts": "yes"}, "wheel_contacts must be True, False or None"),
        ({"contact": "native", "wheel_contacts": False}, "needs contact='injected'"),
    ],
)
def test_bad_wheel_contacts_refused(options, match):
    with pytest.raises(ValueError, match=match):
        Cart(case_of("lugre", "slip"), **options)


def test_bad_batch_wheel_contacts_refused():
    with pytest.raises(ValueError, match="wheel_contacts must be True or False"):
        simulate_batch_mujoco([case_of("lugre", "slip", duration=0.1)], wheel_contacts=None)
