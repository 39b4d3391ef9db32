"""mjtraction.closedloop.metrics against closed forms, on one trajectory and on (N, n) lanes
alike."""

import math

import numpy as np
import pytest

from mjtraction.closedloop.metrics import final_error, overshoot, peak, settling_time, step_metrics

T = np.linspace(0.0, 20.0, 20001)  # 1 ms samples


def first_order(x_r, tau):
    return x_r * (1.0 - np.exp(-T / tau))


@pytest.mark.parametrize("x_r, tau", [(2.0, 0.7), (-3.0, 1.3)])
def test_settling_time_of_first_order_lag(x_r, tau):
    # |x − x_r| = |x_r| e^{−t/τ} <= 0.02 |x_r| from t = τ ln 50 on; the metric is the first
    # sample at or after it (τ ln 50 is 2.738 s and 5.086 s: not on a sample, no tie)
    want = math.ceil(tau * math.log(50.0) / 1e-3) * 1e-3
    got = settling_time(T, first_order(x_r, tau), x_r)
    assert isinstance(got, float)
    assert got == pytest.approx(want, abs=1e-12)
    assert overshoot(first_order(x_r, tau), x_r) == 0.0  # a lag never passes x_r


def test_lanes_equal_single_trajectories():
    x_r = np.array([2.0, -3.0, 0.5])
    taus = np.array([0.7, 1.3, 0.2])
    x = np.vstack([first_order(a, b) for a, b in zip(x_r, taus, strict=True)])
    lanes = settling_time(T, x, x_r)
    assert lanes.shape == (3,)
    for i in range(3):
        assert lanes[i] == settling_time(T, x[i], x_r[i])


def test_second_order_overshoot_and_band():
    # x = x_r (1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t)): overshoot e^{−πζ/√(1−ζ²)}
    zeta, w, x_r = 0.3, 2.0, -1.5
    wd = w * math.sqrt(1 - zeta**2)
    shape = 1 - np.exp(-zeta * w * T) * (
        np.cos(wd * T) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * T)
    )
    x = x_r * shape
    # the peak sits between samples, at most dt/2 from one: the sampled max is low by at most
    # (ω_d dt/2)²/2 ≈ 5e-7 of the oscillation's amplitude there (≈ the overshoot itself)
    assert overshoot(x, x_r) == pytest.approx(
        math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), rel=1e-6
    )
    # a 5 % band settles earlier than the default 2 % one
    assert settling_time(T, x, x_r, band=0.05) < settling_time(T, x, x_r)


def test_unsettled_and_runaway_are_nan():
    x = np.vstack([np.sin(T), np.r_[np.ones(100), np.full(len(T) - 100, np.nan)]])
    assert np.isnan(settling_time(T, x, 1.0)).all()
    m = step_metrics(T, x, x, x, np.array([1.0, 1.0]))
    assert not np.isnan(m["peak_u"][0]) and m["peak_u"][0] == pytest.approx(1.0, abs=1e-6)
    assert all(np.isnan(m[k][1]) for k in m)


def test_peak_final_error_and_single_trajectory_types():
    a = np.array([0.5, -2.0, 1.0])
    assert peak(a) == 2.0 and final_error(np.array([0.0, 1.2, 0.9]), 1.0) == pytest.approx(0.1)
    m = step_metrics(T, first_order(1.0, 1.0), 0.1 * T, -T, 1.0)
    assert all(isinstance(v, float) for v in m.values())
    assert m["peak_slip"] == pytest.approx(2.0) and m["peak_u"] == 20.0
    with pytest.raises(ValueError, match="band"):
        settling_time(T, T, 1.0, band=0.0)
    with pytest.raises(ValueError, match="samples at t"):
        settling_time(T[:-1], T, 1.0)
