"""What stands between the law and the plant: the sensors the law reads and the actuator it
drives. Both default to ideal (the paper's), and then nothing here runs at all.

**Sensors** (:class:`Sensors`): the law sees measured position x [m], cart speed v [m/s]
and wheel-rim speed rω [m/s] (a wheel-speed sensor), so its slip is the measured
rω − v. Each may carry additive Gaussian noise (standard deviations ``noise_x``,
``noise_v``, ``noise_wheel``); the wheel speed may come from an **encoder** of ``counts``
counts per revolution on a wheel of ``radius`` r [m], read as (count now − count one sample
ago)·(2π r/counts)/T, the count being floor(rθ / (2π r/counts)) of the rim travel rθ, which
the sensor state integrates from the wheel speed at the samples (rectangle rule: the same on
every engine), and everything may arrive ``delay`` [s] late (a whole number of samples).
The noise is *counter-based*: sample k of channel j is a normal deviate computed from
(seed, k, j) by SplitMix64 and Box-Muller, so a run is reproducible from its seed on every
engine and lane, needs no generator state, and is the same whether a run is split or
restored.

**Actuator** (:class:`Actuator`): the commanded u (drive or brake) reaches the plant through
a first-order lag of time constant ``lag`` [s] and a rate limit ``rate`` [m/s³], applied at
the control sample rate: u_a ← u_a + clip((u − u_a)(1 − e^{−T/lag}), ±rate·T), held over
the sample (the exact discretisation of the lag for a held command; for T ≪ lag it is the
continuous lag).

Sensors and actuator need a sampled law (the case's control_dt, or MuJoCo's physics step):
noise and delay have no meaning in continuous time. Their state (the delay line, the
encoder's last count and rim travel, the actuator's output) is appended to the law's state
q, so every engine carries, saves and restores it with no change of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from mjtraction.params import check_positive

__all__ = [
    "Actuator",
    "Sensors",
    "estimator_slot",
    "initial_state",
    "normal_deviate",
    "wrap_sample",
]

_MASK = (1 << 64) - 1


def _splitmix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser on uint64 arrays (Steele, Lea & Flood 2014)."""
    with np.errstate(over="ignore"):
        z = z + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def normal_deviate(seed: int, k: Any, channel: int) -> Any:
    """A standard normal deviate for sample k (int or int array) of ``channel``: the same
    for the same (seed, k, channel), independent across them (Box-Muller on two SplitMix64
    uniforms of the 53-bit kind)."""
    kk = np.asarray(k, dtype=np.uint64)
    base = (np.uint64(seed & _MASK) * np.uint64(0x100000001B3)) ^ np.uint64(channel * 0x9E37 + 1)
    with np.errstate(over="ignore"):
        a = _splitmix64(base ^ (kk * np.uint64(2)))
        b = _splitmix64(base ^ (kk * np.uint64(2) + np.uint64(1)))
    u1 = ((a >> np.uint64(11)).astype(float) + 0.5) / 2.0**53  # (0, 1)
    u2 = (b >> np.uint64(11)).astype(float) / 2.0**53
    out = np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * math.pi * u2)
    return float(out) if np.ndim(out) == 0 else out


MAX_DELAY_SAMPLES = 1_000_000  # a delay line of 24 MB


@dataclass(frozen=True)
class Sensors:
    """The law's measurements (see the module doc); default ideal.

    noise_x: position noise std [m]; noise_v: cart-speed noise std [m/s]
    noise_wheel: wheel-rim-speed noise std [m/s]
    counts: encoder counts per wheel revolution (0: the wheel speed itself)
    radius: the wheel radius the encoder turns with [m] (MuJoCo's default cart: 0.1)
    delay: measurement delay [s], a whole multiple of the sample period
    seed: the noise's seed (any int >= 0)
    """

    noise_x: float = 0.0
    noise_v: float = 0.0
    noise_wheel: float = 0.0
    counts: int = 0
    radius: float = 0.1
    delay: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", check_positive("sensors.radius", self.radius))
        for name in ("noise_x", "noise_v", "noise_wheel", "delay"):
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
        return not (self.noise_x or self.noise_v or self.noise_wheel or self.counts or self.delay)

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


def initial_state(
    sensors: Sensors, actuator: Actuator, dt: float, v0: Any, shape: tuple, estimator: Any = None
) -> Any:
    """The appended state at t = 0: the delay line full of the state at rest ([0, v0, v0]:
    rolling at v0), the encoder at count 0 and travel 0, the actuator's output 0."""
    d = sensors.delay_samples(dt)
    parts = [
        np.broadcast_to(np.asarray([0.0, 1.0, 1.0]) * np.asarray(v0)[..., None], (*shape, 3))
    ] * d
    if sensors.counts:
        parts.append(np.zeros((*shape, 2)))
    if not actuator.ideal:
        parts.append(np.zeros((*shape, 1)))
    if estimator is not None:
        parts.append(estimator.initial_state(dt, v0, shape))
    return np.concatenate(parts, axis=-1) if parts else np.zeros((*shape, 0))


def estimator_slot(sensors: Sensors, actuator: Actuator, dt: float, n_law: int) -> int:
    """Where the friction estimator's state starts in the law's state q."""
    d = sensors.delay_samples(dt)
    return n_law + 3 * d + (2 if sensors.counts else 0) + (0 if actuator.ideal else 1)


def wrap_sample(
    sample,
    sensors: Sensors,
    actuator: Actuator,
    dt: float,
    n_law: int,
    estimator: Any = None,
    level_cell: list | None = None,
):
    """sample(t, x, v, v_s, q, w) with the sensors before the law and the actuator after.

    The law's state q gets, appended (:func:`initial_state`): the delay line (d samples ×
    [x, v, rω]), the encoder's [count, rim travel] and the actuator's output u_a.
    """
    d = sensors.delay_samples(dt)
    enc = sensors.counts > 0
    arc = 2.0 * math.pi * sensors.radius / sensors.counts if enc else 1.0  # [m] per count
    decay = 1.0 - math.exp(-dt / actuator.lag) if actuator.lag > 0 else 1.0
    step = actuator.rate * dt
    seed = sensors.seed
    noises = ((0, sensors.noise_x), (1, sensors.noise_v), (2, sensors.noise_wheel))
    i_line, i_enc, i_act = n_law, n_law + 3 * d, n_law + 3 * d + (2 if enc else 0)
    i_est = estimator_slot(sensors, actuator, dt, n_law)
    n_est = 0 if estimator is None else estimator.n_states(dt)

    def wrapped(t, x, v, v_s, q, w):
        q = np.array(q, dtype=float, copy=True)
        k = np.rint(np.asarray(t, dtype=float) / dt).astype(np.int64)
        wr = v_s + v
        meas = [x, v, wr]
        for j, sd in noises:
            if sd:
                meas[j] = meas[j] + sd * normal_deviate(seed, k, j)
        if enc:  # counts of rim travel; speed from the count difference over one sample
            travel = q[..., i_enc + 1] + dt * wr
            count = np.floor(travel / arc)
            meas[2] = (count - q[..., i_enc]) * arc / dt
            q[..., i_enc], q[..., i_enc + 1] = count, travel
        if d:
            line = q[..., i_line : i_line + 3 * d]
            out = [line[..., j].copy() for j in range(3)]  # before the shift
            line[..., :-3] = line[..., 3:].copy()
            line[..., -3], line[..., -2], line[..., -1] = meas
            meas = out
        xm, vm, wm = meas
        if estimator is not None:  # it sees what the law sees
            estimator.update(vm, wm - vm, q[..., i_est : i_est + n_est], dt)
            if level_cell is not None:  # a law that uses the estimate gets it this sample
                level_cell[0] = q[..., i_est].copy()
        u, q_law, w_next, vh = sample(t, xm, vm, wm - vm, q[..., :n_law], w)
        q[..., :n_law] = q_law
        if not actuator.ideal:
            ua = q[..., i_act]
            du = np.clip((u - ua) * decay, -step, step)
            u = ua + du
            q[..., i_act] = u
        if np.ndim(u) == 0:
            u = float(u)
        return u, q, w_next, vh

    return wrapped
