"""Parameters: conversions between the paper's normalized form and the physical cart."""

import math

import pytest

from mjtraction.params import PhysicalParams, PlantParams


def test_c_is_one_plus_m_r2_over_j():
    p = PhysicalParams(m=2.0, J=0.5, r=0.3, g=9.81, mu_max=0.7)
    assert p.c == pytest.approx(1 + 2.0 * 0.09 / 0.5, rel=1e-15)
    assert p.g_mu_max == pytest.approx(9.81 * 0.7, rel=1e-15)


@pytest.mark.parametrize("c,gmu", [(1.5, 1.0), (3.0, 2.5), (1.001, 0.3)])
def test_round_trip_normalized_physical(c, gmu):
    plant = PlantParams(c=c, g_mu_max=gmu)
    phys = plant.to_physical(m=3.0, r=0.2, g=9.81)
    back = phys.to_normalized()
    # Two divisions and a multiplication: a few ulps.
    assert back.c == pytest.approx(c, rel=1e-14)
    assert back.g_mu_max == pytest.approx(gmu, rel=1e-14)
    assert phys.m == 3.0 and phys.r == 0.2


def test_torque_and_u_convert_both_ways():
    p = PhysicalParams(m=1.0, J=0.02, r=0.1)
    # u = r τ / J from v̇_s = r ω̇ − v̇ with J ω̇ = τ − r F (erratum E2: not τ/J).
    assert p.u_from_torque(0.5) == pytest.approx(0.1 * 0.5 / 0.02, rel=1e-15)
    assert p.torque_from_u(p.u_from_torque(0.37)) == pytest.approx(0.37, rel=1e-15)


def test_c_equal_one_has_no_physical_cart():
    with pytest.raises(ValueError, match="infinite wheel inertia"):
        PlantParams(c=1.0).to_physical()


@pytest.mark.parametrize(
    "kwargs,name",
    [
        ({"m": -1.0}, "m"),
        ({"J": 0.0}, "J"),
        ({"r": 0.0}, "r"),
        ({"mu_max": -0.1}, "mu_max"),
        ({"g": math.nan}, "g"),
        ({"m": "heavy"}, "m"),
    ],
)
def test_physical_refuses_impossible_values(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        PhysicalParams(**kwargs)


@pytest.mark.parametrize(
    "kwargs,name", [({"c": 0.9}, "c"), ({"g_mu_max": 0.0}, "g_mu_max"), ({"c": math.inf}, "c")]
)
def test_normalized_refuses_impossible_values(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PlantParams(**kwargs)
