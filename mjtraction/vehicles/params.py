"""Parameters of the four-wheel cart: :class:`Cart4Params` and its SPEC ``cart4:key=value``.

Geometry (x forward, y left, z up): the wheelbase L = l_f + l_r, the whole vehicle's centre
of mass a distance ``cg_front`` (l_f) behind the front axle and ``cg_height`` (h) above the
ground at rest, the track (left-right wheel distance) and the wheel radius r. Masses: the
chassis (sprung) and each of the four wheels (unsprung); m = chassis_mass + 4 wheel_mass.
Inertias: the chassis' principal inertias about its own centre of mass, each wheel's spin
inertia (a sphere: the same about every axis) and the armature of a driven wheel's motor
(the rotor, counted in the drive inertia J as the paper counts it; undriven wheels have no
motor). The suspension is a linear spring-damper per wheel, preloaded so that it sits at
its rest length under the static load.

``Cart4Params.from_spec("cart4:wheelbase=0.6,cg_height=0.2")`` parses the CLI's form; an
unknown key, a bad value or an impossible geometry is a ValueError naming the key and what
is allowed, raised before any model is built.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from mjtraction.params import check_positive
from mjtraction.specstrings import SpecError, parse_spec

__all__ = ["DIFFERENTIALS", "DRIVES", "VEHICLES", "Cart4Params", "parse_vehicle"]

DRIVES = ("rear", "front", "all")
"""Which axles are driven."""
DIFFERENTIALS = ("open", "independent")
"""How a driven axle's torque reaches its wheels: an open differential (equal torque to
left and right, one command per axle) or one motor command per wheel."""
VEHICLES = ("cart", "cart4")
"""``cart``: the paper's one-axle cart (the default, mjtraction.engines.cart);
``cart4``: this package's four-wheel cart."""

G = 9.81  # [m/s²], the package's default gravity (mjtraction.engines.cartmodel.DEFAULT_G)


@dataclass(frozen=True)
class Cart4Params:
    """The four-wheel cart (defaults: m = 1 kg, 60 % of the weight on the front axle).

    wheelbase: L, front to rear axle [m]
    cg_front: l_f, horizontal distance from the centre of mass back from the front axle
        [m], 0 < l_f < L (l_r = L − l_f)
    cg_height: h, height of the whole vehicle's centre of mass above the ground at rest [m],
        > radius (the chassis rides above the axles)
    track: distance between the left and right wheel centres [m]
    radius: wheel radius r [m]
    chassis_mass: sprung mass [kg]; wheel_mass: each wheel's mass [kg]
    chassis_ixx, chassis_iyy, chassis_izz: the chassis' principal inertias about its own
        centre of mass (roll, pitch, yaw) [kg m²]
    wheel_inertia: each wheel's inertia about its axle (and every other axis) [kg m²]
    armature: the motor rotor's inertia on each driven wheel [kg m²], >= 0
    stiffness: suspension spring rate per wheel [N/m]
    damping: suspension damping per wheel [N s/m], >= 0
    g: gravitational acceleration [m/s²]
    """

    wheelbase: float = 0.5
    cg_front: float = 0.2
    cg_height: float = 0.15
    track: float = 0.3
    radius: float = 0.1
    chassis_mass: float = 0.8
    wheel_mass: float = 0.05
    chassis_ixx: float = 0.006667
    chassis_iyy: float = 0.01733
    chassis_izz: float = 0.02267
    wheel_inertia: float = 2e-4
    armature: float = 0.01
    stiffness: float = 500.0
    damping: float = 10.0
    g: float = G

    def __post_init__(self) -> None:
        zero_ok = {"armature", "damping"}
        for f in dataclasses.fields(self):
            value = check_positive(
                f"cart4.{f.name}", getattr(self, f.name), allow_zero=f.name in zero_ok
            )
            object.__setattr__(self, f.name, value)
        L, r = self.wheelbase, self.radius
        if not 0.0 < self.cg_front < L:
            raise ValueError(
                f"cart4.cg_front (l_f) must be between 0 and the wheelbase {L:g} m, "
                f"got {self.cg_front:g}"
            )
        if not self.cg_height > r:
            raise ValueError(
                f"cart4.cg_height must be above the wheel radius {r:g} m (the chassis rides "
                f"above the axles), got {self.cg_height:g}"
            )
        for name, lo, hi in (
            ("wheelbase", 1e-2, 100.0),
            ("track", 1e-2, 100.0),
            ("radius", 1e-3, 10.0),
            ("cg_height", 1e-3, 100.0),
            ("chassis_mass", 1e-3, 1e6),
            ("wheel_mass", 1e-4, 1e5),
            ("g", 1e-2, 1e3),
        ):
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise ValueError(f"cart4.{name} = {value:g} is outside [{lo:g}, {hi:g}]")
        ixx, iyy, izz = self.chassis_ixx, self.chassis_iyy, self.chassis_izz
        if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
            raise ValueError(
                "cart4.chassis_ixx, chassis_iyy, chassis_izz violate the triangle "
                f"inequality of a rigid body's inertias (got {ixx:g}, {iyy:g}, {izz:g})"
            )
        w = self.wheel_mass
        if self.wheel_inertia > 0.5 * w * r * r * 1.0001:
            raise ValueError(
                f"cart4.wheel_inertia must be <= 0.5 wheel_mass radius² = {0.5 * w * r * r:g} "
                f"kg m² (a solid disc), got {self.wheel_inertia:g}"
            )
        if self.sag > 0.5 * r:
            raise ValueError(
                f"cart4.stiffness = {self.stiffness:g} N/m is too soft: the static sag "
                f"{self.sag:.3g} m exceeds half the wheel radius; allowed >= "
                f"{self.stiffness * self.sag / (0.5 * r):.3g}"
            )

    # -- derived quantities ---------------------------------------------------------------
    @property
    def mass(self) -> float:
        """m, the whole vehicle [kg]."""
        return self.chassis_mass + 4.0 * self.wheel_mass

    @property
    def cg_rear(self) -> float:
        """l_r = L − l_f [m]."""
        return self.wheelbase - self.cg_front

    @property
    def static_front(self) -> float:
        """N_f at rest, m g l_r / L [N] (both front wheels)."""
        return self.mass * self.g * self.cg_rear / self.wheelbase

    @property
    def static_rear(self) -> float:
        """N_r at rest, m g l_f / L [N] (both rear wheels)."""
        return self.mass * self.g * self.cg_front / self.wheelbase

    @property
    def sag(self) -> float:
        """The larger static deflection of a spring under its corner's sprung load [m]."""
        sprung = max(self.static_front, self.static_rear) / 2.0 - self.wheel_mass * self.g
        return max(sprung, 0.0) / self.stiffness

    def chassis_com(self) -> tuple[float, float]:
        """(x, z) of the chassis' own centre of mass in the vehicle frame [m] (origin: the
        vehicle's centre of mass): chassis plus wheels balance at the origin."""
        w, mc = self.wheel_mass, self.chassis_mass
        x = 2.0 * w * (self.cg_rear - self.cg_front) / mc
        z = 4.0 * w * (self.cg_height - self.radius) / mc
        return x, z

    def drive_inertia(self, drive: str) -> float:
        """J, the inertia the drive accelerates: wheel inertia + armature of each driven
        wheel [kg m²]."""
        return driven_wheels(drive).__len__() * (self.wheel_inertia + self.armature)

    def c(self, drive: str) -> float:
        """The paper's inertia ratio for this drive, c = 1 + m r² / J [-] (the undriven
        wheels' spin inertia is not in it: see mjtraction.vehicles.reduced)."""
        return 1.0 + self.mass * self.radius**2 / self.drive_inertia(drive)

    # -- SPEC ----------------------------------------------------------------------------
    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The keys a ``cart4:key=value`` SPEC accepts."""
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_spec(cls, spec: str) -> Cart4Params:
        """``cart4`` or ``cart4:key=value,...`` (keys: :meth:`keys`); ValueError otherwise."""
        name, values = parse_spec(spec, "vehicle")
        if name != "cart4":
            raise SpecError(
                f"vehicle {spec!r}: Cart4Params takes a 'cart4' SPEC, got {name!r} "
                f"(vehicles: {', '.join(VEHICLES)})"
            )
        unknown = sorted(set(values) - set(cls.keys()))
        if unknown:
            raise SpecError(
                f"unknown key(s) {', '.join(unknown)} for vehicle cart4; allowed: "
                f"{', '.join(cls.keys())}"
            )
        try:
            return cls(**values)
        except ValueError as e:
            raise SpecError(f"vehicle cart4: {e}") from None


def parse_vehicle(spec: str) -> Cart4Params | None:
    """A ``--vehicle`` SPEC: None for ``cart`` (the paper's cart, no keys), Cart4Params for
    ``cart4[:k=v,...]``; a SpecError (a ValueError) naming the allowed vehicles otherwise."""
    name, values = parse_spec(spec, "vehicle")
    if name == "cart":
        if values:
            raise SpecError(
                f"vehicle cart (the paper's cart) takes no keys, got {', '.join(values)}; "
                "its parameters are the case's (c, g_mu_max)"
            )
        return None
    if name == "cart4":
        return Cart4Params.from_spec(spec)
    raise SpecError(f"unknown vehicle {name!r}; allowed: {', '.join(VEHICLES)}")


WHEELS = ("fl", "fr", "rl", "rr")
"""Wheel names: front/rear, left/right (left is +y)."""


def driven_wheels(drive: str) -> tuple[str, ...]:
    """The wheels a drive turns, in :data:`WHEELS` order."""
    if drive not in DRIVES:
        raise ValueError(f"drive must be one of {', '.join(DRIVES)}, got {drive!r}")
    axles = {"rear": ("r",), "front": ("f",), "all": ("f", "r")}[drive]
    return tuple(w for w in WHEELS if w[0] in axles)


def check_differential(differential: str) -> str:
    if differential not in DIFFERENTIALS:
        raise ValueError(
            f"differential must be one of {', '.join(DIFFERENTIALS)}, got {differential!r}"
        )
    return differential


def check_split(split: tuple[float, float] | None) -> tuple[float, float] | None:
    """A split-μ road (left, right): friction scale factors [-] of each side, > 0."""
    if split is None:
        return None
    try:
        left, right = split
    except (TypeError, ValueError):
        raise ValueError(f"split must be (left, right) scale factors, got {split!r}") from None
    out = []
    for side, s in (("left", left), ("right", right)):
        s = check_positive(f"split {side} scale", s)
        if not math.isfinite(s) or s > 100:
            raise ValueError(f"split {side} scale must be in (0, 100], got {s:g}")
        out.append(s)
    return out[0], out[1]
