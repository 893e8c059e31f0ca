"""The one executor of studies and sweeps (co_sim.runs.executor): results, retries, splits, dead workers."""

from __future__ import annotations

import os
import signal

import pytest

from airjet_ctrl.errors import InputError
from co_sim.runs.executor import Executor, Job, connect


def _square(x: int) -> int:
    return x * x


def _fails_on(x: int, bad: int) -> int:
    if x == bad:
        raise ValueError(f"bad {x}")
    return x


def _sum_all(xs: tuple, bad: int) -> int:
    if bad in xs:
        raise ValueError(f"bad in {xs}")
    return sum(xs)


def _dies(x: int) -> int:
    os.kill(os.getpid(), signal.SIGKILL)
    return x  # never reached


def test_every_job_gives_its_result_under_its_key():
    with Executor(jobs=2, n_jobs=5) as ex:
        got = {o.job.key: o.value for o in ex.run([Job(k, _square, (k,)) for k in range(5)])}
    assert got == {k: k * k for k in range(5)}


def test_a_failing_job_runs_twice_then_reports_its_error():
    with Executor(jobs=1, n_jobs=3) as ex:
        outcomes = list(ex.run([Job(k, _fails_on, (k, 1)) for k in range(3)], retries=1))
    bad = [o for o in outcomes if o.job.key == 1]
    assert [o.retried for o in bad] == [True, False]
    assert isinstance(bad[-1].error, ValueError) and not bad[-1].ok
    assert {o.job.key: o.value for o in outcomes if o.ok} == {0: 0, 2: 2}


def test_a_failed_batch_is_split_and_the_bad_part_alone_fails():
    """A batch of (1, 2, 3) with 2 bad: split into (1,), (2,), (3,); the split counts as the batch's try."""
    def split(job):
        return [Job((i,), _sum_all, ((i,), 2)) for i in job.key]

    with Executor(jobs=1, n_jobs=1) as ex:
        outcomes = list(ex.run([Job((1, 2, 3), _sum_all, ((1, 2, 3), 2))], retries=1, split=split))
    final = {o.job.key: (o.value, type(o.error).__name__ if o.error else None) for o in outcomes if not o.retried}
    assert final == {(1,): (1, None), (3,): (3, None), (2,): (None, "ValueError")}
    assert sum(o.job.key == (2,) for o in outcomes) == 1  # the part starts with the batch's try: no third run


def test_a_dead_worker_is_replaced_and_the_rest_still_run():
    """One job at a time (window 1): the jobs queued beside a dying one would fail with it and be retried."""
    with Executor(jobs=1, n_jobs=3, window=1) as ex:
        outcomes = list(ex.run([Job("dies", _dies, (0,)), Job("a", _square, (3,)), Job("b", _square, (4,))],
                               retries=1))
    final = {o.job.key: o for o in outcomes if not o.retried}
    assert final["a"].value == 9 and final["b"].value == 16
    assert final["dies"].error is not None and sum(o.job.key == "dies" for o in outcomes) == 2


@pytest.mark.parametrize("timeout", [0, -1, 601, float("nan"), True])
def test_the_connect_timeout_is_checked_before_any_connection(timeout):
    with pytest.raises(InputError, match="--connect-timeout"):
        connect("tcp://127.0.0.1:1", timeout)


def test_bad_jobs_are_refused():
    with pytest.raises(InputError, match="--jobs 0: expected a positive number of processes"):
        Executor(jobs=0, n_jobs=2)
