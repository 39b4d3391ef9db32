"""The benchmark's metrics, each against a trace whose value is computed by hand, and its
statistics against scipy.stats."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as st

from mjtraction.studies.benchmark import metrics as mt
from mjtraction.studies.benchmark.stats import Interval, mean_ci, rank, separated

DT = 0.01


def _braking(v0=20.0, a=4.0, duration=6.0):
    t = np.arange(round(duration / DT) + 1) * DT
    v = np.maximum(v0 - a * t, 0.0)
    tc = np.minimum(t, v0 / a)
    return t, v0 * tc - a * tc**2 / 2, v


def test_stop_distance_and_time_of_a_constant_deceleration():
    t, x, v = _braking()
    # v = 20 − 4t <= 0.05 first at t = 4.99 (4.9875 rounded up to the grid): x = 20·4.99 − 2·4.99²
    assert mt.stop_time(t, v) == pytest.approx(4.99, abs=1e-12)
    assert mt.stop_distance(x, v) == pytest.approx(20 * 4.99 - 2 * 4.99**2, abs=1e-9)
    assert math.isnan(mt.stop_distance(x[:100], v[:100]))  # never stops within 1 s


def test_ideal_stop_is_the_closed_form():
    assert mt.ideal_stop(27.78, 0.8, 9.81) == 27.78**2 / (2 * 9.81 * 0.8)


def test_ideal_stop_on_a_road_with_a_step_is_the_piecewise_closed_form():
    """μ_peak 1 for 20 m, then 0.3: 20 + 0.3 (S − 20) = v0²/(2g) by hand."""
    v0, g = 27.78, 9.81
    step = lambda x: np.where(x < 20.0, 1.0, 0.3)  # noqa: E731
    want = 20.0 + (v0**2 / (2 * g) - 20.0) / 0.3
    assert mt.ideal_stop_on_road(v0, 1.0, step, g) == pytest.approx(want, abs=1e-3)  # dx
    flat = mt.ideal_stop_on_road(v0, 0.8, lambda x: np.ones_like(x), g)
    assert flat == pytest.approx(mt.ideal_stop(v0, 0.8, g), rel=1e-12)


def test_mfdd_of_a_constant_deceleration_is_that_deceleration():
    _, x, v = _braking()
    # v² = v0² − 2 a x holds at every sample, so (v_b² − v_e²)/(2 Δs) = a to rounding
    assert mt.mean_deceleration(x, v, 20.0) == pytest.approx(4.0, rel=1e-12)
    assert math.isnan(mt.mean_deceleration(x[:300], v[:300], 20.0))  # never reaches 2 m/s


def test_time_to_distance_and_speed():
    t = np.arange(13) * 0.25  # exact binary fractions
    x, v = t**2, 2 * t
    assert mt.time_to_distance(t, x, 1.0) == 1.0
    assert mt.time_to_distance(t, x, 1.1) == 1.25
    assert math.isnan(mt.time_to_distance(t, x, 10.0))  # x ends at 9
    assert mt.time_to_speed(t, v, 2.5) == 1.25


def test_slip_error_against_the_true_optimum_and_only_while_moving():
    v = np.array([10.0, 10.0, 0.2])
    drive = mt.slip_error_rms(v, np.array([1.0, 1.0, 5.0]), 0.15, +1.0)
    brake = mt.slip_error_rms(v, np.array([-1.0, -2.0, -5.0]), 0.15, -1.0)
    assert drive == pytest.approx(0.05, abs=1e-15)  # ρ = 0.1 vs 0.15; the 0.2 m/s sample out
    assert brake == pytest.approx(math.sqrt((0.05**2 + 0.05**2) / 2), abs=1e-15)  # 0.1, 0.2


def test_lock_time_counts_locked_samples_above_2_m_per_s():
    t = np.arange(5) * 0.1
    v = np.array([10.0, 10.0, 10.0, 10.0, 1.0])
    vs = np.array([-10.0, -10.0, -1.0, -10.0, -1.0])  # locked at 0, 1, 3; 4 is too slow
    assert mt.lock_time(t, v, vs) == pytest.approx(0.3, abs=1e-12)
    assert mt.longest_lock(t, v, vs) == pytest.approx(0.2, abs=1e-12)
    assert mt.longest_lock(t, v, np.zeros(5)) == 0.0


def test_utilisation_jerk_effort_and_yaw():
    assert mt.utilisation([2.0, 4.0, 9.0], 4.0, [1.0, 1.0, 0.1]) == pytest.approx(0.75)
    t = np.arange(101) * DT
    assert mt.peak_jerk(t, t**2) == pytest.approx(2.0, rel=1e-9)  # v = t²: jerk 2
    assert mt.effort([1.0, -3.0]) == 2.0
    yaw = np.array([0.0, 0.1, 0.15])
    assert mt.final_yaw(yaw) == 0.15
    assert mt.peak_yaw_rate([0.0, 0.5, 1.0], yaw) == pytest.approx(0.2)


@pytest.mark.parametrize("values", [[1.0, 2.0], [3.1, 2.9, 3.4, 3.0, 2.7], [5.0] * 3 + [5.1]])
def test_the_interval_is_scipys_t_interval(values):
    iv = mean_ci(values)
    a = np.asarray(values)
    lo, hi = st.t.interval(0.95, a.size - 1, loc=a.mean(), scale=st.sem(a))
    assert (iv.lo, iv.hi, iv.n) == (
        pytest.approx(lo, rel=1e-12),
        pytest.approx(hi, rel=1e-12),
        a.size,
    )


def test_never_cells_and_bad_input():
    iv = mean_ci([1.0, math.nan, 2.0])
    assert iv.never == 1 and math.isinf(iv.mean)
    assert separated(iv, mean_ci([5.0, 6.0])) and not separated(iv, iv)
    assert mean_ci([2.0]) == Interval(2.0, 2.0, 2.0, 1)
    with pytest.raises(ValueError, match="empty"):
        mean_ci([])
    with pytest.raises(ValueError, match="level"):
        mean_ci([1.0, 2.0], level=1.0)


def test_ranks_only_where_the_intervals_separate():
    cells = {
        "a": Interval(1.5, 1.0, 2.0, 5),
        "b": Interval(2.0, 1.5, 2.5, 5),  # overlaps a: shares its rank
        "c": Interval(3.5, 3.0, 4.0, 5),
        "d": Interval(math.inf, math.inf, math.inf, 5, never=5),
    }
    assert rank(cells) == {"a": 1, "b": 1, "c": 2, "d": 3}
