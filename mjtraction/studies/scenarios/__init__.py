"""Named scenarios: the roads and manoeuvres a traction engineer tests on, as data.

Each scenario is a TOML file in this package; ``vehicles.toml`` holds the vehicles they
drive (:class:`Vehicle`: a quarter car of realistic scale, with its source). A scenario
names its ``kind`` (``accelerate``: from rest, the driver asking ``request`` [N m] at the
wheel, the headline the time to ``distance`` [m]; ``brake``: from ``v0`` [m/s] with the
brake's full capacity on demand, the headline the stopping distance over the ideal for
the surface's true peak, v0²/(2 g μ_peak)), its ``surface`` (a name in
:data:`mjtraction.friction.surfaces.SURFACES`), optionally a ``road`` SPEC (a patch or a
step of the surface's level), a ``grade`` [%] and ``sensors`` (a Sensors SPEC; the seed is
the benchmark's). :meth:`Scenario.make_case` turns one into a :class:`~mjtraction.Case`
for a controller SPEC whose ``{request}``, ``{capacity}``, ... placeholders are filled with
the vehicle's numbers in the plant's units (:meth:`Scenario.values`).

Units: the plant is the paper's, per unit mass: u = rτ/J [m/s²] and c = 1 + m r²/J [-],
with J the brake's wheel inertia when braking and the driveline's effective inertia at the
wheel when driving (:class:`Vehicle`). The benchmark's metrics are
:mod:`mjtraction.studies.benchmark.metrics`; :func:`metrics` applies them to one run.

What a road patch changes: its ``scale`` multiplies the surface's level (μ_peak and the
whole curve scale together); the slip at the peak stays the surface's. A patch of another
surface's *shape* would need the road to carry a friction model per segment, which every
engine's friction call would have to honour; it is not built (docs/benchmark.md).

The ``split-mu-brake`` scenario is the four-wheel MuJoCo cart (``cart4``, with
``cart4_options`` and a raw ``[case]`` of :meth:`Case.from_specs` arguments): its metrics
add ``yaw`` [rad] and ``peak_yaw_rate`` [rad/s]; the benchmark's grid leaves it out (it has
its own fixed brake), ``mjtraction scenario run split-mu-brake --engine mujoco`` runs it.
"""

from __future__ import annotations

import os
import string
import tomllib
import types
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from mjtraction.case import Case, Trajectory
from mjtraction.params import check_finite, check_positive
from mjtraction.registry import Registry

__all__ = [
    "KINDS",
    "SCENARIOS",
    "G",
    "Scenario",
    "Vehicle",
    "from_toml",
    "load",
    "metrics",
    "names",
    "run",
    "vehicle",
]

KINDS = ("accelerate", "brake")
G = 9.81  # [m/s²]
CONTROL_DT = 0.005  # [s] 200 Hz: an ABS/TCS control unit's loop (production ECUs: 5-10 ms)
TRACKING = ("pd", "slip")  # the paper's laws: a step far ahead, saturated at the request
FAR = 1000.0  # [m] the tracking laws' step


@dataclass(frozen=True)
class Vehicle:
    """A quarter car (see vehicles.toml for the numbers and their source).

    mass: the quarter's mass m [kg]; radius: wheel radius r [m]
    wheel_inertia: what the brake turns J_w [kg m²]; drive_inertia: the driveline's effective
        inertia at the driven wheel in first gear [kg m²]
    brake_torque: the brake's largest torque [N m]; actuator_lag: first-order lag [s]
    """

    name: str
    mass: float
    radius: float
    wheel_inertia: float
    drive_inertia: float
    brake_torque: float
    actuator_lag: float
    source: str
    description: str = ""

    def __post_init__(self) -> None:
        for f in ("mass", "radius", "wheel_inertia", "drive_inertia", "brake_torque"):
            object.__setattr__(
                self, f, check_positive(f"vehicle {self.name}: {f}", getattr(self, f))
            )
        lag = check_positive(
            f"vehicle {self.name}: actuator_lag", self.actuator_lag, allow_zero=True
        )
        object.__setattr__(self, "actuator_lag", lag)
        if not self.source.strip():
            raise ValueError(f"vehicle {self.name}: source must say where the numbers come from")

    def inertia(self, kind: str) -> float:
        """J [kg m²] for a manoeuvre of ``kind``: the wheel's (brake) or the driveline's."""
        return self.wheel_inertia if kind == "brake" else self.drive_inertia

    def c(self, kind: str, mass: float | None = None) -> float:
        """The plant's c = 1 + m r²/J [-] (``mass`` [kg]: instead of the nominal)."""
        m = self.mass if mass is None else mass
        return 1.0 + m * self.radius**2 / self.inertia(kind)

    def u_of_torque(self, torque: float, kind: str) -> float:
        """A wheel torque [N m] in the plant's units, u = rτ/J [m/s²]."""
        return self.radius * torque / self.inertia(kind)


def _vehicles() -> dict[str, Vehicle]:
    data = tomllib.loads(resources.files(__package__).joinpath("vehicles.toml").read_text())
    return {k: Vehicle(name=k, **v) for k, v in data.items()}


def vehicle(name: str) -> Vehicle:
    """The vehicle called ``name`` in vehicles.toml (a ValueError naming the allowed)."""
    all_ = _vehicles()
    if name not in all_:
        raise ValueError(f"unknown vehicle {name!r}; allowed: {', '.join(all_)}")
    return all_[name]


PRODUCTION_SENSORS = {
    "brake": "encoders:accelerometer=1",
    "accelerate": "encoders:undriven=1",
}
"""What a production controller senses, per scenario kind (:func:`mjtraction.control.devices.
encoders`): braking, the wheel's encoder and a longitudinal accelerometer (an ESC-equipped
car: every wheel is braked, so none measures the ground speed); launching, the driven wheel's
encoder and an undriven wheel's (a two-wheel-drive car's TCS reference)."""


@dataclass(frozen=True)
class Scenario:
    """One scenario (see the module doc).

    name: its file's stem; description: one line; kind: 'accelerate' or 'brake'
    surface: a surface name; vehicle: a vehicles.toml name
    controller: the default controller SPEC (placeholders allowed, see :meth:`values`)
    request: the driver's wheel torque [N m] (accelerate); distance: its target [m]
    v0: initial speed [m/s]; duration [s]; road: a road SPEC; grade [%]
    sensors: what the controllers sense: 'production' (the kind's production set,
    :data:`PRODUCTION_SENSORS`), 'ideal' (full information) or a Sensors SPEC without the
    seed; control_dt: the law's period [s]
    cart4, cart4_options, case: the four-wheel form (split-mu-brake; see the module doc)
    """

    name: str
    description: str
    kind: str
    surface: str = "dry-asphalt"
    vehicle: str = "passenger-car"
    controller: str = ""
    request: float = 600.0
    distance: float = 10.0
    v0: float = 0.0
    duration: float = 5.0
    road: str = "uniform"
    grade: float = 0.0
    sensors: str = "production"
    control_dt: float = CONTROL_DT
    cart4: str | None = None
    cart4_options: dict[str, Any] = field(default_factory=dict)
    case: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(
                f"scenario {self.name}: kind must be one of {KINDS}, got {self.kind!r}"
            )
        if not self.controller:
            default = (
                "tcs:request={request}" if self.kind == "accelerate" else "abs:capacity={capacity}"
            )
            object.__setattr__(self, "controller", default)
        for f in ("request", "distance", "duration", "control_dt"):
            object.__setattr__(
                self, f, check_positive(f"scenario {self.name}: {f}", getattr(self, f))
            )
        object.__setattr__(self, "v0", check_finite(f"scenario {self.name}: v0", self.v0))
        if self.kind == "brake" and not (self.case or self.cart4) and not self.v0 > 0:
            raise ValueError(
                f"scenario {self.name}: a brake scenario needs v0 > 0, got {self.v0:g}"
            )
        if not (self.case or self.cart4):
            from mjtraction.friction.surfaces import surface

            surface(self.surface)  # names the allowed ones
            vehicle(self.vehicle)

    @property
    def four_wheel(self) -> bool:
        return self.cart4 is not None

    @property
    def raw(self) -> bool:
        """The raw form: a ``[case]`` of Case.from_specs arguments (the four-wheel cart, or
        anyone's scenario of the earlier form); its replicates vary nothing (no surface,
        vehicle or sensors of the scenario's own to vary)."""
        return bool(self.case) or self.four_wheel

    def values(self, mass: float | None = None, mu_scale: float = 1.0) -> dict[str, float]:
        """What a controller SPEC's placeholders stand for, in the plant's units:
        ``request`` [m/s²] the driver's torque as u; ``capacity`` [m/s²] the brake's;
        ``build``/``dump`` [m/s³] the rule-based ABS's rates (40 and 20 capacities per
        second); ``c`` [-] the nominal plant's; ``level`` [m/s²] the nominal road's
        (dry asphalt's g·μ_peak: what a controller tuned for the nominal road assumes);
        ``true_level`` [m/s²], ``true_c`` [-] and ``slip_opt`` [-] (the surface's slip at its
        peak): the truth, for the full-information columns."""
        from mjtraction.friction.surfaces import surface

        veh = vehicle(self.vehicle)
        cap = veh.u_of_torque(veh.brake_torque, "brake")
        return {
            "request": veh.u_of_torque(self.request, "accelerate"),
            "capacity": cap,
            "build": 40.0 * cap,
            "dump": 20.0 * cap,
            "c": veh.c(self.kind),
            "level": G * surface("dry-asphalt").mu_peak,
            "true_level": G * surface(self.surface).mu_peak * mu_scale,
            "true_c": veh.c(self.kind, mass),
            "slip_opt": surface(self.surface).slip_peak,
        }

    def controller_spec(
        self, spec: str | None = None, mass: float | None = None, mu_scale: float = 1.0
    ) -> str:
        """``spec`` (default: the scenario's) with its placeholders filled (:meth:`values`;
        a ValueError names an unknown one)."""
        spec = spec or self.controller
        vals = self.values(mass, mu_scale)
        names = {f for _, f, _, _ in string.Formatter().parse(spec) if f is not None}
        bad = sorted(names - vals.keys())
        if bad:
            raise ValueError(
                f"controller SPEC {spec!r}: unknown placeholder(s) {', '.join(bad)}; "
                f"allowed: {', '.join(vals)}"
            )
        return spec.format_map({k: f"{v:.6g}" for k, v in vals.items()})

    def make_case(
        self,
        controller: str | None = None,
        *,
        seed: int = 0,
        mass: float | None = None,
        mu_scale: float = 1.0,
        duration: float | None = None,
        full_info: bool = False,
    ) -> Case:
        """The case for ``controller`` (a SPEC; default the scenario's), sensor-noise
        ``seed``, quarter-car ``mass`` [kg] (default the vehicle's) and the surface's level
        × ``mu_scale`` [-]; ``duration`` [s] instead of the scenario's (tests);
        ``full_info``: ideal sensors whatever the scenario declares (the upper-bound
        columns)."""
        if self.raw:
            raw = dict(self.case)
            if duration is not None:
                raw["duration"] = duration
            spec = self.controller_spec(controller)  # placeholders: the default vehicle's
            return Case.from_specs(x_r=0.0, controller=spec, **raw)
        from mjtraction.friction.surfaces import surface
        from mjtraction.specstrings import make_controller

        veh = vehicle(self.vehicle)
        spec = self.controller_spec(controller, mass=mass, mu_scale=mu_scale)
        vals = self.values()
        law = make_controller(spec)
        x_r = 0.0
        if spec.split(":")[0].strip() in TRACKING:
            import dataclasses

            law = dataclasses.replace(law, u_max=vals["request"])  # type: ignore[call-arg]
            x_r = FAR
        sensors = self.sensor_spec(seed, full_info=full_info)
        dt = self.control_dt
        return Case.from_specs(
            c=veh.c(self.kind, mass),
            g_mu_max=G * surface(self.surface).mu_peak * mu_scale,
            friction=f"surface:name={self.surface},scale={float(mu_scale)!r}",
            controller=law,
            x_r=x_r,
            v0=self.v0,
            duration=self.duration if duration is None else duration,
            output_dt=dt,
            control_dt=dt,
            road=self.road,
            grade=self.grade,
            sensors=sensors or None,
            actuator=f"lag={veh.actuator_lag!r}" if veh.actuator_lag else None,
        )

    def sensor_spec(self, seed: int = 0, *, full_info: bool = False) -> str:
        """The Sensors SPEC of a run ('' : ideal): the scenario's, the production set of its
        kind resolved, the vehicle's wheel radius given to the encoders (and, unless declared,
        one control period's delay), the noise ``seed``."""
        spec = "ideal" if full_info else self.sensors
        if spec == "production":
            spec = PRODUCTION_SENSORS[self.kind]
        if spec == "ideal":
            spec = ""
        extra = [f"seed={seed}"] if seed else []
        if spec.split(":")[0].strip() == "encoders":
            name, _, args = spec.partition(":")
            if "radius=" not in args:  # the vehicle's wheel, unless the scenario says
                extra.append(f"radius={vehicle(self.vehicle).radius!r}")
            if "delay=" not in args:  # one control period late: the ECU's cycle
                extra.append(f"delay={self.control_dt!r}")
            return f"{name}:" + ",".join([a for a in (args,) if a] + extra)
        return ",".join([a for a in (spec,) if a] + extra)

    def optimal_slip(self) -> float:
        """The true surface's slip ratio at its peak [-] (a road patch scales the level,
        not the shape: the same everywhere on the road)."""
        from mjtraction.friction.surfaces import surface

        return surface(self.surface).slip_peak

    def mu_peak(self, mu_scale: float = 1.0) -> float:
        """The true surface's peak μ [-] at the start (x = 0), road profile included."""
        from mjtraction.friction.surfaces import surface
        from mjtraction.specstrings import make_road

        road = make_road(self.road, grade=self.grade)
        return surface(self.surface).mu_peak * mu_scale * float(road.profile(0.0))


def from_toml(path: str | os.PathLike, name: str | None = None) -> Scenario:
    """The scenario in a TOML file of the packaged ones' form; name: default the file's stem."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"scenario file {str(path)!r} cannot be read: {e}") from None
    try:
        return Scenario(name=name or path.stem, **data)
    except TypeError as e:  # a key Scenario does not have, or one missing
        raise ValueError(f"scenario file {str(path)!r}: {e}") from None


def _packaged() -> dict[str, Scenario]:
    root = resources.files(__package__)
    stems = sorted(
        p.name[: -len(".toml")]
        for p in root.iterdir()
        if p.name.endswith(".toml") and p.name != "vehicles.toml"
    )
    return {
        n: Scenario(name=n, **tomllib.loads(root.joinpath(f"{n}.toml").read_text())) for n in stems
    }


def _check(label: str, obj: Any) -> Scenario:
    """A Scenario; a TOML path or a Python function of no arguments returning one is made
    one (only a ``def``: a ``module:Name`` naming a builtin such as os.abort is not called)."""
    if isinstance(obj, types.FunctionType):
        try:
            obj = obj()
        except (TypeError, ValueError) as e:
            raise ValueError(f"{label}: calling {obj!r} failed: {e}") from None
    if isinstance(obj, (str, os.PathLike)):
        obj = from_toml(obj)
    if not isinstance(obj, Scenario):
        raise ValueError(
            f"{label} is {obj!r}, not a Scenario (or a TOML path, or a function returning one)"
        )
    return obj


SCENARIOS: Registry[Scenario] = Registry("scenarios", "scenario", _packaged(), _check)
"""The scenarios by name: the packaged TOML files and plug-ins (:mod:`mjtraction.registry`)."""


def names() -> list[str]:
    """The scenarios: the packaged ones, sorted, then the registered and installed ones."""
    return list(SCENARIOS)


def load(name: str) -> Scenario:
    """The scenario called ``name`` (a ValueError listing the names if there is none)."""
    return SCENARIOS.lookup(name)


def metrics(scenario: Scenario, traj: Trajectory, mu_scale: float = 1.0) -> dict[str, float]:
    """The scenario's metrics of one run (:func:`mjtraction.studies.benchmark.runs.row_metrics`)."""
    from mjtraction.studies.benchmark.runs import row_metrics

    return row_metrics(scenario, traj, mu_scale)


def run(
    name: str | Scenario,
    controller: str | None = None,
    engine: str = "analytic",
    *,
    full_info: bool = False,
    **options: Any,
) -> tuple[Trajectory, dict[str, float]]:
    """Run a scenario with ``controller`` (default: its own) on ``engine``: the trajectory
    and its metrics (options: the engine's; MuJoCo's physics_dt defaults to a stable one).
    full_info: ideal sensors instead of the scenario's (:meth:`Scenario.make_case`)."""
    from mjtraction.engines import simulate
    from mjtraction.studies.benchmark.runs import engine_options

    sc = name if isinstance(name, Scenario) else load(name)
    case = sc.make_case(controller, full_info=full_info)
    if not sc.four_wheel:
        traj = simulate(case, engine, **{**engine_options(case, engine), **options})
        return traj, metrics(sc, traj)
    if engine != "mujoco":
        raise ValueError(f"scenario {sc.name} runs the four-wheel cart on the mujoco engine only")
    import numpy as np

    from mjtraction.vehicles import parse_vehicle, simulate_cart4

    opts = dict(sc.cart4_options)
    if "split" in opts:
        opts["split"] = tuple(opts["split"])
    assert sc.cart4 is not None
    res = simulate_cart4(case, parse_vehicle(sc.cart4), v0=case.v0, **opts, **options)
    from mjtraction.studies.benchmark import metrics as m

    out = m.basic(res.trajectory)
    yaw = np.asarray(res.yaw)
    out["yaw"] = m.final_yaw(yaw)
    out["peak_yaw_rate"] = m.peak_yaw_rate(res.trajectory.t, yaw)
    return res.trajectory, out
