"""Nothing left behind (issue 41): one scratch root per process (airjet_ctrl.scratch) holds every temporary folder;
an object left open (a script or a notebook cell without ``with``) leaves nothing in TMPDIR at exit and prints
nothing; a pool's workers nest their roots in their parent's, which removes them; what a killed process left is
swept by the next one."""

from __future__ import annotations

import os
import subprocess
import sys

from conftest import ROOT

SCRIPT = """
import numpy as np
from co_sim import BatchSimulation, Plant, get_task
p = Plant("strip")
p.reset()
p.step(np.ones(38))
b = BatchSimulation(get_task("conveying-local"), 2)
closed = Plant("surface")
closed.close()
print("made")
"""


def test_objects_left_open_leave_no_folder_and_print_nothing_at_exit(tmp_path):
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, cwd=ROOT, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "made"
    assert r.stderr == ""  # no "Exception ignored in ... __del__" at the interpreter's teardown
    assert sorted(os.listdir(tmp_path)) == []


def _dead_pid() -> int:
    dead = 2**22 + 12345  # above Linux's default pid_max: no process has it
    while True:
        try:
            os.kill(dead, 0)
            dead += 1
        except ProcessLookupError:
            return dead


def test_a_closed_plant_removes_its_folder_at_once():
    from airjet_ctrl import scratch
    from co_sim import Plant

    p = Plant("strip")
    folder = p._dir
    assert os.path.isdir(folder) and os.path.dirname(folder) == scratch.root()
    p.close()
    assert not os.path.exists(folder)


def test_every_folder_lives_in_one_root_per_process():
    """A plant's, a batch's and a study's folders are in ``airjet-<pid>-*``, the process's one root."""
    from airjet_ctrl import scratch
    from co_sim import BatchSimulation, Plant, get_task

    mine = scratch.root()
    assert os.path.basename(mine).startswith(f"airjet-{os.getpid()}-")
    with Plant("strip") as p, BatchSimulation(get_task("conveying-local"), 2) as b:
        for folder in (p._dir, b.plant._dir):
            assert os.path.dirname(folder) == mine, folder
        assert os.path.basename(p._dir).startswith("fmu-") and os.path.basename(b.plant._dir).startswith("batch-")


def test_the_sweep_removes_only_stale_roots_of_dead_processes(tmp_path):
    """A SIGKILLed process's root (its pid gone, untouched for a minute) is swept, and so is an older name of one;
    a live process's, a young one, a dead one holding a live worker's root, and a folder that is not ours stay."""
    import time

    from airjet_ctrl import scratch

    dead = _dead_pid()
    old = time.time() - 3600
    stale = tmp_path / f"airjet-{dead}-abc"
    legacy = tmp_path / f"airjet-fmu-{dead}-abc"
    young = tmp_path / f"airjet-{dead}-def"
    live = tmp_path / f"airjet-{os.getppid()}-ghi"
    holding = tmp_path / f"airjet-{dead}-jkl"
    other = tmp_path / "airjet-results"
    for d in (stale, legacy, young, live, other, holding / f"airjet-{os.getpid()}-mno"):
        (d / "fmu-x" / "binaries").mkdir(parents=True)
    for d in (stale, legacy, live, other, holding):
        os.utime(d, (old, old))
    removed = scratch.sweep_stale(tmp_path)
    assert sorted(removed) == sorted([str(stale), str(legacy)])
    assert not stale.exists() and not legacy.exists()
    assert young.is_dir() and live.is_dir() and other.is_dir() and holding.is_dir()


def test_a_zombie_counts_as_gone():
    """A child that has exited but is not reaped yet (a zombie) holds nothing: its folders may go."""
    import time

    from airjet_ctrl import scratch

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.time() + 30
    while time.time() < deadline:
        with open(f"/proc/{child.pid}/stat") as f:
            if f.read().rpartition(")")[2].split()[0] == "Z":
                break
        time.sleep(0.02)
    assert not scratch.alive(child.pid)
    child.wait()
    assert scratch.alive(os.getpid())


def _make_a_folder(seconds: float) -> str:
    import time

    from airjet_ctrl import scratch

    made = scratch.folder("work")
    time.sleep(seconds)
    return made


def test_a_pool_s_workers_nest_their_roots_in_the_parent_s_and_the_parent_removes_them():
    """Each worker's root is inside this process's; closing the pool (at the end, or killing it early) removes
    them."""
    from airjet_ctrl import scratch
    from co_sim.runs.lifecycle import WorkerPool

    mine = scratch.root()
    with WorkerPool(2) as pool:
        made = [pool.submit(_make_a_folder, 0.0).result() for _ in range(2)]
        pids = [p.pid for p in pool.executor._processes.values()]
    for folder in made:
        worker_root = os.path.dirname(folder)
        assert os.path.dirname(worker_root) == mine and os.path.basename(worker_root).startswith("airjet-")
        assert not os.path.exists(worker_root), worker_root
    assert not [e for e in os.listdir(mine) if any(e.startswith(f"airjet-{p}-") for p in pids)]
    pool = WorkerPool(2)
    try:
        made = [pool.submit(_make_a_folder, 0.0).result()]
        pool.submit(_make_a_folder, 60.0)
        pids = [p.pid for p in pool.executor._processes.values()]
        raise RuntimeError("stopped")
    except RuntimeError:
        pool.close(kill=True)
    assert not os.path.exists(os.path.dirname(made[0]))
    assert not [e for e in os.listdir(mine) if any(e.startswith(f"airjet-{p}-") for p in pids)], os.listdir(mine)


def test_a_killed_command_s_root_is_swept_by_the_next_command(tmp_path):
    """What a SIGKILLed ``airjet`` left (its root, with a plant's folder in it) goes at the next command's start;
    the next command itself leaves nothing."""
    import time

    dead = _dead_pid()
    left = tmp_path / f"airjet-{dead}-zzz"
    (left / "fmu-abc" / "binaries").mkdir(parents=True)
    old = time.time() - 3600
    os.utime(left, (old, old))
    from conftest import fmu_path

    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "check", str(fmu_path("strip"))], cwd=ROOT,
                       capture_output=True, text=True, env={**os.environ, "TMPDIR": str(tmp_path)})
    assert r.returncode == 0, r.stderr
    assert os.listdir(tmp_path) == []


def test_a_root_that_cannot_be_made_at_the_start_does_not_stop_the_command(monkeypatch, capsys):
    """The airjet command's adopt() failing (a full or unwritable TMPDIR) is not an error by itself: a command that
    needs no temporary folder runs, and one that needs one says so in its own line (an FMU's extraction: test_atomic_
    outputs' full TMPDIR cases)."""
    import errno

    from conftest import fmu_path

    from airjet_ctrl import scratch
    from co_sim.cli import main

    def full():
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(scratch, "adopt", full)
    assert main(["check", str(fmu_path("strip"))], _own_process=True) == 0
    assert capsys.readouterr().out.strip().endswith("fmu: accepted")
