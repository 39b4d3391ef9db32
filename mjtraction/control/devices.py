"""What stands between the law and the plant: the sensors the law reads and the actuator it
drives. Both default to ideal (the paper's, "full information": the law reads the true x, v
and v_s), and then nothing here runs at all.

**Which sensors** (:class:`Sensors`): a wheel-speed sensor on the driven/braked wheel
(``wheel``), a ground-speed sensor (``ground_speed``: a free-rolling wheel's encoder or an
optical sensor), a position sensor (``position``) and a longitudinal accelerometer
(``accelerometer``). A production ABS/TCS has the first (and maybe the last): :func:`encoders`
is that set. The law's inputs are formed from what is declared only:

- v: the ground-speed sensor's reading, else the shared :class:`SpeedEstimator`
  (:mod:`mjtraction.control.speed`) from the wheel speed (and the accelerometer);
- v_s: the wheel sensor's rim speed − that v;
- x: the position sensor's reading, else odometry, x̂ ← x̂ + v·T from x̂ = 0 (the case's
  start);

and a law gets only the inputs it declares (:attr:`Controller.signals
<mjtraction.control.laws.Controller.signals>`; the others are NaN), a declared one that no
sensor can form being refused when the loop is built (:func:`signal_sources` says where
each comes from).

**Sensors** (:class:`Sensors`): the law sees measured position x [m], cart speed v [m/s]
and wheel-rim speed rω [m/s] (a wheel-speed sensor), so its slip is the measured
rω − v. Each may carry additive Gaussian noise (standard deviations ``noise_x``,
``noise_v``, ``noise_wheel``); the wheel speed may come from an **encoder** of ``counts``
counts per revolution on a wheel of ``radius`` r [m], read as (count now − count one sample
ago)·(2π r/counts)/T, the count being floor(rθ / (2π r/counts)) of the rim travel rθ, which
the sensor state integrates from the wheel speed at the samples (rectangle rule: the same on
every engine), and everything may arrive ``delay`` [s] late (a whole number of samples).
The noise is *counter-based* (:mod:`mjtraction.control.deviates`): sample k of channel j
is a normal deviate computed from (seed, k, j) by SplitMix64 and Box-Muller, so a run is
reproducible from its seed on every engine and lane, needs no generator state, and is the
same whether a run is split or restored.

**Actuator** (:class:`Actuator`): the commanded u (drive or brake) reaches the plant through
a first-order lag of time constant ``lag`` [s] and a rate limit ``rate`` [m/s³], applied at
the control sample rate: u_a ← u_a + clip((u − u_a)(1 − e^{−T/lag}), ±rate·T), held over
the sample (the exact discretisation of the lag for a held command; for T ≪ lag it is the
continuous lag).

The accelerometer reads the body's mean acceleration over the last sample, (v_k − v_{k−1})/T
(an integrating accelerometer; its grade's gravity component taken as compensated), plus
``noise_accel``, delayed like the rest.

Sensors and actuator need a sampled law (the case's control_dt, or MuJoCo's physics step):
noise and delay have no meaning in continuous time. Their state (the delay line, the
encoders' last counts and travels, the accelerometer's last speed, the speed estimate, the
odometry, the actuator's output) is appended to the law's state q, so every engine carries,
saves and restores it with no change of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mjtraction.control.deviates import channel_base, deviate, normal_deviate
from mjtraction.control.speed import SpeedEstimator
from mjtraction.params import check_positive
from mjtraction.scalar.jit import StepKernel, clip

__all__ = [
    "SIGNALS",
    "Actuator",
    "Sensors",
    "actuate_step",
    "encoders",
    "estimator_slot",
    "initial_state",
    "sense_step",
    "signal_sources",
    "wrap_sample",
]

SIGNALS = ("x", "v", "v_s")
"""The measured inputs a law may declare it reads (besides t and the command x_r)."""

MAX_DELAY_SAMPLES = 1_000_000  # a delay line of 24 MB
N_CHANNELS = 4  # the noise channels: x, v, rω, a
N_SENSE_PARAMS = 15  # the length of Sensors.step_kernel(...).params


def sense_step(p, bases, k, x, v, wr, q):
    """The sensors' sample for the compiled loops: the measured (x, v, rω) from the true ones
    at sample k (uint64), the same operations in the same order as :func:`wrap_sample`'s
    (bit-identical: tests/test_step.py).

    p = (noise_x, noise_v, noise_wheel, delay samples d, encoder 1/0, arc [m per count],
    dt [s], accelerometer 1/0, noise_accel [m/s²], ground-speed sensor 1/0, position sensor
    1/0, speed.fall, speed.rise, speed.margin [m/s²], braking 1/0); bases: the four
    channels' :func:`channel_base` (x, v, rω, a); q: the sensors' state in
    :func:`_layout`'s order (the delay line d × [x, v, rω(, a)], the encoder's [count, rim
    travel], the accelerometer's last true speed, the speed estimate, the odometry),
    updated in place.
    """
    nx, nv, nw, d, enc, arc, dt = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    acc, na, ground, position = p[7] != 0.0, p[8], p[9] != 0.0, p[10] != 0.0
    nd = int(d)
    nch = 4 if acc else 3
    ie = nch * nd  # the encoder's state, then the accelerometer's, the speed's, odometry's
    ia = ie + (2 if enc != 0.0 else 0)
    isp = ia + (1 if acc else 0)
    io = isp + (0 if ground else 1)
    xm, vm, wm, am = x, v, wr, 0.0
    if acc:  # the mean acceleration over the last sample (0 at the first)
        prev = q[ia]
        am = 0.0 if prev != prev else (v - prev) / dt
        q[ia] = v
    if nx != 0.0:
        xm = xm + nx * deviate(bases[0], k)
    if nv != 0.0:
        vm = vm + nv * deviate(bases[1], k)
    if nw != 0.0:
        wm = wm + nw * deviate(bases[2], k)
    if acc and na != 0.0:
        am = am + na * deviate(bases[3], k)
    if enc != 0.0:  # counts of rim travel; speed from the count difference over one sample
        travel = q[ie + 1] + dt * wr
        count = np.floor(travel / arc)
        wm = (count - q[ie]) * arc / dt
        q[ie] = count
        q[ie + 1] = travel
    if nd:
        ox, ov, ow, oa = q[0] * 1.0, q[1] * 1.0, q[2] * 1.0, 0.0  # copies (lanes: views)
        if acc:
            oa = q[3] * 1.0
        for j in range(nch * nd - nch):
            q[j] = q[j + nch]
        j0 = nch * nd - nch
        q[j0] = xm
        q[j0 + 1] = vm
        q[j0 + 2] = wm
        if acc:
            q[j0 + 3] = am
        xm, vm, wm, am = ox, ov, ow, oa
    if not ground:  # the vehicle's speed from the wheel (SpeedEstimator.update)
        if acc:
            lo, hi = am - p[13], am + p[13]
        else:
            lo, hi = -p[11], (math.inf if p[14] != 0.0 else p[12])
        prev = q[isp]
        if prev != prev:  # no sample yet: the wheel's speed
            vm = wm
        else:
            a, b = prev + lo * dt, prev + hi * dt
            vm = a if wm < a else (b if wm > b else wm)  # np.clip's min(max(w, a), b)
        q[isp] = vm
    if not position:  # odometry: the distance the speed above has covered
        xm = q[io] * 1.0
        q[io] = xm + vm * dt
    return xm, vm, wm


def actuate_step(p, u, q):
    """The actuator's sample: the applied command from the commanded u. p = (1 − e^{−T/lag}
    (1 without a lag), rate·T), q = [u_a] (in place)."""
    ua = q[0]
    out = ua + clip((u - ua) * p[0], -p[1], p[1])
    q[0] = out
    return out


@dataclass(frozen=True)
class Sensors:
    """The law's measurements (see the module doc); default ideal (full information).

    noise_x: position noise std [m]; noise_v: cart-speed noise std [m/s]
    noise_wheel: wheel-rim-speed noise std [m/s]
    counts: encoder counts per wheel revolution (0: the wheel speed itself)
    radius: the wheel radius the encoder turns with [m] (MuJoCo's default cart: 0.1)
    delay: measurement delay [s], a whole multiple of the sample period
    seed: the noise's seed (any int >= 0)
    wheel, ground_speed, position, accelerometer: which sensors are fitted (bool, or 0/1
        in a SPEC); without ground_speed the law's v is ``speed``'s estimate, without
        position its x is odometry
    noise_accel: the accelerometer's noise std [m/s²]
    speed: the vehicle-speed estimator used without a ground-speed sensor
    """

    noise_x: float = 0.0
    noise_v: float = 0.0
    noise_wheel: float = 0.0
    counts: int = 0
    radius: float = 0.1
    delay: float = 0.0
    seed: int = 0
    wheel: bool = True
    ground_speed: bool = True
    position: bool = True
    accelerometer: bool = False
    noise_accel: float = 0.0
    speed: SpeedEstimator = field(default_factory=SpeedEstimator)

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", check_positive("sensors.radius", self.radius))
        for name in ("wheel", "ground_speed", "position", "accelerometer"):
            value = getattr(self, name)
            if value not in (0, 1) or (not isinstance(value, int | float | np.bool_)):
                raise ValueError(f"sensors.{name} must be a bool (or 0/1), got {value!r}")
            object.__setattr__(self, name, bool(value))
        if not isinstance(self.speed, SpeedEstimator):
            raise ValueError(f"sensors.speed must be a SpeedEstimator, got {self.speed!r}")
        for name in ("noise_x", "noise_v", "noise_wheel", "delay", "noise_accel"):
            object.__setattr__(
                self, name, check_positive(f"sensors.{name}", getattr(self, name), allow_zero=True)
            )
        for name, hi in (("counts", 10**7), ("seed", 2**63 - 1)):
            value = getattr(self, name)
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= hi:
                raise ValueError(f"sensors.{name} must be an integer in [0, {hi}], got {value!r}")
            object.__setattr__(self, name, value)

    @property
    def ideal(self) -> bool:
        """True for full information: every sensor but the accelerometer, exact."""
        noisy = self.noise_x or self.noise_v or self.noise_wheel or self.counts or self.delay
        fitted = self.wheel and self.ground_speed and self.position and not self.accelerometer
        return fitted and not noisy

    def sources(self) -> dict[str, str]:
        """Each law input these sensors can form -> where it comes from (a missing input
        cannot be formed)."""
        out: dict[str, str] = {}
        acc = " and accelerometer" if self.accelerometer else ""
        if self.ground_speed:
            out["v"] = "ground-speed sensor"
        elif self.wheel:
            out["v"] = f"speed estimate ({self.speed.name}: wheel sensor{acc})"
        if self.wheel and "v" in out:
            out["v_s"] = "wheel sensor − v"
        if self.position:
            out["x"] = "position sensor"
        elif "v" in out:
            out["x"] = "odometry (∫ v)"
        return out

    def step_kernel(self, dt: float, braking: bool = False) -> StepKernel:
        """The compiled capability: :func:`sense_step`, its parameters at sample period dt
        [s] (braking: the law commands a brake, which lifts the speed estimate's rise
        limit) and the size of its state (the noise keys: :meth:`noise_bases`)."""
        d = self.delay_samples(dt)
        enc = self.counts > 0
        arc = 2.0 * math.pi * self.radius / self.counts if enc else 1.0  # [m] per count
        sp = self.speed
        p = (
            self.noise_x, self.noise_v, self.noise_wheel, float(d), float(enc), arc, dt,
            float(self.accelerometer), self.noise_accel, float(self.ground_speed),
            float(self.position), sp.fall, sp.rise, sp.margin, float(braking),
        )  # fmt: skip
        n = (4 if self.accelerometer else 3) * d + (2 if enc else 0)
        n += int(self.accelerometer) + (0 if self.ground_speed else sp.n_states)
        n += 0 if self.position else 1
        return StepKernel(sense_step, p, n)

    def noise_bases(self) -> np.ndarray:
        """The four channels' keys (x, v, rω, a) for :func:`sense_step`."""
        return np.array([channel_base(self.seed, j) for j in range(N_CHANNELS)], dtype=np.uint64)

    def delay_samples(self, dt: float) -> int:
        """The delay in samples of period dt [s] (a ValueError if not a whole number)."""
        n = self.delay / dt
        if n > MAX_DELAY_SAMPLES:  # the delay line is the law's state: d samples of 3 floats
            raise ValueError(
                f"sensors.delay = {self.delay:g} s is {n:.3g} samples of {dt:g} s; at most "
                f"{MAX_DELAY_SAMPLES:,}"
            )
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ValueError(
                f"sensors.delay = {self.delay:g} s must be a whole multiple of the sample "
                f"period {dt:g} s"
            )
        return round(n)


def encoders(
    counts: int = 10000,
    noise: float = 0.01,
    delay: float = 0.001,
    *,
    undriven: bool = False,
    accelerometer: bool = False,
    noise_accel: float = 0.05,
    seed: int = 0,
    radius: float = 0.1,
) -> Sensors:
    """What a production ABS/TCS senses: the wheel's encoder (``counts`` per revolution,
    ``noise`` [m/s], ``delay`` [s]); where ``undriven``, a free-rolling wheel's speed
    sensor, which measures the ground speed (a two-wheel-drive car's TCS reference: the
    ground-speed sensor, with ``noise``; no use while braking, when every wheel is braked);
    where ``accelerometer``, a longitudinal accelerometer (``noise_accel`` [m/s²]); no
    position. The defaults are nominal: a 2,500-line quadrature encoder (10,000 counts),
    1 cm/s of noise, 1 ms late, an accelerometer of 0.05 m/s² noise."""
    return Sensors(
        noise_v=noise if undriven else 0.0,
        noise_wheel=noise,
        counts=counts,
        radius=radius,
        delay=delay,
        seed=seed,
        ground_speed=undriven,
        position=False,
        accelerometer=accelerometer,
        noise_accel=noise_accel if accelerometer else 0.0,
    )


def signal_sources(sensors: Sensors | None, controller: Any, estimator: Any = None) -> dict:
    """The inputs ``controller`` receives with these sensors -> where each comes from
    (``level``: the friction estimator's, for a law that takes it); a ValueError naming
    an input it declares that no sensor forms."""
    sensors = Sensors() if sensors is None else sensors
    reads = controller.reads()
    have = sensors.sources()
    missing = sorted(reads - set(have))
    if missing:
        name = controller.name or type(controller).__name__
        raise ValueError(
            f"controller {name} reads {', '.join(missing)}, which no declared sensor gives "
            f"(the sensors form: {', '.join(sorted(have)) or 'nothing'}); declare the sensor "
            "or a controller that does without"
        )
    out = {k: have[k] for k in sorted(reads)}
    if estimator is not None and controller.uses_estimate:
        out["level"] = f"friction estimator ({estimator.name}, from the inputs above)"
    return out


@dataclass(frozen=True)
class Actuator:
    """The path from the command to the plant (see the module doc); default ideal.

    lag: first-order time constant [s] (0: none)
    rate: rate limit on the applied command [m/s³] (inf: none)
    """

    lag: float = 0.0
    rate: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "lag", check_positive("actuator.lag", self.lag, allow_zero=True))
        rate = float(self.rate)
        if not rate > 0:
            raise ValueError(f"actuator.rate must be > 0 (inf: no limit), got {self.rate!r}")
        object.__setattr__(self, "rate", rate)

    @property
    def ideal(self) -> bool:
        return self.lag == 0.0 and math.isinf(self.rate)

    def step_kernel(self, dt: float) -> StepKernel:
        """The compiled capability: :func:`actuate_step` at sample period dt [s]."""
        decay = 1.0 - math.exp(-dt / self.lag) if self.lag > 0 else 1.0
        return StepKernel(actuate_step, (decay, self.rate * dt), 0 if self.ideal else 1)


def _layout(sensors: Sensors, actuator: Actuator, dt: float, n_law: int) -> dict[str, int]:
    """Where each device's state starts in q (after the law's n_law), and the sizes."""
    d = sensors.delay_samples(dt)
    nch = 4 if sensors.accelerometer else 3  # x, v, rω (, a)
    at = {"line": n_law, "d": d, "nch": nch}
    i = n_law + nch * d
    for key, n in (  # the sensors' (sense_step's order), then the actuator's
        ("enc", 2 if sensors.counts else 0),
        ("acc", 1 if sensors.accelerometer else 0),
        ("speed", 0 if sensors.ground_speed else sensors.speed.n_states),
        ("odo", 0 if sensors.position else 1),
        ("act", 0 if actuator.ideal else 1),
    ):
        at[key] = i
        i += n
    at["est"] = i
    return at


def initial_state(
    sensors: Sensors, actuator: Actuator, dt: float, v0: Any, shape: tuple, estimator: Any = None
) -> Any:
    """The appended state at t = 0: the delay line full of the state at rest ([0, v0, v0]
    (, 0): rolling at v0), the encoder at count 0 and travel 0, the actuator's output 0, no
    accelerometer sample yet (NaN), the speed estimator's start, the odometry at 0."""
    at = _layout(sensors, actuator, dt, 0)
    row = [0.0, 1.0, 1.0, 0.0][: at["nch"]]
    v0 = np.asarray(v0)[..., None]
    parts = [np.broadcast_to(np.asarray(row) * v0, (*shape, at["nch"]))] * at["d"]
    if sensors.counts:
        parts.append(np.zeros((*shape, 2)))
    if sensors.accelerometer:
        parts.append(np.full((*shape, 1), np.nan))
    if not sensors.ground_speed:
        parts.append(sensors.speed.initial_state(shape))
    if not sensors.position:
        parts.append(np.zeros((*shape, 1)))
    if not actuator.ideal:
        parts.append(np.zeros((*shape, 1)))
    if estimator is not None:
        parts.append(estimator.initial_state(dt, v0[..., 0], shape))
    return np.concatenate(parts, axis=-1) if parts else np.zeros((*shape, 0))


def estimator_slot(sensors: Sensors, actuator: Actuator, dt: float, n_law: int) -> int:
    """Where the friction estimator's state starts in the law's state q."""
    return _layout(sensors, actuator, dt, n_law)["est"]


def wrap_sample(
    sample,
    sensors: Sensors,
    actuator: Actuator,
    dt: float,
    n_law: int,
    estimator: Any = None,
    level_cell: list | None = None,
    controller: Any = None,
):
    """sample(t, x, v, v_s, q, w) with the sensors before the law and the actuator after.

    The law's state q gets, appended (:func:`initial_state`): the delay line (d samples ×
    [x, v, rω(, a)]), the encoder's [count, rim travel], the accelerometer's last true
    speed, the speed estimate, the odometry, the actuator's output u_a. ``controller``: the
    law, whose undeclared inputs are handed NaN and whose declared ones must be formed by
    the sensors (:func:`signal_sources`, a ValueError now); None: it reads all.
    """
    at = _layout(sensors, actuator, dt, n_law)
    d, nch = at["d"], at["nch"]
    i_line, i_enc, i_act = at["line"], at["enc"], at["act"]
    i_acc, i_speed, i_odo, i_est = at["acc"], at["speed"], at["odo"], at["est"]
    enc = sensors.counts > 0
    arc = 2.0 * math.pi * sensors.radius / sensors.counts if enc else 1.0  # [m] per count
    ap, ideal_act = actuator.step_kernel(dt).params, actuator.ideal
    seed = sensors.seed
    noises = [(0, sensors.noise_x), (1, sensors.noise_v), (2, sensors.noise_wheel)]
    if sensors.accelerometer:
        noises.append((3, sensors.noise_accel))
    n_est = 0 if estimator is None else estimator.n_states(dt)
    speed, ground, position = sensors.speed, sensors.ground_speed, sensors.position
    if controller is not None:
        signal_sources(sensors, controller, estimator)  # refuses an input none forms
        reads = controller.reads()
        braking = controller.actuator == "brake"
    else:
        reads, braking = frozenset(SIGNALS), False
    masked = [j for j, name in enumerate(SIGNALS) if name not in reads]

    def wrapped(t, x, v, v_s, q, w):
        q = np.array(q, dtype=float, copy=True)
        k = np.rint(np.asarray(t, dtype=float) / dt).astype(np.int64)
        wr = v_s + v
        meas = [x, v, wr]
        if nch == 4:  # the mean acceleration over the last sample (0 at the first)
            prev = q[..., i_acc]
            meas.append(np.where(np.isnan(prev), 0.0, (v - prev) / dt))
            q[..., i_acc] = v
        for j, sd in noises:
            if sd:
                meas[j] = meas[j] + sd * normal_deviate(seed, k, j)
        if enc:  # counts of rim travel; speed from the count difference over one sample
            travel = q[..., i_enc + 1] + dt * wr
            count = np.floor(travel / arc)
            meas[2] = (count - q[..., i_enc]) * arc / dt
            q[..., i_enc], q[..., i_enc + 1] = count, travel
        if d:
            line = q[..., i_line : i_line + nch * d]
            out = [line[..., j].copy() for j in range(nch)]  # before the shift
            line[..., :-nch] = line[..., nch:].copy()
            for j in range(nch):
                line[..., j - nch] = meas[j]
            meas = out
        xm, vm, wm = meas[:3]
        if not ground:  # the vehicle's speed from the wheel (and the accelerometer)
            a_m = meas[3] if nch == 4 else None
            vm = speed.update(wm, a_m, q[..., i_speed : i_speed + 1], dt, braking)
        if not position:  # odometry: the distance the speed above has covered
            xm = q[..., i_odo].copy()
            q[..., i_odo] = xm + vm * dt
        if estimator is not None:  # it sees what the law sees
            estimator.update(vm, wm - vm, q[..., i_est : i_est + n_est], dt)
            if level_cell is not None:  # a law that uses the estimate gets it this sample
                level_cell[0] = q[..., i_est].copy()
        inputs = [xm, vm, wm - vm]
        for j in masked:  # what the law does not declare, it does not get
            inputs[j] = np.nan + 0.0 * inputs[j]
        u, q_law, w_next, vh = sample(t, *inputs, q[..., :n_law], w)
        q[..., :n_law] = q_law
        if not ideal_act:
            u = actuate_step(ap, u, q.T[i_act : i_act + 1])  # q.T[j]: the j-th state's column
        if np.ndim(u) == 0:
            u = float(u)
        return u, q, w_next, vh

    return wrapped
