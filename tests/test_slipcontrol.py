"""Traction and braking controllers (mjtraction.control.slipcontrol) on both engines.

The plant is the adhesion model (Pacejka's curve, peak level·1 at ρ* = 0.1802 on the default
dry road), c = 2, g·μ_peak = g: the ideal stop from v0 is v0²/(2 g μ_peak), the best any
brake can do; a locked wheel slides at φ(1) = 0.914 of the peak, so it stops in 1/0.914
of that (plus what the regularised brake's creep adds). References are those closed forms
and each run's own counterfactual (no TCS, a brake at full strength that locks the wheel:
it stops a little shorter than pure sliding would, since the wheel passes the peak while it
spins down).
"""

from __future__ import annotations

import numpy as np
import pytest

from mjtraction import Case, simulate
from mjtraction.control.slipcontrol import DRY_PEAK, NOMINAL_TARGET, slip_ratio

G = 9.81
V0 = 20.0
DT = 1e-3
ENGINES = ["analytic", "mujoco"]


def braking(controller, **kw):
    return Case.from_specs(
        friction="adhesion",
        c=2.0,
        g_mu_max=G,
        controller=controller,
        x_r=0.0,
        duration=3.0,
        output_dt=DT,
        control_dt=DT,
        v0=V0,
        **kw,
    )


def stop_distance(t):
    i = int(np.argmax(t.v <= 0.05))
    assert i > 0, "did not stop"
    return t.x[i]


def longest_lock(t, above=2.0):
    """The longest time [s] the wheel is locked (braking slip > 0.95) while v > above."""
    lam = -t.v_s / np.maximum(np.abs(t.v), 0.1)
    locked = (lam > 0.95) & (t.v > above)
    best = run = 0
    for flag in locked:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best * DT


def test_dry_peak_is_the_adhesion_curves_maximum():
    from mjtraction import Adhesion

    rho = np.linspace(0.0, 1.0, 200_001)
    a = Adhesion(level=1.0).of_ratio(rho)
    assert rho[np.argmax(a)] == pytest.approx(DRY_PEAK, abs=1e-5)  # the grid's spacing


@pytest.mark.parametrize("engine", ENGINES)
def test_abs_stops_near_the_ideal_and_shorter_than_a_locked_wheel(engine):
    ideal = V0**2 / (2 * G)
    full = simulate(braking("brake:u=30"), engine)
    assert longest_lock(full) > 0.5  # the counterfactual: B = 30 locks the wheel
    locked = stop_distance(full)
    t = simulate(braking("abs:capacity=30"), engine)
    x = stop_distance(t)
    assert x <= 1.07 * ideal  # measured 1.037 (MuJoCo, tuned Kp 10)
    assert x <= 0.97 * locked  # measured 0.958
    assert longest_lock(t) <= 0.1  # measured 0


@pytest.mark.parametrize("engine", ENGINES)
def test_rule_based_abs_beats_the_locked_wheel(engine):
    locked = stop_distance(simulate(braking("brake:u=30"), engine))
    t = simulate(braking("abs-rules"), engine)
    x = stop_distance(t)
    assert x < locked  # measured 0.972 of it (the phase cycle, MuJoCo)
    assert x <= 1.10 * V0**2 / (2 * G)  # measured 1.052
    assert longest_lock(t) <= 0.1


def ice_patch(controller, start=2.0):
    return Case.from_specs(
        friction="adhesion",
        c=2.0,
        g_mu_max=G,
        controller=controller,
        x_r=0.0,
        duration=5.0,
        output_dt=DT,
        control_dt=DT,
        road=f"patch:start={start},length=500,scale=0.2",
    )


@pytest.mark.parametrize("engine", ENGINES)
def test_tcs_holds_the_peak_on_an_ice_patch_and_without_it_the_wheel_spins(engine):
    t = simulate(ice_patch("tcs:request=8"), engine)
    on = t.x >= 2.0
    entered = t.t[np.argmax(on)]
    after = on & (t.t > entered + 0.5)
    assert after.sum() > 1000
    utilisation = np.abs(t.f[after]) / (0.2 * G)  # traction over what the ice offers
    assert utilisation.min() >= 0.90  # measured 0.999
    rho = slip_ratio(t.v[after], t.v_s[after], 0.5)  # against its own (nominal) target
    assert np.max(np.abs(rho - NOMINAL_TARGET)) <= 0.05  # measured 1e-4
    spun = simulate(ice_patch("torque:u=8"), engine)
    assert spun.v_s[-1] > 10.0  # no TCS: u = 8 > c·0.2 g = 3.9 spins the wheel up


@pytest.mark.parametrize("engine", ENGINES)
def test_sliding_mode_keeps_the_slip_in_its_boundary_layer(engine):
    t = simulate(ice_patch("smc:request=8,level=1.962,c=2,phi=0.05"), engine)
    on = t.x >= 2.0
    after = on & (t.t > t.t[np.argmax(on)] + 0.5)
    s = t.v_s[after] - NOMINAL_TARGET * np.maximum(np.abs(t.v[after]), 0.5)
    assert np.max(np.abs(s)) <= 0.05 * 1.01  # |s| <= φ once reached (ṡ = −K sat(s/φ) + δ)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_extremum_seeking_finds_the_peak_slip_unaided(engine):
    """Started at ρ̂ = 0.06 (a third of the peak) on an icy road, it is never told ρ*."""
    case = Case.from_specs(
        friction="adhesion",
        c=2.0,
        g_mu_max=0.2 * G,
        controller="es:request=8",
        x_r=0.0,
        duration=10.0,
        output_dt=DT,
        control_dt=DT,
    )
    t = simulate(case, engine)
    late = t.t > 9.0
    rho = slip_ratio(t.v[late], t.v_s[late], 0.5).mean()  # the dither averages out
    assert abs(rho - DRY_PEAK) <= 0.2 * DRY_PEAK  # measured 0.171 (5 % low)


@pytest.mark.parametrize(
    "spec, match",
    [
        ("tcs:request=-1", "tcs.request must be > 0"),
        ("abs:capacity=0", "abs.capacity must be > 0"),
        ("abs-rules:accel_low=12,accel_high=10", "accel_low < accel_high"),
        ("smc:c=0.5", "smc.c must be >= 1"),
        ("es:amplitude=0", "es.amplitude must be > 0"),
        ("tcs:gain=1", "unknown key"),
    ],
)
def test_bad_controller_parameters(spec, match):
    with pytest.raises(ValueError, match=match):
        braking(spec)


def test_stateful_slip_controllers_need_a_sample_period():
    with pytest.raises(ValueError, match="control_dt"):
        Case.from_specs(friction="adhesion", controller="tcs", x_r=0.0, duration=1.0)


@pytest.mark.parametrize("engine", ENGINES)
def test_mpc_holds_the_peak_on_an_ice_patch(engine):
    """The receding-horizon QP (mjtraction.control.mpc) at a 10 ms sample: the TCS criteria."""
    from mjtraction.control.mpc import solve_times

    # told the ice's level (1.962 m/s²): the known-level case; its default is a dry road's
    case = ice_patch("mpc:request=8,level=1.962").replace(output_dt=0.01, control_dt=0.01)
    n0 = len(solve_times())
    t = simulate(case, engine)
    on = t.x >= 2.0
    after = on & (t.t > t.t[np.argmax(on)] + 0.5)
    assert np.abs(t.f[after]).min() / (0.2 * G) >= 0.90  # measured 0.99999
    rho = slip_ratio(t.v[after], t.v_s[after], 0.5)
    assert np.max(np.abs(rho - NOMINAL_TARGET)) <= 0.05  # measured 1.1e-3
    assert len(solve_times()) - n0 >= 500  # one solve per sample


def test_mpc_without_clarabel_names_it(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_clarabel(name, *a, **kw):
        if name == "clarabel":
            raise ImportError("no clarabel")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_clarabel)
    with pytest.raises(ImportError, match=r"needs? clarabel.*pip install clarabel"):
        simulate(ice_patch("mpc:request=8").replace(output_dt=0.01, control_dt=0.01), "mujoco")


def test_an_mpc_run_does_not_depend_on_the_runs_before_it():
    """Each QP is solved cold: a run repeated after a different one is bit-identical (a warm
    start from another run's answer once made the solver stop 'inaccurate', elsewhere)."""
    a = ice_patch("mpc:request=8").replace(output_dt=0.01, control_dt=0.01, duration=2.0)
    b = a.replace(controller=a.controller.__class__(request=6.0, level=9.81))
    first = simulate(a, "mujoco")
    simulate(b, "mujoco")
    assert np.array_equal(simulate(a, "mujoco").x, first.x)


@pytest.mark.parametrize("engine", ENGINES)
def test_abs_through_a_lagging_brake_actuator(engine):
    """The brake's command passes the actuator (mjtraction.control.devices): a hydraulic lag of
    10 ms costs stopping distance (measured 1.035 → 1.044 of the ideal) and never locks."""
    fast = stop_distance(simulate(braking("abs:capacity=30"), engine))
    t = simulate(braking("abs:capacity=30", actuator="lag=0.01"), engine)
    slow = stop_distance(t)
    assert fast < slow <= 1.07 * V0**2 / (2 * G)
    assert longest_lock(t) <= 0.1


def test_rule_based_abs_runs_the_phase_cycle_in_order():
    """A scripted wheel (the vehicle held at 20 m/s) walks the cycle of the docstring's
    table: build, hold at −a, dump past λ1, hold at +a, rebuild past +A, step below it,
    dump at −a; B moves at each phase's rate (thresholds given, not the defaults)."""
    from mjtraction.control.slipcontrol import RuleBasedABS

    ctrl = RuleBasedABS(
        build_rate=1000.0, dump_rate=500.0, step_rate=100.0, slip_high=0.2, decel=16.0,
        accel_low=1.0, accel_high=10.0, tau=1e-9,  # tau ≪ T: ẇ is the raw difference
    )  # fmt: skip
    dt, v, w = 1e-3, 20.0, 20.0
    q = ctrl.initial_state()
    phases, rates = [], []
    for acc, n in ((-5.0, 20), (-20.0, 150), (-20.0, 60), (5.0, 5), (100.0, 10), (5.0, 5),
                   (-20.0, 5)):  # fmt: skip
        seg = []
        for _ in range(n):
            b_before = float(q[0])
            w += acc * dt
            _u, q = ctrl.update(0.0, 0.0, 0.0, v, w - v, q, dt)
            seg.append((float(q[1]), (float(q[0]) - b_before) / dt))
        phases.append(seg[-1][0])
        rates.append(seg[-1][1])
    # (B's rate at the segment's end is the phase's, once off the clip at 0 and capacity)
    assert phases == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 2.0]  # build hold dump hold-up ...
    assert rates[0] == pytest.approx(1000.0) and rates[1] == 0.0
    assert rates[3] == 0.0 and rates[5] == pytest.approx(100.0)
    assert rates[6] == pytest.approx(-500.0)
