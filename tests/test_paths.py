"""Which path ran and why (mjtraction.engines.paths), and the compiled sampled analytic path.

The compiled sampled path of the per-case analytic engine (engines/analytic.py) is checked
against two references that do not use it: the exact zero-order-hold recurrence of a
rolling Coulomb cart, and the solve_ivp-per-sample path at a tight rtol.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from mjtraction import Case
from mjtraction.control.laws import PDController
from mjtraction.engines import simulate, simulate_batch
from mjtraction.engines.rolling import sticks_like_coulomb
from mjtraction.errors import NativeFrictionWarning, SlowPathWarning
from mjtraction.friction import Coulomb, FrictionModel, SoftCoulomb


@dataclass(frozen=True)
class NoKernelFriction(FrictionModel):
    """A user model written with force() only (no kernel): level·tanh(v_s / eps)."""

    eps: float = 0.01
    name: ClassVar[str] = "no-kernel"

    def force(self, v_s, z=None, *, v=None, hold=None):
        return self.level * np.tanh(np.asarray(v_s, dtype=float) / self.eps)


@dataclass(frozen=True)
class MyCoulomb(Coulomb):
    """A trivial subclass: it keeps Coulomb's kernel, so every compiled path."""


@dataclass(frozen=True)
class ForcedCoulomb(Coulomb):
    """Overrides force(): no longer defined by the kernel."""

    def force(self, v_s, z=None, *, v=None, hold=None):
        return super().force(v_s, z, v=v, hold=hold)


@dataclass(frozen=True)
class NativeProbe(SoftCoulomb):
    """A friction class of this file only: its native-contact warning is not yet issued."""


def sampled(duration=1.0, **kw) -> Case:
    return Case(duration=duration, output_dt=0.01, control_dt=0.001, **kw)


def slow_warnings(record, cls) -> list:
    return [w for w in record if issubclass(w.category, SlowPathWarning) and cls in str(w.message)]


# --------------------------------------------------------------------- accuracy (item 3)
def test_compiled_sampled_path_is_the_exact_hold_recurrence_while_rolling():
    """Rolling Coulomb (v_s = 0 throughout: the default case's drive stays below the
    friction level) under law (18) sampled at 1 ms is the double integrator with u held:
    x+ = x + v dt + (u/c) dt²/2, v+ = v + (u/c) dt, u_k = G1 (x_r − x_k) − G2 v_k. ROS2 is
    second order, exact on a constant acceleration, so only rounding separates the two:
    3,000 steps of O(1) numbers, 1e-12 is ~1e-16 of rounding per step with a wide margin."""
    case = sampled(duration=3.0)
    traj = simulate(case, "analytic")
    assert traj.path == "compiled" and traj.path_reason == ""
    ctrl, c, dt = case.controller, case.plant.c, case.control_dt
    x = v = 0.0
    xs, us = [], []
    every = round(case.output_dt / dt)
    for k in range(round(case.duration / dt) + 1):
        u = ctrl.G1 * (case.x_r - x) - ctrl.G2 * v
        if k % every == 0:
            xs.append(x)
            us.append(u)
        a = u / c
        x, v = x + v * dt + 0.5 * a * dt * dt, v + a * dt
    assert np.max(np.abs(traj.v_s)) == 0.0
    np.testing.assert_allclose(traj.x, xs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.u, us, rtol=0, atol=1e-11)


@pytest.mark.parametrize(
    "friction", [Coulomb(level=9.81, stiction=1.2), SoftCoulomb(level=9.81)], ids=str
)
def test_compiled_sampled_path_within_its_stated_bound_when_slipping(friction):
    """A slipping run (law (18) with G1 = 40: the wheel spins up at once, then sticks)
    against the solve_ivp path at rtol 1e-10 (itself within 2e-8 of rtol 1e-12 here). The
    bound is the one analytic.py's doc states, 3e-4 of each signal's peak, first order at
    the switches (measured here: 4.4e-5 on v_s with stiction, 1.5e-5 soft Coulomb)."""
    case = sampled(duration=0.4, friction=friction, controller=PDController(G1=40.0, G2=4.0))
    fast = simulate(case, "analytic")
    ref = simulate(case, "analytic", rtol=1e-10, atol=1e-12)
    assert fast.path == "compiled" and ref.path == "python"
    assert "rtol" in ref.path_reason
    assert np.max(np.abs(ref.v_s)) > 1.0  # it does slip
    for k in ("x", "v", "v_s", "u"):
        a, b = getattr(fast, k), getattr(ref, k)
        assert np.max(np.abs(a - b)) <= 3e-4 * np.max(np.abs(b)), k


# -------------------------------------------------------------- recorded paths (item 4)
def test_analytic_paths_and_reasons():
    case = sampled(duration=0.2)
    assert simulate(case, "analytic", compiled=True).path == "compiled"
    py = simulate(case, "analytic", compiled=False)
    assert (py.path, py.path_reason) == ("python", "compiled=False")
    cont = simulate(case.replace(control_dt=None), "analytic")
    assert cont.path == "python" and "continuous time" in cont.path_reason
    with pytest.raises(ValueError, match=r"compiled=True.*sampled runs only"):
        simulate(case.replace(control_dt=None), "analytic", compiled=True)
    with pytest.raises(ValueError, match="compiled must be None, True or False"):
        simulate(case, "analytic", compiled="yes")
    with pytest.raises(ValueError, match="compiled must be None, True or False"):
        simulate(case, "mujoco", compiled=1)


def test_user_model_warns_once_per_class_and_names_the_method():
    case = sampled(duration=0.05, friction=NoKernelFriction(level=9.81))
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        a = simulate(case, "analytic")
        b = simulate(case.replace(x_r=0.5), "analytic")
        batch = simulate_batch([case, case.replace(x_r=0.5)], "analytic")
        m = simulate(case, "mujoco")
    for r in (a, b, batch, m):
        assert r.path == "python" and "NoKernelFriction" in r.path_reason
    assert batch.trajectory(0).path_reason == batch.path_reason
    (w,) = slow_warnings(record, "NoKernelFriction")
    assert "define NoKernelFriction.force_kernel" in str(w.message)
    with pytest.raises(ValueError, match="NoKernelFriction"):
        simulate(case, "analytic", compiled=True)
    with pytest.raises(ValueError, match="NoKernelFriction"):
        simulate(case, "mujoco", compiled=True)
    with pytest.raises(ValueError, match="NoKernelFriction"):
        simulate_batch([case], "mujoco", compiled=True)


def test_mujoco_compiled_option_on_simulate():
    case = sampled(duration=0.2)
    on = simulate(case, "mujoco", compiled=True)
    off = simulate(case, "mujoco", compiled=False)
    auto = simulate(case, "mujoco")
    assert (on.path, on.path_reason) == ("compiled", "")
    assert (off.path, off.path_reason) == ("python", "compiled=False")
    np.testing.assert_array_equal(on.x, off.x)  # bit-identical paths
    if auto.path == "python":  # not yet paid: says so (the structure may be built already)
        assert "compiled=None compiles" in auto.path_reason


def test_batch_paths_mixed_groups():
    good = sampled(duration=0.05)
    user = good.replace(friction=NoKernelFriction(level=9.81))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SlowPathWarning)
        r = simulate_batch([good, user], "analytic")
        m = simulate_batch([good], "mujoco")
        m_off = simulate_batch([good], "mujoco", compiled=False)
    assert r.path == "mixed" and "NoKernelFriction" in r.path_reason
    assert (m.path, m.path_reason) == ("compiled", "")
    assert (m_off.path, m_off.path_reason) == ("python", "compiled=False")


def test_rolling_tail_by_capability_not_type():
    assert sticks_like_coulomb(Coulomb()) and sticks_like_coulomb(MyCoulomb())
    assert not sticks_like_coulomb(ForcedCoulomb())
    assert not sticks_like_coulomb(SoftCoulomb())
    # law (18) to a 0.5 m step converges and rolls from its first second on (test_rolling)
    base = Case.from_specs(friction="coulomb", controller="pd", duration=3.0, x_r=0.5)
    mine = base.replace(friction=MyCoulomb(level=base.friction.level))
    ref, sub = (simulate_batch([k], "mujoco", nthread=1) for k in (base, mine))
    assert np.isfinite(ref.rolling_from[0])
    np.testing.assert_array_equal(sub.rolling_from, ref.rolling_from)
    np.testing.assert_array_equal(sub.x, ref.x)


def test_native_contact_warns_once_that_case_friction_is_ignored():
    default = Case(duration=0.01, output_dt=0.01)
    own = default.replace(friction=NativeProbe(level=default.plant.g_mu_max))
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        simulate(default, "mujoco", contact="native")
        assert not [w for w in record if issubclass(w.category, NativeFrictionWarning)]
        simulate(own, "mujoco", contact="native")
        simulate(own, "mujoco", contact="native")
    (w,) = [w for w in record if issubclass(w.category, NativeFrictionWarning)]
    assert "MuJoCo's own contact friction" in str(w.message)
    assert "NativeProbe" in str(w.message)
