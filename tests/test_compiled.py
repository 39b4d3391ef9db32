"""The compiled MuJoCo closed loop (mjtraction.engines.compiled) against the Python path.

The compiled loop mirrors Cart._steps with the same kernels, so the reference is exact: every
logged sample must be bit-identical (np.array_equal), divergence times included. Each new
structure costs about a second of numba compilation, so the fast set covers one structure of
each branch (dynamic friction + observer, a stick correction, native contact, sampled
control) and the full matrix is marked slow.
"""

from __future__ import annotations

import threading

import mujoco
import numpy as np
import pytest
from own_models import LaggedTraction

from mjtraction import Case
from mjtraction.engines import compiled
from mjtraction.engines.cart import Cart
from mjtraction.engines.cartmodel import NativeContact
from mjtraction.errors import Diverged
from mjtraction.friction import FRICTION_MODELS

FIELDS = ("x", "v", "v_s", "u", "f", "v_s_hat")
NATIVE_UNSCHEDULED = NativeContact(friction_ceiling=0.0)


def case_of(friction="lugre", controller="slip", observer=None, **kw):
    kw.setdefault("duration", 2.0)
    kw.setdefault("output_dt", 0.002)
    return Case.from_specs(
        friction=friction, controller=controller, observer=observer, u_max=10.0, x_r=5.0, **kw
    )


def assert_identical(case, **options):
    a = Cart(case, compiled=False, **options).run()
    b = Cart(case, compiled=True, **options).run()
    for f in FIELDS:
        xa, xb = getattr(a, f), getattr(b, f)
        if xa is None:
            assert xb is None
        else:
            assert np.array_equal(xa, xb, equal_nan=True), f
    return b


@pytest.mark.parametrize(
    "friction, controller, observer, options",
    [
        ("lugre", "slip", "soft-coulomb:sharpness=50,scale=0.8", {}),
        ("coulomb", "pd", None, {}),  # Karnopp stick term: the discrete stick correction
        # native contact without the per-step friction schedule (issue 24), which is not
        # compiled: the compiled native branch itself
        ("coulomb", "slip", None, {"contact": "native", "native": NATIVE_UNSCHEDULED}),
        ("lugre", "slip", "soft-coulomb:sharpness=50", {"integrator": "implicitfast"}),
    ],
)
def test_compiled_is_bit_identical(friction, controller, observer, options):
    b = assert_identical(case_of(friction, controller, observer), **options)
    assert b.x[-1] > 1.0  # the cart went somewhere: the comparison is not of two zeros


def test_scheduled_native_contact_refuses_compiled():
    # The default native contact caps the friction rows' reference each step from Python
    # (contactpairs.friction_schedule); asking for the compiled loop says why it cannot.
    with pytest.raises(ValueError, match="friction reference"):
        Cart(case_of("coulomb", "slip"), contact="native", compiled=True)
    cart = Cart(case_of("coulomb", "slip"), contact="native")
    assert "friction reference" in (compiled.why_not(cart) or "")
    unscheduled = Cart(case_of("coulomb", "slip"), contact="native", native=NATIVE_UNSCHEDULED)
    assert compiled.why_not(unscheduled) is None


def test_sampled_control_is_bit_identical():
    case = case_of("lugre", "slip", "soft-coulomb:sharpness=50", control_dt=0.005)
    assert_identical(case)


@pytest.mark.slow
@pytest.mark.parametrize("friction", sorted(FRICTION_MODELS))
@pytest.mark.parametrize("controller", ["pd", "slip"])
@pytest.mark.parametrize("observer", [None, "soft-coulomb:sharpness=50,scale=0.8"])
def test_every_built_in_model_is_bit_identical(friction, controller, observer):
    assert_identical(case_of(friction, controller, observer, duration=1.0))


def test_divergence_is_detected_at_the_same_step():
    # G3 < 0 feeds the slip back positively, v̇_s ≈ 60 c v_s with no u_max: v_s runs past
    # RUNAWAY within a second.
    case = Case.from_specs(
        friction="soft-coulomb",
        controller="slip:G1=1,G2=4,G3=-60",
        x_r=1.0,
        duration=5.0,
        output_dt=0.001,
    )
    times = []
    for flag in (False, True):
        with pytest.raises(Diverged) as err:
            Cart(case, compiled=flag).run()
        times.append((err.value.t, str(err.value)))
    assert times[0] == times[1]
    assert 0.1 < times[0][0] < 1.0  # (MuJoCo's warning about the huge ctrl comes first)
    # The runaway bound itself: a state past it before the first step.
    times = []
    for flag in (False, True):
        cart = Cart(case, compiled=flag)
        cart.data.qvel[cart._iv] = 2e8
        with pytest.raises(Diverged) as err:
            cart.run()
        times.append((err.value.t, str(err.value)))
    assert times[0] == times[1]
    assert times[0][0] == 0.0 and "ran away" in times[0][1]


def test_compiled_true_says_why_it_cannot():
    with pytest.raises(ValueError, match="RK4"):
        Cart(case_of(), compiled=True, integrator="RK4")
    own = case_of().replace(friction=LaggedTraction(level=1.0))
    with pytest.raises(ValueError, match="LaggedTraction is not defined by scalar kernels"):
        Cart(own, compiled=True)
    with pytest.raises(ValueError, match="compiled must be"):
        Cart(case_of(), compiled="yes")


def test_qfrc_applied_of_the_user_is_kept():
    """A disturbance the user put in qfrc_applied acts in both paths and is there after."""
    case = case_of("coulomb", "pd")
    runs = []
    for flag in (False, True):
        cart = Cart(case, compiled=flag)
        cart.data.qfrc_applied[cart._iv] = -0.3  # a headwind [N]
        runs.append(cart.run())
        assert cart.data.qfrc_applied[cart._iv] == -0.3
        assert cart.data.qfrc_applied[cart._iw] == 0.0
    # (f − b) + d vs −b + (d + f): one rounding apart per step, not bit-identical.
    assert np.max(np.abs(runs[0].x - runs[1].x)) < 1e-9
    assert runs[0].x[-1] < Cart(case).run().x[-1] - 0.05  # the headwind did slow it


def test_auto_compiles_once_the_structure_has_run_enough(monkeypatch):
    monkeypatch.setattr(compiled, "AUTO_STEPS", 1500)
    case = case_of("friedland", "pd", duration=1.0)
    cart = Cart(case)  # compiled=None
    key = cart._compiled_key
    compiled._tallies.pop(key, None)
    compiled._loops.pop(key, None)
    first = cart.run()  # 1000 steps: Python
    assert not compiled.is_built(key)
    cart.reset()
    second = cart.run()  # 2000 in all: compiled from here on
    assert compiled.is_built(key)
    for f in FIELDS[:5]:
        assert np.array_equal(getattr(first, f), getattr(second, f))


def test_a_foreign_callback_keeps_the_shielded_python_path():
    """With another library's passive callback installed the compiled loop would let it act
    on this cart; the cart steps the Python path, whose dispatcher keeps it off."""
    case = case_of("coulomb", "pd")
    reference = Cart(case, compiled=False).run()
    hits = []

    def foreign(m, d):
        hits.append(1)
        d.qfrc_passive[:] += 100.0

    previous = mujoco.get_mjcb_passive()
    mujoco.set_mjcb_passive(foreign)
    try:
        got = Cart(case, compiled=True).run()
    finally:
        mujoco.set_mjcb_passive(previous)
    assert not hits
    assert np.array_equal(got.x, reference.x)


def test_compiled_and_python_carts_in_two_threads():
    """A Python-path cart installs the dispatcher while a compiled cart runs in another
    thread: the compiled cart's entry is silenced, so neither gets the other's traction
    nor its own twice."""
    slow = case_of("lugre", "slip", duration=4.0)
    fast = case_of("coulomb", "pd", duration=4.0)
    ref_slow = Cart(slow, compiled=False).run()
    ref_fast = Cart(fast, compiled=True).run()
    out = {}

    def go(name, case, flag):
        out[name] = Cart(case, compiled=flag).run()

    threads = [
        threading.Thread(target=go, args=("slow", slow, False)),
        threading.Thread(target=go, args=("fast", fast, True)),
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert np.array_equal(out["slow"].x, ref_slow.x)
    assert np.array_equal(out["fast"].x, ref_fast.x)


@pytest.mark.parametrize(
    "case, options",
    [
        # a friction state (LuGre's z) on a road patch with a grade, the traction ours
        (case_of("lugre", "slip", road="patch:start=0.05,length=0.1,scale=0.5", grade=5.0), {}),
        (case_of("coulomb", "pd"), {}),  # the Karnopp stick correction
        (case_of("coulomb", "slip"), {"contact": "native", "native": NATIVE_UNSCHEDULED}),
    ],
    ids=["lugre-road-grade", "coulomb", "native"],
)
def test_held_torque_steps_are_bit_identical(case, options):
    # Cart.step(τ, n) (an env's frame_skip steps) compiled and on the Python path: the same
    # state after every call, torques past the ctrlrange (clamped) included.
    a, b = Cart(case, compiled=False, **options), Cart(case, compiled=True, **options)
    tau = a.torque_per_u * 10.0  # the ctrlrange's end (u_max = 10)
    rng = np.random.default_rng(0)
    for torque in rng.uniform(-1.5 * tau, 1.5 * tau, size=40):
        oa, ob = a.step(torque, 20), b.step(torque, 20)
        assert oa == ob
        assert np.array_equal(a.data.qpos, b.data.qpos) and a._s.z == b._s.z
    sa, sb = a.get_state(), b.get_state()
    assert np.array_equal(sa[0], sb[0]) and sa[1].k == sb[1].k == 800
    assert abs(a.data.qpos[a._ix]) > 1e-3  # it moved: not a comparison of two rests
