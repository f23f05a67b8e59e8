"""The time a run has left, from the cost per simulated second of each kind of scenario."""

from __future__ import annotations

import random

import pytest

from gbtest.session.eta import DEFAULT_S_PER_SIM_S, Estimate, Job

ACAUSAL, CAUSAL = "acausal/none", "causal/virtual"


def test_before_anything_finished_the_defaults_of_each_model_count() -> None:
    est = Estimate([Job(ACAUSAL, 10.0), Job(CAUSAL, 20.0)], workers=1)
    expected = 10.0 * DEFAULT_S_PER_SIM_S["acausal"] + 20.0 * DEFAULT_S_PER_SIM_S["causal"]
    assert est.left_s() == pytest.approx(expected)


def test_each_kind_has_its_own_cost_and_a_workers_first_run_counts_until_it_has_another() -> None:
    jobs = [Job(ACAUSAL, 10.0)] * 3 + [Job(CAUSAL, 10.0)] * 10
    est = Estimate(jobs, workers=1)
    est.finished(0, 60.0, "w1")  # 50 s of it compiling the kernels
    assert est.rate(ACAUSAL) == pytest.approx(6.0)  # all it knows so far
    est.finished(1, 10.0, "w1")
    assert est.rate(ACAUSAL) == pytest.approx(1.0)  # warm: the compilation no longer counts
    est.finished(3, 0.5, "w1")
    assert est.rate(CAUSAL) == pytest.approx(0.05)
    # one acausal (10 s) and nine causal (0.5 s each) left: 14.5 s; counting scenarios at
    # the pace so far would say 9.3 times as much (70.5 s over 3 done, times 10 left)
    assert est.left_s() == pytest.approx(14.5)
    assert 70.5 / 3 * 10 / est.left_s() == pytest.approx(16.2, rel=0.01)


def test_a_running_scenario_counts_only_what_it_still_has_to_simulate() -> None:
    est = Estimate([Job(ACAUSAL, 10.0)], workers=1)
    est.progressed(0, 7.5)
    assert est.left_s() == pytest.approx(2.5)
    est.finished(0, 10.0, "w1")
    assert est.left_s() is None
    est.progressed(0, 9.0)  # a late tick of a finished one changes nothing
    assert est.left_s() is None


def test_workers_share_the_work_but_not_a_single_long_scenario() -> None:
    est = Estimate([Job(ACAUSAL, 10.0), Job(ACAUSAL, 10.0)], workers=2)
    assert est.left_s() == pytest.approx(10.0)  # side by side
    est = Estimate([Job(ACAUSAL, 30.0), Job(CAUSAL, 10.0)], workers=2)
    assert est.left_s() == pytest.approx(30.0)  # the long one alone sets the end


def test_a_run_that_broke_off_teaches_nothing() -> None:
    est = Estimate([Job(ACAUSAL, 10.0), Job(ACAUSAL, 10.0)], workers=1)
    est.finished(0, None, "w1")
    assert est.rate(ACAUSAL) == DEFAULT_S_PER_SIM_S["acausal"]
    assert est.left_s() == pytest.approx(10.0)


def test_the_kept_sums_say_what_every_scenario_left_would() -> None:
    """The per-kind counts of waiting durations give the time left that summing over every
    scenario gives (the estimate of 10,000 variants must not cost 10,000 steps a result)."""
    rng = random.Random(7)
    kinds = (ACAUSAL, CAUSAL, "drivetrain/none")
    jobs = [Job(rng.choice(kinds), rng.choice((0.2, 3.0, 6.0, 14.0))) for _ in range(300)]
    est = Estimate(jobs, workers=2)
    ended: set[int] = set()
    reached: dict[int, float] = {}
    for step in range(400):
        i = rng.randrange(len(jobs))
        if rng.random() < 0.5 and i not in ended:
            reached[i] = rng.uniform(0.0, jobs[i].duration_s)
            est.progressed(i, reached[i])
        elif i not in ended:
            ended.add(i)
            reached.pop(i, None)
            est.finished(i, rng.uniform(0.01, 20.0) if step % 9 else None, f"w{step % 3}")
        each = [est.rate(j.kind) * max(j.duration_s - reached.get(k, 0.0), 0.0)
                for k, j in enumerate(jobs) if k not in ended]  # fmt: skip
        expected = max(sum(each) / min(2, len(each)), max(each)) if each else None
        assert est.left_s() == pytest.approx(expected), step
