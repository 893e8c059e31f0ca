"""What the long commands (sweep, table1, compare, train, simulate) share: stopping, workers, outputs.

- :func:`graceful_stop`: SIGINT and SIGTERM raise :class:`Interrupted` in the main thread
  (once; later signals are ignored while the command cleans up); the command adds what it
  kept and how to go on, and ``airjet`` prints that one line and exits with 128 + the
  signal number (130 for SIGINT, 143 for SIGTERM).
- :class:`WorkerPool`: a process pool of at most min(work items, cores) workers that takes
  work in a bounded window (never every future at once), whose workers ignore SIGINT, die
  with their parent (``PR_SET_PDEATHSIG``), and are killed and reaped when the pool closes
  on an error or a signal.
- :func:`check_out` and :class:`OutputFolder`: ``--out`` checked before any computing (not
  a file, not under a file, name lengths, writable: a real probe, since root ignores modes);
  a run writes into a hidden staging folder inside ``--out`` (unique per process), and only
  a complete run moves its files into place, with signals blocked, after deleting the
  files the previous completed run listed in its marker ``.airjet-complete``; the marker is
  written last.  A failed or interrupted run removes its staging folder and leaves the
  earlier files as they were; what a SIGKILLed run left (its staging folder, a temporary
  file) is removed by the next run in that folder.  One process at a time writes to a
  folder (``flock``).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import json
import os
import re
import secrets
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path

from airjet_ctrl import scratch
from airjet_ctrl.errors import InputError

from .stops import Interrupted, send_again, swallowed_here

__all__ = ["Interrupted", "OutputError", "OutputFolder", "WorkerPool", "available_cores", "check_out",
           "graceful_stop", "list_in_marker", "unique_temp", "worker_count", "MARKER"]

MARKER = ".airjet-complete"
STAGE_PREFIX = ".airjet-tmp-"
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


# -- signals ---------------------------------------------------------------------------------------
@contextlib.contextmanager
def graceful_stop() -> Iterator[None]:
    """SIGINT / SIGTERM raise :class:`Interrupted` (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handler(signum, frame):
        if fired:  # cleaning up after the first one: do not interrupt the cleaning
            return
        if swallowed_here(frame):  # raised here, it would be printed and dropped: once this callback is over
            send_again(signum)
            return
        fired.append(signum)
        if _HELD["depth"]:  # inside signals_held(): raised when the held block ends
            _HELD["pending"] = signum
            return
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in _STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


#: signals_held()'s nesting depth and the stop signal that arrived meanwhile (main thread only)
_HELD = {"depth": 0, "pending": None}


@contextlib.contextmanager
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back (raised as :class:`Interrupted` when the block ends): for steps that must not
    be cut apart.

    The handler of :func:`graceful_stop` notes a signal that arrives inside the block instead of raising it.
    (Masking the signals with ``pthread_sigmask`` is not enough: a process-directed signal goes to any thread
    that does not mask it, a progress bar's or a BLAS pool's, and CPython runs its handler in the main thread
    all the same.)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _HELD["depth"] += 1
    try:
        yield
    finally:
        _HELD["depth"] -= 1
        pending = _HELD["pending"] if _HELD["depth"] == 0 else None
        if pending is not None:
            _HELD["pending"] = None
            raise Interrupted(pending)


# -- workers ---------------------------------------------------------------------------------------
def available_cores() -> int:
    """The cores this process may run on (the affinity mask, as in a container), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def worker_count(jobs: int | None, n_items: int, option: str = "--jobs") -> int:
    """Workers for ``n_items`` pieces of work: min(jobs or cores, cores, n_items), at least 1.

    ``--jobs`` above the cores is capped with a note on stderr, not refused: the results do
    not depend on the number of processes (each run has its own seeds), so a script written
    on a large machine still runs on a small one; processes beyond the cores only add
    memory and switching.
    """
    cores = available_cores()
    if jobs is not None and jobs < 1:
        raise InputError(f"{option} {jobs}: expected a positive number of processes")
    if jobs is not None and jobs > cores:
        print(f"airjet: note: {option} {jobs} is more than the {cores} core(s) here; using {min(cores, n_items)}",
              file=sys.stderr)
    return max(1, min(jobs or cores, cores, n_items))


def _worker_init(parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent decides
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:  # die with the parent, even a SIGKILLed one
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:  # the parent died before prctl
        os._exit(1)


class WorkerPool:
    """A process pool that takes work in a bounded window and kills its workers when it closes early."""

    def __init__(self, workers: int):
        self.workers = workers
        scratch.root()  # made before the workers start: theirs nest in it, and go with it
        self.executor = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(os.getpid(),))
        self._ok = False
        self._pids: set[int] = set()  # every worker this pool started (a broken pool forgets its processes)

    def submit(self, fn: Callable, *args):
        future = self.executor.submit(fn, *args)
        self._pids.update(getattr(self.executor, "_processes", None) or {})
        return future

    @property
    def broken(self) -> bool:
        """A worker process died (killed by a signal, out of memory): this pool takes no more work."""
        return bool(getattr(self.executor, "_broken", False))

    def run(self, tasks: Iterable, submit: Callable | None = None, window: int | None = None) -> Iterator:
        """Yield ``(key, future)`` as work finishes; ``tasks`` yields ``(key, fn, args)``.

        At most ``window`` (default 2 x workers) futures exist at any time.
        """
        yield from bounded(tasks, submit or (lambda fn, args: self.submit(fn, *args)),
                           window or 2 * self.workers, _wait_any)

    def close(self, kill: bool) -> None:
        """Stop the workers (``kill``: at once) and remove the folders they made (:mod:`airjet_ctrl.scratch`)."""
        procs = list((getattr(self.executor, "_processes", None) or {}).values())
        if kill:
            for p in procs:
                with contextlib.suppress(Exception):
                    p.kill()
            self.executor.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(2.0)  # reap: no zombie left behind
        else:
            self.executor.shutdown(wait=True)
        scratch.remove_roots_of(self._pids | {p.pid for p in procs if p.pid is not None})

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, tb):
        self.close(kill=kind is not None)
        return False


def _wait_any(futures):
    done, _ = wait(futures, return_when=FIRST_COMPLETED)
    return done


def bounded(tasks: Iterable, submit: Callable, window: int, wait_any: Callable) -> Iterator:
    """The bounded-window loop behind :meth:`WorkerPool.run` (also for Dask futures).

    ``tasks`` yields ``(key, fn, args)``; a ``list`` is read live (``pop(0)``), so the caller
    may put work back (a retry) while the loop runs.
    """
    live = isinstance(tasks, list)
    it = None if live else iter(tasks)
    pending: dict = {}
    exhausted = False
    while True:
        while len(pending) < window:
            if live:
                if not tasks:
                    break
                key, fn, args = tasks.pop(0)
            else:
                if exhausted:
                    break
                try:
                    key, fn, args = next(it)
                except StopIteration:
                    exhausted = True
                    break
            pending[submit(fn, args)] = key
        if not pending:
            return
        for fut in wait_any(list(pending)):
            yield pending.pop(fut), fut


# -- outputs ---------------------------------------------------------------------------------------
class OutputError(InputError):
    """``--out`` cannot hold the outputs (not a folder, too long, read-only, full)."""


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def check_out(path: Path, option: str = "--out") -> Path:
    """Refuse an output folder that cannot be one, before any computing; returns the path."""
    text = str(path)
    if not text or "\0" in text:
        raise OutputError(f"{option} {text!r}: expected a folder name")
    absolute = Path(os.path.abspath(path))
    if len(os.fsencode(str(absolute))) >= 4096:
        raise OutputError(f"{option} {text[:40]}...: the path is {len(os.fsencode(str(absolute)))} bytes long; "
                          "the limit is 4095")
    existing = next(a for a in (absolute, *absolute.parents) if os.path.lexists(a))
    limit = _name_max(existing if existing.is_dir() else existing.parent)
    for part in absolute.parts:
        if len(os.fsencode(part)) > limit:
            raise OutputError(f"{option} {text[:40]}...: the name {part[:20]}... is {len(os.fsencode(part))} bytes "
                              f"long; the limit is {limit}")
    if existing == absolute and not absolute.is_dir():
        raise OutputError(f"{option} {text}: exists and is not a folder; choose a folder")
    if not existing.is_dir():
        raise OutputError(f"{option} {text}: {existing} is a file, not a folder")
    try:  # a real probe: as root, modes do not stop writes, but a read-only mount does
        os.rmdir(tempfile.mkdtemp(prefix=".airjet-probe-", dir=existing))
    except OSError as exc:
        raise OutputError(f"{option} {text}: cannot write in {existing} ({exc.strerror})") from None
    free = _free_bytes(existing)
    if free is not None and free < MIN_FREE_BYTES:  # a full disk, before minutes of computing
        raise OutputError(f"{option} {text}: No space left on device: the disk of {existing} has {free} bytes "
                          f"free; AirJet needs at least {MIN_FREE_BYTES} free before it computes (free some, or "
                          "choose another folder)")
    return path


#: the least free space --out's disk must have before a command computes, bytes: a full disk is refused at once,
#: not after minutes of work (a disk that fills while the outputs are written is refused then, the earlier ones kept)
MIN_FREE_BYTES = 64 * 1024


def _free_bytes(folder: Path) -> int | None:
    """The bytes this process may still write on ``folder``'s disk (None where the system does not say)."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize if os.geteuid() != 0 else st.f_bfree * st.f_frsize


def unique_temp(path: Path) -> Path:
    """A temporary name beside ``path``, unique to this process and call."""
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp{path.suffix}")


#: the names this module makes: staging folders (tempfile.mkdtemp) and unique_temp's files
_STAGE_NAME = re.compile(r"^" + re.escape(STAGE_PREFIX) + r"(\d+)-[a-z0-9_]{8}$")
_TEMP_NAME = re.compile(r"^\..+\.(\d+)-[0-9a-f]{8}\.tmp(\.[A-Za-z0-9]+)?$")


def list_in_marker(folder: Path, names: list[str]) -> bool:
    """Add files made later in a run's folder (``airjet animate``'s) to its completion marker, so that the
    next run there with ``--force`` replaces them with the rest.  False (nothing changed) when the folder
    has no marker or another airjet process holds it."""
    folder = Path(folder)
    marker = folder / MARKER
    if not marker.is_file():
        return False
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        try:
            data = json.loads(marker.read_text())
            files = list(data.get("files", []))
        except (OSError, ValueError, AttributeError):
            return False
        data["files"] = files + [n for n in names if n not in files and "/" not in n]
        tmp = unique_temp(marker)
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        os.replace(tmp, marker)
        return True
    finally:
        os.close(fd)


_WRITE_ERRNOS = {errno.ENOSPC, errno.EFBIG, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EIO}


class OutputFolder:
    """Stage a run's files in a hidden folder inside ``out``; :meth:`commit` moves them into place.

    Use as a context manager; ``stage`` is where the run writes.  Leaving the block without
    :meth:`commit` (an error, a signal) removes the staging folder: ``out`` keeps the files
    of the previous run, untouched.  A write error (full disk, file too large, read-only)
    becomes :class:`OutputError`.
    """

    def __init__(self, out: Path, command: str):
        self.out, self.command = Path(out), command
        self.stage: Path | None = None
        self._lock_fd: int | None = None
        self.committed = False

    def __enter__(self) -> OutputFolder:
        check_out(self.out)
        try:
            self.out.mkdir(parents=True, exist_ok=True)
            self._lock_fd = os.open(self.out, os.O_RDONLY | os.O_DIRECTORY)
            try:
                fcntl.flock(self._lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(self._lock_fd)
                self._lock_fd = None
                raise OutputError(f"--out {self.out}: another airjet process is writing to this folder; wait for "
                                  "it or choose another folder") from None
            self._sweep_leftovers()
            self.stage = Path(tempfile.mkdtemp(prefix=f"{STAGE_PREFIX}{os.getpid()}-", dir=self.out))
        except OSError as exc:
            self._unlock()
            raise OutputError(f"--out {self.out}: cannot write ({exc.strerror})") from None
        return self

    def _sweep_leftovers(self) -> None:
        """Remove what killed runs left in ``out``: staging folders and temporary files of dead processes.

        Only a process that SIGKILL (or a power cut) stopped leaves them; the lock is held, so no
        other airjet process is writing here, and a name whose process still lives is kept.  Only
        the exact names this module makes are touched (:func:`unique_temp`'s and the staging
        folders'); the processes are those of this machine (a folder shared by several hosts is
        not a supported ``--out``).
        """
        for entry in self.out.iterdir():
            match = _STAGE_NAME.match(entry.name) or _TEMP_NAME.match(entry.name)
            if match is None or scratch.alive(int(match.group(1))):  # not ours, or its process lives
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                with contextlib.suppress(OSError):
                    entry.unlink()

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def _previous_files(self) -> list[str]:
        try:
            return [str(f) for f in json.loads((self.out / MARKER).read_text()).get("files", [])]
        except (OSError, ValueError, AttributeError):
            return []

    def commit(self) -> None:
        """Move the staged files into ``out`` (signals held), then write the completion marker."""
        assert self.stage is not None
        with signals_held():
            new = sorted(p.name for p in self.stage.iterdir())
            previous = self._previous_files()  # read before the marker goes
            with contextlib.suppress(FileNotFoundError):
                (self.out / MARKER).unlink()
            trash = self.stage / ".previous"
            trash.mkdir()
            for name in set(previous) | set(new):  # the previous run's files go
                target = self.out / name
                if name and "/" not in name and name not in (".", "..") and os.path.lexists(target):
                    os.replace(target, trash / name) if target.is_dir() and not target.is_symlink() \
                        else target.unlink()
            for name in new:
                os.replace(self.stage / name, self.out / name)
            marker = {"command": self.command, "files": new, "pid": os.getpid(),
                      "finished": time.strftime("%Y-%m-%dT%H:%M:%S")}
            tmp = unique_temp(self.out / MARKER)
            tmp.write_text(json.dumps(marker, indent=1) + "\n")
            os.replace(tmp, self.out / MARKER)
            shutil.rmtree(self.stage, ignore_errors=True)
            self.committed = True

    def __exit__(self, kind, exc, tb):
        if self.stage is not None and not self.committed:
            shutil.rmtree(self.stage, ignore_errors=True)
        self._unlock()
        if isinstance(exc, OSError) and not isinstance(exc, InputError) and exc.errno in _WRITE_ERRNOS:
            where = exc.filename or self.out
            raise OutputError(f"--out {self.out}: cannot write {where} ({exc.strerror}); nothing of this run was "
                              f"kept, the earlier files in {self.out} are unchanged") from None
        return False
