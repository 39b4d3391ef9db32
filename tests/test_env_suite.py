"""The task suite (mjtraction.env: Tracking-v0, Launch-v0, Braking-v0): the checker, seeding
and reset options, the scaled observation, rewards, termination and truncation, the native
vector env's autoreset. A few env steps each."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="the optional extra mjtraction[rl]")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from mjtraction.engines.cart import Cart  # noqa: E402
from mjtraction.env import (  # noqa: E402
    SUITE,
    TASKS,
    Randomisation,
    Task,
    TractionTaskEnv,
    TractionVectorEnv,
)
from mjtraction.env.cart import default_case  # noqa: E402
from mjtraction.env.tasks import G  # noqa: E402
from mjtraction.friction.surfaces import SURFACES  # noqa: E402


def _short(name: str = "tracking", duration: float = 0.1, **kw) -> Task:
    """The named task cut to ``duration`` [s] (5 env steps of 20 ms by default)."""
    return Task(**{**TASKS[name].__dict__, "duration": duration, **kw})


def _rollout(env, seed, actions):
    obs0, _ = env.reset(seed=seed)
    total = 0.0
    for a in actions:
        _, r, term, trunc, _ = env.step(np.array([a]))
        total += r
        if term or trunc:
            break
    return obs0, total


@pytest.mark.parametrize("observation", ["full", "vehicle"])
@pytest.mark.parametrize("env_id", list(SUITE))
def test_checker_passes_with_no_warning(env_id, observation):
    env = gymnasium.make(env_id, observation=observation)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.low[0] == -1.0 and env.action_space.high[0] == 1.0
    assert np.all(np.isfinite(env.observation_space.low))
    assert env.observation_space.shape == ((8,) if observation == "full" else (5,))


def test_same_seed_same_episode_and_different_seeds_differ():
    env = TractionTaskEnv("tracking")
    actions = [0.1, -0.05, 0.2, 0.0, 0.3]
    a = _rollout(env, 7, actions)
    b = _rollout(TractionTaskEnv("tracking"), 7, actions)  # another instance: same draw
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]  # bit-identical returns
    c = _rollout(env, 8, actions)
    assert not np.array_equal(a[0], c[0])  # another target: another goal and error
    assert a[1] != c[1]


def test_options_fix_the_draw_and_the_observation_follows():
    env = TractionTaskEnv("tracking")
    obs, info = env.reset(seed=0, options={"target": 2.0})
    assert info["draw"].target == 2.0
    # at rest at x = 0: error (0 − 2)/L with L = max(|x_r|, 1) = 2; goal x_r / 5 m (the
    # largest target drawn); speeds 0; time 0
    np.testing.assert_array_equal(obs, [-1.0, 0, 0, 0, 0, 0, 0.4, 0])
    # one option changes that quantity alone: the other draws are the seed's
    _, info2 = env.reset(seed=0, options={"noise": 0.0, "mass": 2.0})
    assert env.cart.mass == pytest.approx(2.0, rel=1e-12)  # MuJoCo's, from its mass matrix
    _, info3 = env.reset(seed=0)
    assert info2["draw"].target == info3["draw"].target
    assert env.cart.mass == pytest.approx(1.0, rel=1e-12)


def test_braking_starts_rolling_at_v0_without_slip():
    env = TractionTaskEnv("braking")
    obs, _ = env.reset(seed=0, options={"v0": 12.0, "surface": "wet-asphalt"})
    d = dict(zip(env.names, obs, strict=True))
    # V = v0 for braking: v/V and rω/V are 1 to rounding (ω = v0/r, then r·ω)
    assert d["v"] == 1.0 and d["wheel_speed"] == pytest.approx(1.0, rel=1e-15)
    assert abs(d["v_s"]) < 1e-15 and abs(d["slip_ratio"]) < 1e-15
    assert d["goal"] == pytest.approx(SURFACES["wet-asphalt"].mu_peak, rel=1e-12)
    assert d["error"] == pytest.approx(SURFACES["wet-asphalt"].slip_peak, abs=1e-15)


@pytest.mark.parametrize(
    "options, match",
    [
        ({"speed": 1.0}, r"unknown.*target, v0, surface, mass, noise"),
        ({"surface": "moon"}, r"options\['surface'\] must be 'paper' or one of"),
        ({"mass": 0.0}, r"options\['mass'\] must be finite and in \(0, 10\]"),
        ({"mass": 11.0}, r"options\['mass'\]"),
        ({"v0": -1.0}, r"options\['v0'\] must be finite and >= 0"),
        ({"target": float("nan")}, r"options\['target'\]"),
        ({"noise": "loud"}, r"options\['noise'\] must be a number"),
    ],
)
def test_bad_reset_options_are_refused(options, match):
    with pytest.raises(ValueError, match=match):
        TractionTaskEnv("tracking").reset(seed=0, options=options)


def test_bad_arguments():
    with pytest.raises(ValueError, match="task must be one of tracking, launch, braking"):
        TractionTaskEnv("parking")
    with pytest.raises(ValueError, match="observation must be one of full, vehicle"):
        TractionTaskEnv("tracking", observation="lidar")
    with pytest.raises(ValueError, match="frame_skip"):
        TractionTaskEnv("tracking", frame_skip=0)
    with pytest.raises(ValueError, match="v0 must be finite with 0 <= low"):
        Randomisation(v0=(-1.0, 2.0))
    with pytest.raises(ValueError, match="target must be finite with"):
        Randomisation(target=(3.0, 1.0))
    with pytest.raises(ValueError, match="mass must be > 0"):
        Randomisation(mass=(0.0, 1.0))
    with pytest.raises(ValueError, match="surfaces must be a non-empty tuple"):
        Randomisation(surfaces="snow")
    with pytest.raises(ValueError, match="surface must be 'paper' or one of"):
        Randomisation(surfaces=("tarmac",))
    with pytest.raises(ValueError, match="braking needs an initial speed"):
        Task("braking", None, 3.0, Randomisation())
    with pytest.raises(RuntimeError, match="reset"):
        TractionTaskEnv("tracking").step([0.0])
    env = TractionTaskEnv("tracking")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="one finite number"):
        env.step([0.1, 0.2])


def test_truncation_at_the_episode_duration_and_a_resting_cart_costs_one():
    # 0.1 s of 20 ms steps: truncated at the 5th step, not before. A cart held at rest
    # 1 L from its target pays the capped-free cost e² = 1 throughout: the return is
    # −Σ dt/T · 1 = −1 (to the sum's rounding)
    env = TractionTaskEnv(_short())
    env.reset(seed=0)
    total, flags = 0.0, []
    for _ in range(5):
        _, r, term, trunc, _ = env.step([0.0])
        total += r
        flags.append((term, trunc))
    assert flags == [(False, False)] * 4 + [(False, True)]
    assert total == pytest.approx(-1.0, rel=1e-12)


def test_spinning_out_terminates_and_pays_for_the_time_left():
    # Full torque (10·g·μmax) spins the wheel: r·ω passes 5·V within the episode; the
    # termination charges the worst cost rate for the rest, so ending early never beats
    # standing still (whose return is −1, the test above)
    env = TractionTaskEnv(_short(duration=2.0))
    env.reset(seed=0)
    total = 0.0
    for k in range(1, 101):  # noqa: B007  (the count is the result)
        obs, r, term, trunc, info = env.step([1.0])
        total += r
        if term or trunc:
            break
    assert term and info["out_of_bounds"] == ["wheel_speed"]
    assert k < 100
    assert r <= -env.task.worst_rate() * (1 - k / 100)
    assert total < -1.0
    assert obs in env.observation_space


def test_braking_cannot_beat_the_ideal_stop_and_terminates_stopped():
    # The traction is at most g·μ_peak, so the stop is at least v0²/(2 g μ_peak): the return
    # −x_stop/x_ideal is at most −1 (semi-implicit Euler undercounts the distance by about
    # v0·dt/2 = 2e-3 m of 3.6 m: 1e-3 of slack)
    env = TractionTaskEnv("braking")
    env.reset(seed=0, options={"v0": 9.0, "surface": "dry-asphalt"})
    total = 0.0
    for _ in range(200):
        _, r, term, trunc, info = env.step([-0.3])
        total += r
        if term or trunc:
            break
    assert term and info["stopped"]
    assert -2.0 < total < -1.0 + 1e-3
    x_ideal = 9.0**2 / (2 * G * SURFACES["dry-asphalt"].mu_peak)
    assert info["x"] >= x_ideal * (1 - 1e-3)


def test_launch_rewards_distance_as_a_fraction_of_the_ideal():
    # Half of the peak on snow (a = 1/6 of 3·g·μ_peak) drives without spinning past the
    # peak: the reward per step is the distance gained over ½ g μ_peak T², positive and
    # below the ideal's share
    env = TractionTaskEnv("launch")
    env.reset(seed=0, options={"surface": "snow"})
    total = 0.0
    for _ in range(5):
        _, r, term, trunc, info = env.step([1 / 6])
        assert not (term or trunc)
        total += r
    x_ideal = 0.5 * G * SURFACES["snow"].mu_peak * 5.0**2
    assert total == pytest.approx(info["x"] / x_ideal, rel=1e-12)
    assert 0.0 < total < (5 * 0.02 / 5.0) ** 2  # under the ideal's (t/T)² after 0.1 s


def test_vehicle_noise_touches_the_sensed_terms_only():
    env = TractionTaskEnv("tracking", observation="vehicle")
    clean, _ = env.reset(seed=3, options={"noise": 0.0})
    noisy, _ = env.reset(seed=3, options={"noise": 0.1})
    sensed = [env.names.index(n) for n in ("error", "wheel_speed", "accel")]
    others = [env.names.index(n) for n in ("a_prev", "time")]
    assert np.all(noisy[sensed] != clean[sensed])
    np.testing.assert_array_equal(noisy[others], clean[others])


def test_cart_step_of_n_is_n_steps_bit_for_bit():
    a, b = Cart(default_case()), Cart(default_case())
    o = a.step(3.0, 7)
    for _ in range(7):
        p = b.step(3.0)
    assert o == p
    with pytest.raises(ValueError, match="n must be an integer >= 1"):
        a.step(1.0, 0)


def test_make_vec_gives_the_native_vector_env_with_next_step_autoreset():
    envs = gymnasium.make_vec("mjtraction/Tracking-v0", num_envs=3, task=_short(duration=0.04))
    assert isinstance(envs.unwrapped, TractionVectorEnv)
    obs, _ = envs.reset(seed=5)
    for i in range(3):  # lane i is seeded with 5 + i
        ref, _ = TractionTaskEnv(_short(duration=0.04)).reset(seed=5 + i)
        np.testing.assert_array_equal(obs[i], ref)
    act = np.array([[0.1], [0.0], [-0.1]])
    _, r1, te1, tr1, _ = envs.step(act)
    _, r2, te2, tr2, _ = envs.step(act)
    assert not (te1 | tr1).any() and tr2.all() and not te2.any()  # 2 steps of 20 ms
    assert np.all(r1 < 0) and np.all(r2 < 0)  # away from the target: a cost each step
    obs3, r3, te3, tr3, _ = envs.step(act)  # the autoreset step
    assert not (te3 | tr3).any() and np.all(r3 == 0.0)
    assert np.all(obs3[:, -1] == 0.0)  # the time term of a fresh episode
    with pytest.raises(ValueError, match=r"shape \(3, 1\)"):
        envs.step(np.zeros(3))
    envs.close()


def test_returns_are_fractions_whatever_the_draw():
    # Standing still on any target (|x_r| >= 1 m, the error scale's floor) costs the same −1:
    # comparable across episodes
    env = TractionTaskEnv(_short(randomisation=Randomisation(target=(1.0, 50.0))))
    totals = [_rollout(env, s, [0.0] * 5)[1] for s in range(3)]
    assert len({round(t, 9) for t in totals}) == 1 and math.isclose(totals[0], -1.0)
