"""Native contact keeps a spinning wheel on the ground (issue 24): a few points of the grid
that scripts/bench_native_contact.py runs in full (docs/mujoco.md has its numbers)."""

from __future__ import annotations

import dataclasses

import pytest

from mjtraction.engines.cartmodel import (
    GEOM_CONTACT,
    NativeContact,
    build_model,
    physical_params,
    rest_pose,
)
from mjtraction.engines.contactprobe import Variant, probe, probe4

# Short runs: 1.5 s, measured over the last 1 s (the hop of the old settings starts within
# 0.1 s: the slip, which feeds it, grows from the first step).
RUN = dict(duration=1.5, window=1.0)


def _sink() -> float:
    """δ/(2r): the rolling radius' shortfall of the default model at rest [-]."""
    import mujoco

    from mjtraction.case import Case

    phys = physical_params(Case.from_specs())
    model = build_model(phys, "native")
    _, sink = rest_pose(model, mujoco.MjData(model), 0.3)
    return 0.5 * sink / phys.r


@pytest.mark.parametrize(("mu", "demand"), [(0.2, 3.0), (0.2, 10.0), (1.0, 3.0), (1.0, 10.0)])
def test_a_spinning_wheel_stays_on_the_ground(mu, demand):
    p = probe(mu, demand, **RUN)
    # The done-when figures, on the shipped model with its defaults.
    assert p.contact >= 0.99
    assert p.normal_rms <= 0.10
    assert p.peak_traction <= 1.1
    assert p.cone <= 1.0 + 1e-6  # the solver's elliptic cone, |f_t| <= μ f_n
    # Slip against the injected engine's Coulomb run. Native contact rolls on r − δ/2 (the
    # contact point at mid-penetration δ), so its spin-up differs from the nominal-r
    # Coulomb cart by −(δ/2r)·u/(u − c g μ) = −(δ/2r)·demand/(demand − 1) relative, to
    # first order in δ/r (δ/2r = 4e-4 here, read from the model, not fitted); 1e-4 more
    # allows the rest (c = 1.001 and the first steps' transient, measured < 3e-5).
    expected = -_sink() * demand / (demand - 1.0)
    assert p.slip_error == pytest.approx(expected, abs=1e-4)
    # The mean acceleration is the road's limit g μ (Coulomb sliding), to 0.1 %.
    assert p.accel == pytest.approx(1.0, abs=1e-3)


def test_the_old_settings_hop():
    """The failure side: MuJoCo's fixed friction reference −b·v_s (b = 200 1/s) with the
    stiff normal of before issue 24 throws the wheel off the floor (the measurement can
    tell a hopping wheel from a rolling one)."""
    old = GEOM_CONTACT  # the settings before issue 24
    p = probe(0.2, 3.0, native=old, coulomb=False, **RUN)
    assert p.contact < 0.5 and p.normal_rms > 1.0 and p.peak_traction > 5.0
    # Only the friction reference capped: the soft normal is needed too at μ = 1, 10x,
    # where the drive's own tangential pull μ·u lifts a stiff contact.
    capped = dataclasses.replace(old, friction_ceiling=1.2, solreffriction=(0.3, 1.0))
    q = probe(1.0, 10.0, native=capped, coulomb=False, **RUN)
    assert q.contact < 0.9


def test_rolling_below_the_limit_still_sticks():
    p = probe(0.2, 0.5, coulomb=False, **RUN)
    assert p.contact == 1.0 and p.normal_rms < 1e-3
    # traction u/c = half the limit, inside the cone
    assert p.peak_traction == pytest.approx(0.5, abs=2e-3)
    assert abs(p.slip) < 1e-4  # creep on the rolling radius [m/s] (measured 5e-6)


def test_bad_probe_input():
    with pytest.raises(ValueError, match="mu"):
        probe(0.0, 3.0)
    with pytest.raises(ValueError, match="window"):
        probe(0.2, 3.0, duration=1.0, window=2.0)
    with pytest.raises(ValueError, match="geom must be one of"):
        Variant(geom="torus")
    with pytest.raises(ValueError, match="friction_ceiling"):
        NativeContact(friction_ceiling=-1.0)
    with pytest.raises(ValueError, match="solreffriction"):
        NativeContact(solreffriction=(0.0, 1.0))
    with pytest.raises(ValueError, match="margin"):
        NativeContact(margin=-1e-3)


@pytest.mark.parametrize(("mu", "demand"), [(0.2, 3.0), (1.0, 10.0)])
def test_the_four_wheel_carts_spinning_wheels_stay_on_the_ground(mu, demand):
    # Rear drive, constant torque demand·c·g·μ·J/r from rest (c = 1.49): the issue's
    # done-when figures on the four-wheel cart's shipped model, and its driven wheels'
    # traction on the cone, Σ|F| = μ ΣN to 1e-6 (Coulomb sliding). Measured: contact 100 %,
    # normal RMS 1.6e-7 / 7.0e-7 of m g, cone 1.000, slip vs the injected Coulomb run
    # +1.6e-4 / +6.3e-5.
    p = probe4(mu, demand, **RUN)
    assert p.contact >= 0.99
    assert p.normal_rms <= 0.10
    assert p.cone == pytest.approx(1.0, abs=1e-6)
    # The slip against the injected Coulomb four-wheel cart (its normal forces are the
    # previous step's, its contact points at the nominal radius): 1e-3 relative allows the
    # native contact's depth (δ/2r ≈ 4e-4 on the one-axle cart, the same order here).
    assert p.slip_error == pytest.approx(0.0, abs=1e-3)


def test_the_four_wheel_cart_hops_with_the_old_settings():
    # The failure side on the four-wheel cart: GEOM_CONTACT on its pairs (no solreffriction,
    # no schedule) hops as before issue 24 (measured 7.1 % of steps in contact at 3 s).
    p = probe4(0.2, 3.0, native=GEOM_CONTACT, coulomb=False, **RUN)
    assert p.contact < 0.5
    assert p.normal_rms > 0.5
