"""Sensors and actuator between the law and the plant (mjtraction.control.devices).

References are independent of the wrapped sample: the paper's law (18) applied by hand to
the logged states, the closed-form step response of a discretised first-order lag, and the
statistics of a standard normal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.control.deviates import normal_deviate
from mjtraction.control.devices import Actuator, Sensors
from mjtraction.engines.cart import Cart
from mjtraction.specstrings import SpecError, make_sensors

T = 0.01  # control period [s]


def pd_case(**kw):
    base = dict(
        friction="soft-coulomb",
        controller="pd",
        u_max=5.0,
        x_r=2.0,
        duration=6.0,
        output_dt=T,
        control_dt=T,
    )
    base.update(kw)
    return Case.from_specs(**base)


def test_ideal_devices_are_the_ideal_run_bit_for_bit():
    plain = pd_case()
    ideal = pd_case(sensors="noise_v=0,delay=0,seed=7", actuator="lag=0")
    for engine in ("analytic", "mujoco"):
        a, b = simulate(plain, engine), simulate(ideal, engine)
        assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)


def test_normal_deviates_are_standard_normal_and_independent():
    k = np.arange(200_000)
    a, b = normal_deviate(3, k, 0), normal_deviate(3, k, 1)
    n = len(k)
    assert abs(a.mean()) < 4 / math.sqrt(n)  # 4 standard errors
    assert abs(a.std() - 1) < 4 / math.sqrt(2 * n)
    assert abs(np.corrcoef(a, b)[0, 1]) < 4 / math.sqrt(n)
    assert abs(np.corrcoef(a[:-1], a[1:])[0, 1]) < 4 / math.sqrt(n)
    assert np.mean(np.abs(a) > 1.959964) == pytest.approx(0.05, abs=4 * math.sqrt(0.05 * 0.95 / n))
    assert normal_deviate(3, 17, 0) == a[17]  # the same (seed, k, channel): the same value
    assert normal_deviate(4, 17, 0) != a[17]


def test_noise_is_reproducible_from_its_seed_on_both_engines():
    case = pd_case(sensors="noise_v=0.05,noise_wheel=0.05,seed=11")
    other = pd_case(sensors="noise_v=0.05,noise_wheel=0.05,seed=12")
    for engine in ("analytic", "mujoco"):
        a, b, c = simulate(case, engine), simulate(case, engine), simulate(other, engine)
        assert np.array_equal(a.u, b.u)
        assert not np.array_equal(a.u, c.u)


def test_delay_feeds_the_law_states_d_samples_old():
    """u_k = sat(G1 (x_r − x_{k−d}) − G2 v_{k−d}) with the logged states; before d samples the
    law sees the state at rest."""
    d = 3
    case = pd_case(sensors=f"delay={d * T}")
    law = case.controller
    for engine in ("analytic", "mujoco"):
        t = simulate(case, engine)
        x_seen = np.concatenate([np.zeros(d), t.x[:-d]])
        v_seen = np.concatenate([np.zeros(d), t.v[:-d]])
        expect = np.clip(law.G1 * (case.x_r - x_seen) - law.G2 * v_seen, -5.0, 5.0)
        assert np.allclose(t.u, expect, rtol=0, atol=1e-12), engine


def test_actuator_lag_and_rate_limit_have_their_closed_forms():
    """A held command U from t = 0: u_a,k = U (1 − e^{−kT/τ}) (the exact discretisation);
    with a rate limit ρ the first samples rise by ρT each."""
    tau, U = 0.05, 1.0
    case = Case.from_specs(
        controller=f"torque:u={U}",
        x_r=0.0,
        duration=0.5,
        output_dt=T,
        control_dt=T,
        actuator=f"lag={tau}",
    )
    t = simulate(case)
    k = np.arange(len(t.t)) + 1  # the sample at t_k already applies k lag steps
    assert np.allclose(t.u, U * (1 - np.exp(-k * T / tau)), rtol=0, atol=1e-13)
    rated = case.replace(actuator=Actuator(lag=tau, rate=2.0))
    t = simulate(rated)
    assert np.allclose(np.diff(t.u[:5]), 2.0 * T, rtol=0, atol=1e-13)  # limited
    assert np.all(np.diff(t.u) <= 2.0 * T + 1e-13)


def test_encoder_quantises_the_wheel_speed():
    """With an encoder the law's slip is built from count differences: the rim speed it
    sees is a whole number of counts per sample, (2π r/N)/T each."""
    N, r = 200, 0.1
    arc = 2 * math.pi * r / N
    case = Case.from_specs(
        friction="soft-coulomb",
        controller="slip",
        u_max=None,
        x_r=5.0,
        duration=4.0,
        output_dt=T,
        control_dt=T,
        sensors=f"counts={N}",
    )
    loop_seen = []
    from mjtraction.closedloop import ClosedLoop

    loop = ClosedLoop.of_cases([case], lanes=False)
    q, w = loop.q0(), loop.w0()
    for k, wr in enumerate(np.linspace(0.0, 3.0, 300)):
        u, q, w, _ = loop.sample(k * T, 0.0, 0.0, float(wr), q, w)
        # slip law with x = v = 0: u = G1 x_r − G3 v_s_seen, so v_s_seen = (G1 x_r − u)/G3
        loop_seen.append((case.controller.G1 * 5.0 - u) / case.controller.G3)
    seen = np.array(loop_seen) * T / arc
    assert np.allclose(seen, np.round(seen), atol=1e-9)  # whole counts per sample
    true_travel = np.sum(np.linspace(0.0, 3.0, 300)) * T
    assert abs(np.sum(loop_seen) * T - true_travel) <= arc  # the counts lose < one count
    for engine in ("analytic", "mujoco"):
        assert simulate(case, engine).x[-1] > 1.0


def test_save_and_restore_with_devices_is_bit_identical():
    case = pd_case(sensors="noise_v=0.02,delay=0.02,counts=500,seed=5", actuator="lag=0.02,rate=80")
    cart = Cart(case, physics_dt=0.001)
    cart.closed_loop_step(1234)
    snap = cart.get_state()
    cart.closed_loop_step(2000)
    a = cart.observe()
    cart.set_state(snap)
    cart.closed_loop_step(2000)
    assert cart.observe() == a


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(sensors="noise_v=-1"), "sensors.noise_v must be >= 0"),
        (dict(sensors="counts=2.5"), "sensors.counts must be an integer"),
        (dict(sensors="delay=0.015"), "whole multiple of the sample period"),
        (dict(actuator="rate=0"), "actuator.rate must be > 0"),
        (dict(sensors="noise_v=0.1", control_dt=None), "need a sampled law"),
    ],
)
def test_bad_devices(kw, match):
    with pytest.raises(ValueError, match=match):
        simulate(pd_case(**kw))


def test_sensor_spec_names_the_allowed_keys():
    with pytest.raises(SpecError, match="allowed: noise_x, noise_v, noise_wheel, counts"):
        make_sensors("noise=1")
    assert make_sensors("sensors:noise_v=0.1,seed=3") == Sensors(noise_v=0.1, seed=3)
