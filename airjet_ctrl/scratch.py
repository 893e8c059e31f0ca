"""Every temporary folder AirJet makes lives under one root per process, and goes with it.

The root is ``airjet-<pid>-<random>`` in ``TMPDIR`` (made at the first :func:`folder`); an extracted FMU, a
batch worker's plant, a study's scratch, an exported FMU's build all get a folder inside it
(``<kind>-<random>``).  Its owner removes it:

- :func:`release` removes one folder at once (``close()`` and the context managers call it);
- at the interpreter's exit (``atexit``, before the teardown: nothing here imports or prints) the whole
  root goes, with whatever an unclosed object left in it;
- a process started by one that has a root (a pool worker, forked or spawned; a compiler) makes its own
  root *inside* its parent's (the parent's root is in ``AIRJET_SCRATCH``; unless the child was given a
  ``TMPDIR`` that does not hold it), so the parent removes its
  workers' folders with :func:`remove_roots_of` when it stops them, whatever stopped them, and with its
  own root at exit;
- what a killed process left (SIGKILL, an out-of-memory kill, a power cut) is removed by
  :func:`sweep_stale`, which the first root of every top-level process runs: the ``airjet-*`` folders of
  this user whose pid is gone (or a zombie), untouched for a minute, and holding no live process's root.
  A live process's folder, another user's and a young one are never touched.

:func:`adopt` (the ``airjet`` command calls it) also points ``tempfile`` and ``TMPDIR`` at the root, so that
the temporary files of everything the command runs (libraries, compilers, workers) go with it too.

Standard library only: the controllers' toolbox, the co-simulation master and the generator all use it.
"""

from __future__ import annotations

import atexit
import os
import re
import shutil
import tempfile
import threading
import time
from collections.abc import Iterable

__all__ = ["ENV", "STALE_AGE", "adopt", "alive", "folder", "release", "remove_roots_of", "root", "sweep_stale"]

#: the environment variable that names the root of the process that started this one
ENV = "AIRJET_SCRATCH"
#: a stale folder is at least this old (s) before :func:`sweep_stale` removes it
STALE_AGE = 60.0
#: a folder of ours: airjet-<pid>-<random> (a root), or the older airjet-<kind>-<pid>-<random>
_OURS = re.compile(r"^airjet-(?:[a-z][a-z0-9]*-)?(\d+)-")

_lock = threading.Lock()
_state = {"pid": None, "root": None}


def _after_fork() -> None:  # a fork while another thread held the lock must not leave the child stuck on it
    global _lock
    _lock = threading.Lock()


os.register_at_fork(after_in_child=_after_fork)


def root() -> str:
    """This process's root folder (made at the first call; a forked child makes its own)."""
    with _lock:
        pid = os.getpid()
        if _state["pid"] == pid and _state["root"] and os.path.isdir(_state["root"]):
            return _state["root"]
        inherited = _state["root"] if _state["pid"] not in (None, pid) else None  # forked: the parent's root
        parent = _within_tempdir(inherited or os.environ.get(ENV))
        if parent is None:  # a top-level process: what killed ones left goes first
            sweep_stale()
        made = tempfile.mkdtemp(prefix=f"airjet-{pid}-", dir=parent)
        _state.update(pid=pid, root=made)
        os.environ[ENV] = made  # the processes this one starts nest their roots in it
        return made


def _within_tempdir(parent: str | None) -> str | None:
    """``parent`` if it is a folder in (or at) ``TMPDIR``: a process given a ``TMPDIR`` of its own (a test's, a
    user's) starts a root of its own there, whoever started it."""
    if not parent or not os.path.isdir(parent):
        return None
    here, there = os.path.realpath(tempfile.gettempdir()), os.path.realpath(parent)
    return parent if there == here or there.startswith(here + os.sep) else None


def folder(kind: str) -> str:
    """A new folder ``<kind>-<random>`` in this process's root; :func:`release` removes it."""
    return tempfile.mkdtemp(prefix=f"{kind}-", dir=root())


def release(path: str | os.PathLike | None) -> None:
    """Remove a folder and what it holds (a folder already gone is no error)."""
    if path:
        shutil.rmtree(path, ignore_errors=True)


def adopt() -> str:
    """Point ``tempfile`` and ``TMPDIR`` at this process's root, for this process and those it starts; the root."""
    made = root()
    tempfile.tempdir = made
    os.environ["TMPDIR"] = made
    return made


def remove_roots_of(pids: Iterable[int]) -> None:
    """Remove the roots that the processes ``pids`` (this process's workers, stopped) made: inside this root, or
    in ``TMPDIR`` where a worker did not nest its root (it was given a ``TMPDIR`` that does not hold this one)."""
    with _lock:
        mine = _state["root"] if _state["pid"] == os.getpid() else None
    wanted = {int(p) for p in pids}
    for where in dict.fromkeys(w for w in (mine, tempfile.gettempdir()) if w):
        for entry in _entries(where):
            m = _OURS.match(entry.name)
            if m and int(m.group(1)) in wanted and not alive(int(m.group(1))):
                shutil.rmtree(entry.path, ignore_errors=True)


def sweep_stale(where: str | os.PathLike | None = None, min_age: float = STALE_AGE) -> list[str]:
    """Remove what processes which no longer exist left in ``where`` (default: ``TMPDIR``): the folders
    ``airjet-[<kind>-]<pid>-*`` of this user whose pid is gone, untouched for ``min_age`` s, that hold no live
    process's root.  Returns the folders removed."""
    base = os.fspath(where) if where is not None else tempfile.gettempdir()
    removed = []
    now = time.time()
    for entry in _entries(base):
        m = _OURS.match(entry.name)
        if not m or not entry.is_dir(follow_symlinks=False):
            continue
        try:
            st = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        pid = int(m.group(1))
        if (pid == os.getpid() or st.st_uid != os.getuid() or now - st.st_mtime < min_age or alive(pid)
                or _holds_a_live_root(entry.path)):
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        removed.append(entry.path)
    return removed


def _entries(path: str) -> list:
    try:
        return list(os.scandir(path))
    except OSError:
        return []


def _holds_a_live_root(path: str) -> bool:
    for entry in _entries(path):
        m = _OURS.match(entry.name)
        if m and entry.is_dir(follow_symlinks=False) and (alive(int(m.group(1))) or _holds_a_live_root(entry.path)):
            return True
    return False


def alive(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine (another user's counts; a zombie does not: it has exited
    and only waits to be reaped)."""
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # someone's, or not a pid we can ask about: not ours to remove
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rpartition(b")")[2].split()[0] != b"Z"
    except (OSError, IndexError):
        return True


@atexit.register
def _remove_root() -> None:
    """At exit (before the interpreter's teardown): this process's root and all in it, but a live process's root."""
    mine = _state["root"] if _state["pid"] == os.getpid() else None
    if not mine:
        return
    for entry in _entries(mine):
        m = _OURS.match(entry.name)
        if m and entry.is_dir(follow_symlinks=False) and (alive(int(m.group(1))) or _holds_a_live_root(entry.path)):
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
    try:
        os.rmdir(mine)
    except OSError:
        pass
    _state["root"] = None
