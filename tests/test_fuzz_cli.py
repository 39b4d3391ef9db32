"""Fuzzing the command line (hypothesis, bounded): every input ends in exit 0, 1 or 2 with
no traceback, and nothing runs for long. The commands run in-process through
``mjtraction.cli.main``; durations are drawn small so that a run that hangs shows as a
hypothesis deadline failure rather than a stuck suite."""

from __future__ import annotations

import math
from datetime import timedelta

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mjtraction.cli import main  # noqa: E402

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, 5e-324, 1.0, -1.0, 0.5, 3.0, 50.0]),
)
FRICTIONS = st.sampled_from(
    ["coulomb", "soft-coulomb", "adhesion", "hysteresis", "friedland", "lugre", "reset-integrator"]
)


def _fmt(x: float) -> str:
    return repr(x) if math.isfinite(x) else str(x)


@st.composite
def simulate_args(draw):
    args = ["simulate", "--duration", draw(st.sampled_from(["0.5", "1", "2", "-1", "nan", "0"]))]
    for opt in ("--step", "--c", "--g-mu-max", "--u-max", "--output-dt", "--control-dt"):
        if draw(st.booleans()):
            args += [opt, _fmt(draw(NUMBERS))]
    if draw(st.booleans()):
        key = draw(st.sampled_from(["scale", "sharpness", "stiction", "eps", "sigma0", "z_max"]))
        args += ["--friction", f"{draw(FRICTIONS)}:{key}={_fmt(draw(NUMBERS))}"]
    if draw(st.booleans()):
        g = draw(st.sampled_from(["G1", "G2", "G3", "u"]))
        ctrl = draw(st.sampled_from(["pd", "slip", "torque"]))
        args += ["--controller", f"{ctrl}:{g}={_fmt(draw(NUMBERS))}"]
    if draw(st.booleans()):
        args += ["--engine", "mujoco"]
    return args


@settings(
    max_examples=60,
    deadline=timedelta(seconds=30),
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(args=simulate_args())
def test_simulate_never_tracebacks_or_hangs(args, tmp_path_factory, capsys):
    out = tmp_path_factory.mktemp("fuzz") / "run.csv"
    code = main([*args, "--out", str(out)])
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (args, code, err)
    assert "Traceback" not in err
    if code != 0:
        assert err.strip(), "a failure says why"
        assert not out.exists(), "a failed command writes nothing"
