"""One executor for every study and sweep: a local process pool or a Dask cluster.

It submits work in a bounded window, reruns a job whose worker died or that raised (once by
default), splits a failed batch into its parts first when asked, counts the reruns Dask made on
its own when a worker was lost, and on Ctrl-C or SIGTERM kills its workers and leaves no
process behind (:class:`~co_sim.runs.lifecycle.WorkerPool`).

Example
-------
>>> from co_sim.runs.executor import Executor, Job
>>> with Executor(jobs=1, n_jobs=2) as ex:  # doctest: +SKIP
...     outcomes = list(ex.run([Job("a", pow, (2, 3)), Job("b", pow, (3, 2))]))
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass, field
from typing import NamedTuple

from airjet_ctrl.errors import InputError

from .lifecycle import WorkerPool, bounded, worker_count

__all__ = ["Job", "Outcome", "Executor", "connect", "MAX_CONNECT_TIMEOUT"]

#: the longest wait for a Dask scheduler to answer, s
MAX_CONNECT_TIMEOUT = 600.0


class Job(NamedTuple):
    """One unit of work: ``fn(*args)`` in a worker, named by ``key``."""

    key: Hashable
    fn: Callable
    args: tuple = ()


@dataclass
class Outcome:
    """One execution of a job.

    Attributes
    ----------
    job : Job
        The job that ran.
    value : object
        ``fn``'s result (None when it failed).
    error : BaseException or None
        What it raised, or the worker's death.
    lost : int
        Reruns the Dask scheduler made on its own because a worker holding the job died.
    retried : bool
        The executor put the job (or its parts) back: a later outcome follows for it.
    """

    job: Job
    value: object = None
    error: BaseException | None = None
    lost: int = 0
    retried: bool = False

    @property
    def ok(self) -> bool:
        return self.error is None


def connect(scheduler: str, timeout: float):
    """A Dask client, or an InputError in one line when no scheduler answers within ``timeout`` seconds."""
    if isinstance(timeout, bool) or not (isinstance(timeout, (int, float)) and 0 < timeout <= MAX_CONNECT_TIMEOUT):
        raise InputError(f"--connect-timeout {timeout}: expected seconds in (0, {MAX_CONNECT_TIMEOUT:g}]")
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        why = str(exc).splitlines()[0][:120] if str(exc) else exc.__class__.__name__
        raise InputError(f"--scheduler {scheduler}: no Dask scheduler answered within {timeout:g} s ({why}); check "
                         "the address, raise --connect-timeout, or leave --scheduler out to run on local "
                         "processes") from None


@dataclass
class Executor:
    """A local pool of ``jobs`` processes (default: the cores, at most ``n_jobs``) or the Dask ``scheduler``.

    Parameters
    ----------
    jobs : int, optional
        Local worker processes (checked by :func:`~co_sim.runs.lifecycle.worker_count`).
    n_jobs : int
        How many jobs there are (no more workers than jobs).
    scheduler : str, optional
        A Dask scheduler's address: run there instead.
    connect_timeout : float
        Seconds to wait for the scheduler, in (0, 600].
    window : int, optional
        Jobs queued at a time (default twice the workers).
    """

    jobs: int | None = None
    n_jobs: int = 1
    scheduler: str | None = None
    connect_timeout: float = 10.0
    window: int | None = None
    pool: WorkerPool | None = field(default=None, init=False)
    client: object = field(default=None, init=False)

    def __post_init__(self) -> None:
        if self.scheduler:
            self.client = connect(self.scheduler, self.connect_timeout)
        else:
            self.pool = WorkerPool(worker_count(self.jobs, self.n_jobs))

    @property
    def workers(self) -> int:
        if self.client is not None:
            return max(1, sum(self.client.nthreads().values()))
        return self.pool.workers

    @property
    def where(self) -> str:
        return f"dask {self.scheduler}" if self.scheduler else "local pool"

    def _submit(self, fn, args):
        if self.client is not None:
            return self.client.submit(fn, *args, pure=False)
        return self.pool.submit(fn, *args)

    def _wait_any(self, futures):
        if self.client is not None:
            from dask.distributed import wait as dask_wait

            return dask_wait(futures, return_when="FIRST_COMPLETED").done
        from concurrent.futures import FIRST_COMPLETED, wait

        return wait(futures, return_when=FIRST_COMPLETED)[0]

    def run(self, jobs: list[Job], *, retries: int = 1,
            split: Callable[[Job], list[Job]] | None = None) -> Iterator[Outcome]:
        """Yield an :class:`Outcome` for every execution, as work finishes.

        A job that fails is first split (``split(job)``: its parts, each run alone, when there are
        more than one), else run again up to ``retries`` times; its last failure is yielded with
        ``retried`` False.  A local worker's death replaces the pool for the jobs left.
        """
        tries: dict[Hashable, int] = {}
        queue = [(job, job.fn, job.args) for job in jobs]  # read live: a failed job comes back
        for job, fut in bounded(queue, self._submit, self.window or 2 * self.workers, self._wait_any):
            tries[job.key] = tries.get(job.key, 0) + 1
            lost = self._lost(fut) if self.client is not None else 0
            try:
                yield Outcome(job, fut.result(), lost=lost)
                continue
            except Exception as exc:  # a crashed job or a lost worker
                error = exc
            if self.pool is not None and self.pool.broken:  # a worker died (a signal, the OOM killer)
                self.pool.close(kill=True)
                self.pool = WorkerPool(self.pool.workers)  # a fresh pool for this job and the rest
            parts = split(job) if split is not None else []
            if len(parts) > 1:  # one bad part must not sink the others: each alone, its tries counted on
                for p in parts:
                    tries[p.key] = max(tries.get(p.key, 0), tries[job.key])
                queue[:0] = [(p, p.fn, p.args) for p in parts]
                yield Outcome(job, error=error, lost=lost, retried=True)
            elif tries[job.key] <= retries:
                queue.insert(0, (job, job.fn, job.args))
                yield Outcome(job, error=error, lost=lost, retried=True)
            else:
                yield Outcome(job, error=error, lost=lost)

    def _lost(self, fut) -> int:
        """How many times the Dask scheduler reran a finished task because the worker holding it died."""
        def suspicious(dask_scheduler, key):
            ts = dask_scheduler.tasks.get(key)
            return int(getattr(ts, "suspicious", 0) or 0) if ts is not None else 0

        try:
            return int(self.client.run_on_scheduler(suspicious, key=fut.key))
        except Exception:  # a scheduler that refuses to run functions: its reruns are not seen
            return 0

    def close(self, kill: bool = False) -> None:
        """Stop the workers (``kill``: at once, the queued work dropped) and release the client."""
        if self.pool is not None:
            self.pool.close(kill=kill)
            self.pool = None
        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close(timeout=2)
            self.client = None

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, kind, exc, tb) -> bool:
        self.close(kill=kind is not None)
        return False
