"""python-control interop: slip loop as LTI, friction as DescribingFunctionNonlinearity."""

import builtins
import math
import re
from pathlib import Path

import control
import numpy as np
import pytest

from mjtraction.analysis.describing import characteristic_polynomial, describing_function
from mjtraction.analysis.harmonic import slip_loop_response
from mjtraction.analysis.interop import (
    closed_loop_ss,
    friction_nonlinearity,
    require_control,
    slip_loop_ss,
    slip_loop_tf,
)
from mjtraction.control.laws import PDController, SlipController
from mjtraction.friction import Coulomb, Hysteresis, LuGre, SoftCoulomb
from mjtraction.params import PlantParams

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = [PDController(), SlipController(), SlipController(G1=2.0, G2=1.0, G3=0.5)]


@pytest.mark.parametrize("controller", CONTROLLERS, ids=lambda c: f"{c.name}-{c.G1}")
def test_state_space_and_transfer_function_agree_with_g(controller):
    plant = PlantParams(c=1.6)
    w = np.array([0.2, 1.0, 7.0])
    ours = slip_loop_response(plant, controller, w)
    for sys in (slip_loop_ss(plant, controller), slip_loop_tf(plant, controller)):
        np.testing.assert_allclose(sys(1j * w), ours, rtol=1e-12)
    # the state space's own transfer function (python-control's ss2tf) is the same G(s)
    tf = control.ss2tf(slip_loop_ss(plant, controller))
    np.testing.assert_allclose(tf(1j * w), ours, rtol=1e-9)


@pytest.mark.parametrize("controller", CONTROLLERS, ids=lambda c: f"{c.name}-{c.G1}")
@pytest.mark.parametrize("N", [0.2, 1.5])
def test_closed_loop_poles_are_the_characteristic_roots(controller, N):
    plant = PlantParams(c=1.3)
    poles = np.sort_complex(control.poles(closed_loop_ss(N, plant, controller)))
    roots = np.sort_complex(np.roots(characteristic_polynomial(N, plant, controller)))
    np.testing.assert_allclose(poles, roots, rtol=1e-8, atol=1e-10)


def test_describing_function_response_finds_the_coulomb_limit_cycle():
    plant, ctrl, k = PlantParams(c=1.0), PDController(G1=1.0, G2=1.414), 1.0
    resp = control.describing_function_response(
        slip_loop_tf(plant, ctrl),
        friction_nonlinearity(Coulomb(level=k)),
        np.linspace(1.0, 3.0, 40),  # no node on A* or Ω: a crossing on a node is found twice
        np.linspace(0.5, 2.0, 300),
    )
    assert len(resp.intersections) == 1
    a, w = resp.intersections[0]
    # closed forms: A* = 4 K c G2/(π G1), Ω = √(G1/c); python-control refines with
    # scipy.optimize.minimize on |1 + H N|², default gtol: ~1e-5 relative.
    assert a == pytest.approx(4 * k * 1.0 * 1.414 / (math.pi * 1.0), rel=1e-4)
    assert w == pytest.approx(1.0, rel=1e-4)


@pytest.mark.parametrize("model", [Coulomb(level=1.3), SoftCoulomb(sharpness=4.0), Hysteresis()])
def test_nonlinearity_describing_function_and_numeric_fallback(model):
    f = friction_nonlinearity(model)
    assert isinstance(f, control.DescribingFunctionNonlinearity)
    amps = np.array([0.05, 0.5, 2.0])
    ours = describing_function(model, amps)
    np.testing.assert_allclose(control.describing_function(f, amps), ours, rtol=1e-15)
    # python-control's own fixed-grid integration of __call__ (no method): 2e4 points give
    # ~1e-4 at the jumps (sign, hysteresis branch switch at the peak of |v_s|)
    numeric = control.describing_function(f, amps, num_points=20000, try_method=False)
    np.testing.assert_allclose(numeric, describing_function(model, amps), rtol=2e-3, atol=2e-4)


def test_dynamic_and_bad_models_are_refused():
    with pytest.raises(ValueError, match="omega"):
        friction_nonlinearity(LuGre())
    with pytest.raises(ValueError, match="FrictionModel"):
        friction_nonlinearity("coulomb")
    with pytest.raises(ValueError, match="u_max"):
        slip_loop_tf(PlantParams(), PDController(u_max=10.0))


def test_missing_python_control_names_the_extra(monkeypatch):
    real_import = builtins.__import__

    def no_control(name, *args, **kwargs):
        if name == "control" or name.startswith("control."):
            raise ImportError("No module named 'control'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_control)
    with pytest.raises(ImportError, match=r"mjtraction\[analysis\]"):
        require_control()


def test_docs_example_runs():
    text = (ROOT / "docs" / "analysis.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "docs/analysis.md has no python block"
    ns: dict = {}
    exec(compile(blocks[0], "docs/analysis.md", "exec"), ns)
    ((a, w),) = ns["resp"].intersections
    assert a == pytest.approx(4 * 1.414 / math.pi, rel=1e-4)
    assert w == pytest.approx(1.0, rel=1e-4)


def test_analysis_refuses_laws_without_the_gains():
    # The frequency-domain analysis reads G1, G2 (G3) of law (18) or (22); other laws (an
    # open-loop torque, a brake, a slip controller of one's own) used to raise an
    # AttributeError deep inside; now a ValueError naming the parameter, before any work.
    from mjtraction.analysis.describing import critical_amplitude, critical_gain, is_stable
    from mjtraction.analysis.limitcycle import predict_limit_cycle
    from mjtraction.control.laws import BrakeController, TorqueController
    from mjtraction.control.slipcontrol import TractionControl

    plant = PlantParams()
    for ctrl in (TorqueController(), BrakeController(), TractionControl()):
        for call in (
            lambda c: slip_loop_response(plant, c, 1.0),
            lambda c: slip_loop_tf(plant, c),
            lambda c: slip_loop_ss(plant, c),
            lambda c: closed_loop_ss(1.0, plant, c),
            lambda c: characteristic_polynomial(1.0, plant, c),
            lambda c: is_stable(1.0, plant, c),
            lambda c: critical_gain(plant, c),
            lambda c: critical_amplitude(Coulomb(), plant, c),
            lambda c: predict_limit_cycle(Coulomb(), plant, c),
        ):
            with pytest.raises(ValueError, match=r"controller must be law \(18\)"):
                call(ctrl)
