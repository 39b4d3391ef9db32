"""Counter-based normal deviates for the sensors' noise: sample k of channel j is computed
from (seed, k, j) by SplitMix64 (Steele, Lea & Flood 2014) and Box-Muller, so a run is
reproducible from its seed on every engine and lane, needs no generator state, and is the
same whether a run is split or restored. One definition on floats, lanes and compiled
(``register_jitable``): :func:`mjtraction.control.devices.sense_step` and ``wrap_sample``
both draw from it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mjtraction.scalar.jit import cos, log, register_jitable, sqrt

__all__ = ["channel_base", "deviate", "normal_deviate"]

_MASK = (1 << 64) - 1


@register_jitable
def _splitmix64(z):
    """SplitMix64's finaliser on uint64 (scalars, arrays, compiled; Steele, Lea & Flood
    2014). Wraps around: NumPy's overflow warnings are silenced by the callers."""
    z = z + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@register_jitable
def deviate(base, k):
    """The standard normal deviate of counter k (uint64) on the channel ``base`` (uint64,
    :func:`channel_base`): Box-Muller on two SplitMix64 uniforms of the 53-bit kind."""
    a = _splitmix64(base ^ (k * np.uint64(2)))
    b = _splitmix64(base ^ (k * np.uint64(2) + np.uint64(1)))
    u1 = (np.float64(a >> np.uint64(11)) + 0.5) / 2.0**53  # (0, 1)
    u2 = np.float64(b >> np.uint64(11)) / 2.0**53
    return sqrt(-2.0 * log(u1)) * cos(2.0 * math.pi * u2)


def channel_base(seed: int, channel: int) -> np.uint64:
    """The counter generator's key of (seed, channel)."""
    with np.errstate(over="ignore"):
        return (np.uint64(seed & _MASK) * np.uint64(0x100000001B3)) ^ np.uint64(
            channel * 0x9E37 + 1
        )


def normal_deviate(seed: int, k: Any, channel: int) -> Any:
    """A standard normal deviate for sample k (int or int array) of ``channel``: the same
    for the same (seed, k, channel), independent across them (:func:`deviate`)."""
    kk = np.uint64(k) if np.ndim(k) == 0 else np.asarray(k, dtype=np.uint64)
    with np.errstate(over="ignore"):
        out = deviate(channel_base(seed, channel), kk)
    return float(out) if np.ndim(out) == 0 else out
