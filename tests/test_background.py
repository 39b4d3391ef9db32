"""The reproduction's background videos: their workers' priority and environment, and the
studies running the videos' cases first so that the videos can start at once."""

import os

import pytest

from mjtraction.paper import study
from mjtraction.studies import pools


@pytest.mark.skipif(not hasattr(os, "nice"), reason="os.nice is POSIX")
def test_background_lowers_priority_and_keeps_a_users_environment(monkeypatch):
    monkeypatch.setenv("MJT_TEST_KEEP", "mine")
    monkeypatch.delenv("MJT_TEST_SET", raising=False)
    pool = pools.new_pool(1, "spawn")
    try:
        base = os.nice(0)
        env = {"MJT_TEST_KEEP": "theirs", "MJT_TEST_SET": "0"}
        kept, seconds = pool.submit(
            pools.background, os.getenv, "MJT_TEST_KEEP", nice=3, env=env
        ).result()
        assert kept == "mine" and seconds >= 0.0  # a user's own value wins
        assert pool.submit(pools.background, os.getenv, "MJT_TEST_SET", env=env).result()[0] == "0"
        # os.nice(0) returns the niceness: the worker's went up by 3 on top of ours
        assert pool.submit(pools.background, os.nice, 0, nice=3).result()[0] >= base + 3
    finally:
        pool.shutdown()


class _Stop(Exception):
    pass


def _fake_studies(monkeypatch, first):
    order, seen = [], []

    def fake_run(case, engine):
        order.append(case)
        return (case, engine)

    def after(runs):
        seen.append((list(runs), len(order)))
        raise _Stop  # the rest of the studies is not what this test is about

    monkeypatch.setattr(study, "_run", fake_run)
    with pytest.raises(_Stop):
        study.run_studies(
            study.Settings(quick=True), progress=False, after_cases=after, first=first
        )
    return order, seen


def test_the_videos_cases_run_first_and_start_the_videos_at_once(monkeypatch):
    cases = study.paper_cases()
    keys = [pc.key for pc in cases]
    first = (keys[-1], keys[2])  # not in the paper's order, and not its first cases
    order, seen = _fake_studies(monkeypatch, first)
    engines = study.Settings(quick=True).engines
    ((runs, ran),) = seen
    assert sorted(runs) == sorted(first)
    assert ran == len(first) * len(engines)  # called before any other case ran
    wanted = [pc.case for pc in cases if pc.key in first]
    assert order == [c for c in wanted for _ in engines]


def test_without_first_every_case_runs_before_the_call(monkeypatch):
    order, seen = _fake_studies(monkeypatch, ())
    ((runs, ran),) = seen
    assert runs == [pc.key for pc in study.paper_cases()]  # the paper's order
    assert ran == len(order) == len(runs) * len(study.Settings(quick=True).engines)
