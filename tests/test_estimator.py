"""The online friction estimator (mjtraction.control.estimator): a μ jump dry → wet with the TCS
holding the slip near the peak, speed sensors noisy. Reference: the road's own level under
the wheel (the Road object's profile at the logged x)."""

from __future__ import annotations

import numpy as np
import pytest

from mjtraction import Case, Trajectory, simulate, simulate_batch
from mjtraction.cli import main

G = 9.81


def jump_case(**kw):
    base = dict(
        friction="adhesion",
        c=2.0,
        g_mu_max=G,
        controller="tcs:request=8",
        x_r=0.0,
        duration=4.0,
        output_dt=1e-3,
        control_dt=1e-3,
        road="step:at=10,scale=0.5",
        sensors="noise_v=0.01,noise_wheel=0.01,seed=1",
        estimator="friction",
    )
    base.update(kw)
    return Case.from_specs(**base)


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_estimate_converges_within_5_percent_within_1_s_of_a_mu_jump(engine):
    case = jump_case()
    t = simulate(case, engine)
    true = np.asarray(case.road.profile(t.x))  # μ/μ_dry under the wheel
    jump = t.t[np.argmax(t.x >= 10.0)]
    err = np.abs(t.mu_hat - true) / true
    assert 1.0 < jump < 3.0
    assert np.max(err[t.t >= jump + 1.0]) <= 0.05  # measured 0.007
    assert np.max(err[t.t < jump]) <= 0.05  # on the dry road it holds its (right) start
    assert np.min(t.mu_hat[t.t >= jump + 1.0]) < 0.6  # it did move: the jump is seen


def test_without_informative_slip_the_estimate_holds_its_start():
    """Rolling gently (u = 1, far below the peak; exact sensors) says nothing about the
    peak: μ̂ stays where it started."""
    t = simulate(jump_case(controller="torque:u=1", estimator="friction:level0=5", sensors=None))
    assert np.all(t.mu_hat == 5.0 / G)


def test_estimator_needs_a_sampled_law_and_per_case_runs():
    with pytest.raises(ValueError, match="sampled law"):
        simulate(jump_case(control_dt=None, sensors=None, controller="pd"))
    with pytest.raises(ValueError, match=r"mu_hat is logged per case only"):
        simulate_batch([jump_case()], "analytic")
    with pytest.raises(ValueError, match=r"estimator\.window"):
        simulate(jump_case(estimator="friction:window=0.0015"))
    with pytest.raises(ValueError, match="unknown estimator 'rls'"):
        jump_case(estimator="rls")


def test_cli_writes_the_mu_hat_column(tmp_path):
    out = tmp_path / "e.csv"
    argv = ["simulate", "--friction", "adhesion", "--c", "2", "--g-mu-max", "9.81"]
    argv += ["--controller", "tcs:request=8", "--control-dt", "0.001", "--output-dt", "0.001"]
    argv += ["--road", "step:at=10,scale=0.5", "--estimator", "friction", "--duration", "4"]
    argv += ["--engine", "mujoco", "--out", str(out)]
    assert main(argv) == 0
    cols = Trajectory.load_columns(out)
    assert abs(cols["mu_hat"][-1] - 0.5) < 0.025


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_mpc_uses_the_estimate_and_holds_the_peak_after_a_jump_to_ice(engine):
    """The MPC's model is the nominal adhesion curve at its level: told 'dry' (9.81) on ice
    (× 0.2) its model over-predicts the traction and it overshoots the slip target; with
    the case's friction estimator it takes Â each sample and sits on the peak."""
    from mjtraction.control.slipcontrol import NOMINAL_TARGET, slip_ratio

    errors = {}
    for est in (None, "friction"):
        case = jump_case(
            controller="mpc:request=8,level=9.81", road="step:at=3,scale=0.2", estimator=est,
            sensors=None, output_dt=0.01, control_dt=0.01, duration=5.0,
        )  # fmt: skip
        t = simulate(case, engine)
        after = t.t > t.t[np.argmax(t.x >= 3.0)] + 1.0
        errors[est] = np.max(np.abs(slip_ratio(t.v[after], t.v_s[after], 0.5) - NOMINAL_TARGET))
    assert errors["friction"] <= 0.01  # measured 8.5e-4
    assert errors[None] >= 0.05  # measured 0.10: the wrong model's offset


@pytest.mark.parametrize("engine", ["analytic", "mujoco"])
def test_sliding_mode_with_the_estimate_recovers_on_ice(engine):
    """SMC's equivalent drive is c·â: told 'dry' on ice its K = 3 cannot cover the model
    error c(â − a) ≈ 15.7 m/s², so the wheel spins up (slip error > 1); with the estimate
    â follows the ice and the slip sits in its boundary layer."""
    from mjtraction.control.slipcontrol import NOMINAL_TARGET, slip_ratio

    errors = {}
    for est in (None, "friction"):
        case = jump_case(
            controller="smc:request=8,level=9.81,c=2,K=3,phi=0.05", road="step:at=3,scale=0.2",
            estimator=est, sensors=None, output_dt=0.01, control_dt=0.01, duration=5.0,
        )  # fmt: skip
        t = simulate(case, engine)
        after = t.t > t.t[np.argmax(t.x >= 3.0)] + 1.0
        errors[est] = np.max(np.abs(slip_ratio(t.v[after], t.v_s[after], 0.5) - NOMINAL_TARGET))
    assert errors["friction"] <= 0.01  # measured 8.6e-4
    assert errors[None] > 1.0  # measured 1.24: spun up
