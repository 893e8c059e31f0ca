"""Nothing left behind by an object left open (issue 41, its first part): a script or a notebook cell that makes a
Plant or a BatchSimulation without ``with`` and exits leaves no folder in TMPDIR and prints nothing."""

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


def test_a_closed_plant_removes_its_folder_at_once(tmp_path, monkeypatch):
    import tempfile

    from co_sim import Plant
    from co_sim.core import plant as plant_module

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    p = Plant("strip")
    folder = p._dir
    assert os.path.isdir(folder) and folder in plant_module._LIVE_FOLDERS
    p.close()
    assert not os.path.exists(folder) and folder not in plant_module._LIVE_FOLDERS


def test_the_sweep_removes_only_stale_folders_of_dead_processes(tmp_path):
    """A SIGKILLed process's folder (its pid gone, untouched for a minute) is swept; a live process's, a young one
    and a folder that is not ours stay."""
    import time

    from co_sim.core.plant import sweep_stale_folders

    dead = 2**22 + 12345  # above Linux's default pid_max: no process has it
    while True:
        try:
            os.kill(dead, 0)
            dead += 1
        except ProcessLookupError:
            break
    old = time.time() - 3600
    stale = tmp_path / f"airjet-fmu-{dead}-abc"
    young = tmp_path / f"airjet-batch-{dead}-def"
    live = tmp_path / f"airjet-fmu-{os.getppid()}-ghi"
    other = tmp_path / "airjet-results"
    for d in (stale, young, live, other):
        (d / "binaries").mkdir(parents=True)
    for d in (stale, live, other):
        os.utime(d, (old, old))
    removed = sweep_stale_folders(str(tmp_path))
    assert removed == [str(stale)]
    assert not stale.exists() and young.is_dir() and live.is_dir() and other.is_dir()


def test_folders_carry_their_process_id(tmp_path, monkeypatch):
    import tempfile

    from co_sim import Plant

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with Plant("strip") as p:
        assert os.path.basename(p._dir).startswith(f"airjet-fmu-{os.getpid()}-")
