"""The batched MuJoCo engine's compiled loop against its NumPy loop: bit-identical.

Both paths do the same floating-point operations in the same order (the NumPy ufuncs are
compiled from the same scalar kernels the compiled loop calls; MuJoCo's step is the same C
function on the same state), so trajectories, metrics, runaway times and exits must be
equal exactly, NaN where NaN (no tolerance: any difference is a bug).
"""

from dataclasses import replace

import numpy as np
import pytest

from mjtraction import Case
from mjtraction.engines import cart_batch_compiled, codegen
from mjtraction.engines.cart_batch import simulate_batch_mujoco
from mjtraction.engines.recording import METRICS, StreamSpec
from mjtraction.friction import Coulomb
from mjtraction.specstrings import FRICTION_MODELS

SIGNALS = ("x", "v", "v_s", "u", "f", "v_s_hat")
DT = 0.002


def lanes(friction, controller, observer, **extra):
    """Three lanes of one structure, different parameters: a step, a bigger saturated
    step on another plant (c, g·μmax: its own model), a lane with the sampled law."""
    kw = dict(friction=friction, controller=controller, observer=observer, duration=1.0)
    kw.update(output_dt=0.004, **extra)
    a = Case.from_specs(x_r=1.5, **kw)
    b = Case.from_specs(x_r=6.0, u_max=5.0, c=2.0, g_mu_max=1.5, **kw)
    return [a, b, a.replace(x_r=-2.0)]


def both(cases, **opts):
    opts = dict(physics_dt=DT, nthread=2, **opts)
    return (
        simulate_batch_mujoco(cases, compiled=True, **opts),
        simulate_batch_mujoco(cases, compiled=False, **opts),
    )


def assert_same(fast, ref):
    for k in SIGNALS:
        a, b = getattr(fast, k), getattr(ref, k)
        if b is None:
            assert a is None, k
        else:
            np.testing.assert_array_equal(a, b, err_msg=k)  # NaN == NaN here
    np.testing.assert_array_equal(fast.runaway_time, ref.runaway_time)
    if ref.metrics is not None:
        for k in (*METRICS, "exit_time"):
            np.testing.assert_array_equal(fast.metrics[k], ref.metrics[k], err_msg=k)


@pytest.mark.parametrize("observer", [None, "soft-coulomb:scale=0.8,K2=1", "coulomb:K2=1"])
@pytest.mark.parametrize("controller", ["pd", "slip"])
@pytest.mark.parametrize("friction", FRICTION_MODELS)
def test_every_model_law_observer(friction, controller, observer):
    cases = lanes(friction, controller, observer)
    assert cart_batch_compiled.why_not(_loop(cases)) is None
    assert_same(*both(cases))


def test_sampled_law_metrics_and_trajectories():
    cases = lanes("lugre", "slip", "soft-coulomb:K2=1", control_dt=0.01)
    assert_same(*both(cases, metrics=StreamSpec(window=0.3)))


def test_diverging_lanes_runaway_and_early_exit():
    # G2 < 0: the speed grows until |v| passes the bound (5) (a runaway, NaN from its time);
    # G1 < 0: the cart drives away from the step, so |x − x_r| >= |x_r| inside the
    # window: a diverged early exit (StreamSpec.early_exit); the others run to the end.
    base = Case.from_specs(friction="coulomb", controller="pd", duration=2.0, output_dt=0.004)
    cases = [
        base.replace(x_r=1.0),
        base.replace(x_r=2.0, controller=replace(base.controller, G2=-3.0)),
        base.replace(x_r=1.0, controller=replace(base.controller, G1=-1.0)),
        base.replace(x_r=3.0),
    ]
    spec = StreamSpec(window=0.9, check_every=0.1, early_exit=True)
    for metrics, traj in ((spec, True), (spec, False), (None, True)):
        fast, ref = both(cases, bound=5.0, metrics=metrics, trajectories=traj)
        assert_same(fast, ref)
        assert np.isfinite(ref.runaway_time[1]) and np.isnan(ref.runaway_time[[0, 2, 3]]).all()
        if metrics is not None:
            assert ref.metrics["outcome"][2] == "diverged"
            assert np.isfinite(ref.metrics["exit_time"][2])


def test_all_lanes_running_away():
    base = Case.from_specs(friction="coulomb", controller="pd", duration=1.0, output_dt=0.004)
    cases = [base.replace(x_r=x) for x in (3.0, 4.0)]
    fast, ref = both(cases, bound=0.5, metrics=StreamSpec())
    assert_same(fast, ref)
    assert np.isfinite(ref.runaway_time).all()


class PythonCoulomb(Coulomb):
    """A user model written in Python (force() overridden): no kernel defines it."""

    def force(self, v_s, z=None, *, v=None, hold=None):
        return super().force(v_s, z, v=v, hold=hold)


def test_python_models_take_the_numpy_path():
    cases = [Case.from_specs(friction=PythonCoulomb(), controller="pd", duration=0.2)]
    assert "scalar kernels" in cart_batch_compiled.why_not(_loop(cases))
    auto = simulate_batch_mujoco(cases, physics_dt=DT)
    ref = simulate_batch_mujoco(cases, physics_dt=DT, compiled=False)
    np.testing.assert_array_equal(auto.x, ref.x)
    with pytest.raises(ValueError, match="cannot run compiled: friction PythonCoulomb"):
        simulate_batch_mujoco(cases, physics_dt=DT, compiled=True)
    with pytest.raises(ValueError, match="compiled must be None, True or False"):
        simulate_batch_mujoco(cases, physics_dt=DT, compiled="yes")


def _loop(cases):
    from mjtraction.closedloop import ClosedLoop

    return ClosedLoop.of_cases(cases, physics_dt=DT)


def test_disk_cache_identity_of_kernels():
    # A built-in kernel has a stable identity (module, name, the package's source hash):
    # its compiled loop may be cached on disk. A closure's constants are not in any file,
    # so a closure never is (it would load another closure's compiled code).
    from mjtraction.friction.kernels import _coulomb_force

    ident = codegen.identity(_coulomb_force.py)
    assert ident is not None and ident.startswith("mjtraction.friction.kernels:_coulomb_force:")

    def make(k):
        def law(x_r, x, v, v_s):
            return k * (x_r - x)

        return law

    assert codegen.identity(make(2.0)) is None


def test_ctrl_c_stops_the_compiled_loop_promptly():
    # SIGINT while the threads run the compiled code: KeyboardInterrupt in the caller, and
    # the lanes' loops stop (the stop flag) instead of running the 20 minutes of physics.
    # MuJoCo steps throughout (rolling_tail=False): this lane converges, and its rolling
    # tail would finish the whole run, 50 times faster, before the signal comes.
    import os
    import signal
    import threading
    import time

    case = Case.from_specs(friction="coulomb", controller="pd", duration=1200.0, output_dt=0.1)
    warm = case.replace(duration=0.1)  # compiled (or loaded) before the clock starts
    simulate_batch_mujoco([warm], physics_dt=0.0005, metrics=StreamSpec(), trajectories=False)
    # Python's own Ctrl-C handler, as an interactive process has it: a process started in
    # the background of a non-interactive shell inherits SIGINT ignored, and Python then
    # installs no handler (how a backgrounded CI run made this test fail).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    try:
        t0 = time.perf_counter()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            simulate_batch_mujoco(
                [case] * 2,
                physics_dt=0.0005,
                metrics=StreamSpec(),
                trajectories=False,
                rolling_tail=False,
            )
        assert time.perf_counter() - t0 < 3.0  # the run itself: about 2.4M steps x 2 lanes
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize(
    "opts", [dict(wheel_contacts=True), dict(integrator="RK4"), dict(integrator="implicitfast")]
)
def test_contacts_and_integrators(opts):
    # The wheels' contacts (warm-started constraint solver) and the other integrators:
    # the compiled loop's MjData per thread reaches the state the Batch rows hold.
    cases = lanes("lugre", "slip", "soft-coulomb:K2=1")
    assert_same(*both(cases, **opts))


def test_unwritable_cache_folder_compiles_in_process(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("MJTRACTION_CACHE_DIR", str(blocker / "cache"))  # mkdir fails
    monkeypatch.setattr(cart_batch_compiled, "_loops", {})  # build anew
    cases = lanes("coulomb", "pd", None)[:1]
    assert_same(*both(cases))
    assert not (blocker / "cache").exists()
