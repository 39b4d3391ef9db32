"""The scalar step (mjtraction.closedloop.step) and the step kernels it compiles.

The reference is the per-case Python path (Cart stepped from Python: the passive callback,
the laws' and devices' ``update`` in Python): the batched MuJoCo loop generated from the
step must give the same doubles, on a road with a grade, resistance and a patch, through
noisy, delayed, quantised sensors and a lagged, rate-limited actuator.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pytest

from mjtraction.case import Case
from mjtraction.control.devices import Actuator, Sensors, encoders, sense_step
from mjtraction.control.slipcontrol import (
    ABS,
    ExtremumSeeking,
    RuleBasedABS,
    SlidingMode,
    TractionControl,
)
from mjtraction.engines.cart import Cart
from mjtraction.engines.cart_batch import simulate_batch_mujoco
from mjtraction.engines.compiled import why_not as compiled_why_not
from mjtraction.road import Road
from mjtraction.scalar.jit import numba

ROAD = Road(kind="patch", start=0.3, length=0.5, scale=0.4, grade=2.0, rolling=0.01, drag=0.05)
SENSORS = Sensors(noise_v=0.01, noise_wheel=0.02, delay=0.004, counts=500, seed=3)
ACTUATOR = Actuator(lag=0.01, rate=200.0)


def _case(controller, **kw):
    base = Case.from_specs(
        friction="adhesion", controller="tcs", duration=0.3, output_dt=0.002, control_dt=0.002
    )
    return base.replace(**{"controller": controller, "road": ROAD, "sensors": SENSORS,
                           "actuator": ACTUATOR, **kw})  # fmt: skip


def _same_as_per_case(cases):
    res = simulate_batch_mujoco(cases, compiled=True, nthread=1)
    assert res.path == "compiled"
    for i, case in enumerate(cases):
        ref = Cart(case, compiled=False).run()
        assert ref.path == "python"
        for name in ("x", "v", "v_s", "u", "f"):
            # bit-identical: the same kernels, the same operations in the same order
            np.testing.assert_array_equal(np.asarray(getattr(res, name))[i], getattr(ref, name))
    return res


def test_batched_tcs_on_a_road_through_devices_is_the_per_case_python_run():
    res = _same_as_per_case([_case(TractionControl(request=r)) for r in (4.0, 6.0)])
    u = np.asarray(res.u)
    assert np.ptp(u[0]) > 0.5 and not np.array_equal(u[0], u[1])  # the law acted


def test_batched_abs_braking_from_v0_through_devices_is_the_per_case_python_run():
    res = _same_as_per_case([_case(ABS(capacity=20.0), v0=v) for v in (3.0, 5.0)])
    v = np.asarray(res.v)
    assert np.all(v[:, -1] < v[:, 0] - 0.2)  # it braked


# The production sensors (Scenario.sensors = "production"): no position sensor (odometry),
# a braking car without a ground-speed sensor (the speed estimated from the wheel and the
# accelerometer), a launching car with the undriven wheel's speed; the estimate without an
# accelerometer, braked (the max-wheel-speed rule) and driven (the rise limit).
PRODUCTION = {
    "brake-accelerometer": (
        ABS(capacity=20.0),
        encoders(counts=2000, noise=0.02, delay=0.004, accelerometer=True, seed=5),
    ),
    "brake-wheel-only": (ABS(capacity=20.0), encoders(counts=2000, delay=0.004, seed=6)),
    "launch-undriven": (TractionControl(), encoders(counts=2000, delay=0.004, undriven=True)),
    "launch-wheel-only": (TractionControl(), encoders(counts=2000, delay=0.004, seed=7)),
}


@pytest.mark.parametrize("name", PRODUCTION)
def test_production_sensors_run_compiled_as_the_python_path(name):
    law, sensors = PRODUCTION[name]
    v0 = (3.0, 5.0) if law.actuator == "brake" else (0.0, 0.0)
    cases = [_case(law, v0=v, sensors=dataclasses.replace(sensors, seed=sensors.seed + i))
             for i, v in enumerate(v0)]  # fmt: skip
    assert compiled_why_not(Cart(cases[0])) is None  # the compiled path takes them
    res = _same_as_per_case(cases)  # the batched loop, bit for bit
    a, b = Cart(cases[0], compiled=False), Cart(cases[0], compiled=True)
    ta, tb = a.run(), b.run()  # the one-cart loop, bit for bit, its state included
    for f in ("x", "v", "v_s", "u", "f"):
        np.testing.assert_array_equal(getattr(tb, f), getattr(ta, f))
    np.testing.assert_array_equal(np.asarray(b._s.q), np.asarray(a._s.q))
    assert np.ptp(np.asarray(res.u)[0]) > 0.0  # the law acted on what it sensed


_LAWS = [
    TractionControl(),
    ABS(),
    RuleBasedABS(),
    SlidingMode(),
    ExtremumSeeking(),
]


@pytest.mark.parametrize("law", _LAWS, ids=lambda c: c.name)
def test_a_step_kernel_compiled_is_its_python_update(law):
    """The kernel numba compiles is the function ``update`` calls: the same doubles on
    floats, and on lanes (each lane as one float run)."""
    fn, p, n = law.step_kernel()
    jit = numba().njit(fn)
    rng = np.random.default_rng(1)
    q = law.initial_state()
    qs = np.tile(q, (5, 1))
    dt = 0.002
    for k in range(40):
        x, v, vs = rng.normal(size=3) * (0.5, 2.0, 0.3)
        u, q_next = law.update(k * dt, 1.0, x, v, vs, q, dt)
        qj = np.array(q, dtype=float).copy()
        uj = jit(np.array(p, dtype=float), k * dt, 1.0, x, v, vs, qj, dt)
        assert u == uj and np.array_equal(np.asarray(q_next), qj[:n], equal_nan=True)
        # lanes: five lanes at once against five float evaluations
        xs, vv, vss = (rng.normal(size=5) for _ in range(3))
        ul, ql = law.update(k * dt, 1.0, xs, vv, vss, qs, dt)
        for j in range(5):
            uf, qf = law.update(k * dt, 1.0, float(xs[j]), float(vv[j]), float(vss[j]), qs[j], dt)
            assert ul[j] == uf and np.array_equal(ql[j], qf, equal_nan=True)
        q, qs = q_next, ql


@pytest.mark.parametrize(
    "sensors", [SENSORS, PRODUCTION["brake-accelerometer"][1]], ids=["noisy", "production"]
)
def test_the_sensor_kernel_compiled_is_the_python_sensors(sensors):
    k = sensors.step_kernel(0.002, braking=True)
    bases = sensors.noise_bases()
    jit = numba().njit(sense_step)
    q1, q2 = np.zeros(k.n_state), np.zeros(k.n_state)
    for i in range(20):
        args = (0.01 * i, 1.0 + 0.1 * i, 1.1 + 0.1 * i)
        with np.errstate(over="ignore"):
            a = sense_step(k.params, bases, np.uint64(i), *args, q1)
        b = jit(np.array(k.params), bases, np.uint64(i), *args, q2)
        assert a == b and np.array_equal(q1, q2)
    assert a[1] != 0.1 * 17 + 1.0  # delayed and noisy: not the true speed


@dataclass(frozen=True)
class MyTCS(TractionControl):
    """A subclass that keeps the kernel: it keeps the compiled path."""


@dataclass(frozen=True)
class OverriddenTCS(TractionControl):
    def update(self, t, x_r, x, v, v_s, q, dt, level=None):
        u, q = super().update(t, x_r, x, v, v_s, q, dt)
        return 0.5 * u, q


def test_eligibility_is_by_capability_not_type():
    assert MyTCS().step_kernel() is not None
    assert OverriddenTCS().step_kernel() is None
    case = _case(OverriddenTCS()).replace(duration=0.01)
    with pytest.raises(ValueError, match="OverriddenTCS has no law kernel or step kernel"):
        simulate_batch_mujoco([case], compiled=True)
    with pytest.raises(ValueError, match="NumPy loop runs the paper's road"):
        simulate_batch_mujoco([case], compiled=False)
    assert math.isfinite(MyTCS().update(0.0, 0.0, 0.0, 1.0, 0.1, np.zeros(1), 0.01)[0])


@pytest.mark.parametrize(
    "law", [RuleBasedABS(), SlidingMode(), ExtremumSeeking()], ids=lambda c: c.name
)
def test_per_case_compiled_runs_every_stateful_law_as_the_python_path(law):
    """Cart(compiled=True) (the one-cart loop on the generated step) against the Python
    path, bit for bit, through the devices on the road."""
    case = _case(law, v0=3.0 if law.actuator == "brake" else 0.0).replace(duration=0.2)
    a, b = Cart(case, compiled=False).run(), Cart(case, compiled=True).run()
    assert (a.path, b.path) == ("python", "compiled")
    for name in ("x", "v", "v_s", "u", "f"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    assert np.ptp(a.u) > 0.0  # the law acted
