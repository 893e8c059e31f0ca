"""Ctrl-C (SIGINT) and SIGTERM on the long commands: a real signal to a real `airjet` process.

Each test starts ``python -m co_sim.cli ...``, waits until it computes (--out exists and
its workers run), records its child processes, sends the signal,
and checks the exit code (130 or 143), the one line printed, the files, and that no child
survives.
"""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, local_cluster

psutil = pytest.importorskip("psutil")

STOP_WITHIN_S = 3.0  # "about 2 s", with room for a loaded test machine


def _start(args, **kw):
    return subprocess.Popen([sys.executable, "-m", "co_sim.cli", *args], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def _staging(out: Path):
    return list(out.glob(".airjet-tmp-*")) if out.exists() else []


def _wait_until(cond, proc, timeout=60.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return
        assert proc.poll() is None, f"the process ended by itself: {proc.communicate()}"
        time.sleep(0.05)
    for c in _children(proc):
        c.kill()
    proc.kill()
    proc.communicate()
    raise AssertionError("timed out waiting for the process to start computing")


def _children(proc):
    return psutil.Process(proc.pid).children(recursive=True)


def _stop(proc, signum, children=()):
    """Send the signal; return (seconds to exit, stdout, stderr) and check that no child survives."""
    t0 = time.perf_counter()
    proc.send_signal(signum)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        for c in children:
            c.kill()
        proc.kill()
        proc.communicate()
        raise AssertionError("the process did not stop within 30 s") from None
    took = time.perf_counter() - t0
    time.sleep(0.2)
    alive = [c.pid for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    assert alive == [], f"child processes survived: {alive}"
    for c in children:  # ours were reaped by the parent: not even a zombie is left
        assert not c.is_running(), f"child {c.pid} left as a zombie"
    return took, out, err


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


SWEEP = """
[sweep]
task = "conveying-local"
controller = "q"
episodes = 1
seed = [1, 2, 3, 4]

[[run]]
seed = 5
episodes = 100000

[[run]]
seed = 6
episodes = 100000
"""


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_on_sweep_keeps_finished_rows(tmp_path, signum):
    """`airjet sweep` stopped by SIGINT / SIGTERM: within about 2 s, exit 130 / 143, one line; results.csv holds the
    finished runs' rows and marks the rest "not run"; no worker survives."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(SWEEP)
    out = tmp_path / "out"
    proc = _start(["sweep", str(cfg), "--out", str(out), "--jobs", "2"])
    _wait_until(lambda: out.exists() and len(_children(proc)) >= 2, proc)
    time.sleep(4.0)  # the four short runs (0.05 s each) finish; the two long ones run for hours
    children = _children(proc)
    took, _, err = _stop(proc, signum, children)
    assert proc.returncode == 128 + signum, err
    line = _one_line(err)
    assert f"stopped by {signal.Signals(signum).name}" in line and "4 of 6 runs finished" in line, line
    assert "'not run'" in line and str(out / "results.csv") in line
    assert took < STOP_WITHIN_S, took
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [r["status"] for r in rows] == ["ok"] * 4 + ["not run"] * 2
    assert [r["seed"] for r in rows] == ["1", "2", "3", "4", "5", "6"]
    assert all(r["steps"] not in ("", "nan") for r in rows[:4])
    assert _staging(out) == [] and not list(out.glob("*.part*")) and not list(out.glob(".*.tmp*"))


def test_sigint_on_table1_kills_workers_and_keeps_the_earlier_table(tmp_path):
    """`airjet table1` stopped by SIGINT: exit 130, one line saying nothing was written; the earlier run's files in
    --out are unchanged, no half-written file, no worker left."""
    out = tmp_path / "t1"
    first = subprocess.run([sys.executable, "-m", "co_sim.cli", "table1", "--runs", "1", "--episodes", "2",
                            "--eval-episodes", "2", "--no-progress", "--out", str(out)],
                           cwd=ROOT, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc = _start(["table1", "--runs", "2", "--episodes", "100000", "--jobs", "2", "--no-progress", "--force",
                   "--out", str(out)])
    _wait_until(lambda: out.exists() and len(_children(proc)) >= 2, proc)
    time.sleep(1.0)
    children = _children(proc)
    took, _, err = _stop(proc, signal.SIGINT, children)
    assert proc.returncode == 130
    line = _one_line(err)
    assert "stopped by SIGINT" in line and "nothing written" in line and "unchanged" in line, line
    assert took < STOP_WITHIN_S, took
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert _staging(out) == []


def test_sigterm_on_compare_kills_workers_and_keeps_the_earlier_report(tmp_path):
    """`airjet compare` stopped by SIGTERM: exit 143, one line; the earlier REPORT.md and tables.md are unchanged and
    nothing of the stopped run is left in --out; no worker left."""
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "REPORT.md").write_text("the earlier report\n")
    (out / "tables.md").write_text("the earlier tables\n")
    proc = _start(["compare", "--quick", "--force", "--out", str(out)])
    _wait_until(lambda: out.exists() and len(_children(proc)) >= 2, proc)
    time.sleep(1.5)
    children = _children(proc)
    took, _, err = _stop(proc, signal.SIGTERM, children)
    assert proc.returncode == 143
    line = _one_line(err)
    assert "stopped by SIGTERM" in line and "nothing written" in line, line
    assert took < STOP_WITHIN_S, took
    assert (out / "REPORT.md").read_text() == "the earlier report\n"
    assert (out / "tables.md").read_text() == "the earlier tables\n"
    assert sorted(p.name for p in out.iterdir()) == ["REPORT.md", "tables.md"]


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_on_train_leaves_the_checkpoint_and_resume_equals_an_uninterrupted_run(tmp_path, signum):
    """`airjet train` stopped by SIGINT / SIGTERM after a checkpoint: exit 130 / 143, one line naming the checkpoint's
    episode and --resume; no policy written; --resume ends with the uninterrupted run's tables and history."""
    from airjet_ctrl.tabular import TabularController

    trials, every = 60, 5
    args = ["train", "--task", "stabilization", "--trials", str(trials), "--checkpoint-every", str(every),
            "--seed", "4", "--no-progress"]
    whole = subprocess.run([sys.executable, "-m", "co_sim.cli", *args, "--out", str(tmp_path / "whole")], cwd=ROOT,
                           capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    wall = json.loads((tmp_path / "whole" / "summary.json").read_text())["train_wall_s"]
    cut = tmp_path / "cut"
    proc = _start([*args, "--out", str(cut)])
    _wait_until(lambda: (cut / "checkpoint.npz").exists(), proc)
    time.sleep(0.3 * wall * (1 - every / trials))
    took, _, err = _stop(proc, signum, _children(proc))
    assert proc.returncode == 128 + signum, err
    line = _one_line(err)
    saved = TabularController.load(cut / "checkpoint.npz").meta["checkpoint_episode"]
    assert f"holds episodes 1 to {saved}" in line and "--resume" in line, line
    assert every <= saved < trials
    assert took < STOP_WITHIN_S, took
    for final in ("policy.npz", "history.csv", "summary.json"):
        assert not (cut / final).exists()
    assert _staging(cut) == [] and not [p for p in cut.iterdir() if p.name.endswith((".tmp.npz", ".part"))]
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", *args, "--out", str(cut), "--resume"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a = TabularController.load(tmp_path / "whole" / "policy.npz").learners.Q
    b = TabularController.load(cut / "policy.npz").learners.Q
    assert np.array_equal(a, b)
    assert (cut / "history.csv").read_text() == (tmp_path / "whole" / "history.csv").read_text()


def test_sigint_on_train_with_seeds_keeps_every_seeds_checkpoint_and_resume_equals_the_uninterrupted_run(tmp_path):
    """`airjet train --seeds 4 5` stopped by SIGINT after the checkpoints: exit 130, one line naming each seed's
    checkpoint and --resume; --resume ends with each seed's uninterrupted tables."""
    from airjet_ctrl.tabular import TabularController

    trials, every = 60, 5
    args = ["train", "--task", "stabilization", "--trials", str(trials), "--checkpoint-every", str(every),
            "--seeds", "4", "5", "--no-progress"]
    whole = subprocess.run([sys.executable, "-m", "co_sim.cli", *args, "--out", str(tmp_path / "whole")], cwd=ROOT,
                           capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr
    wall = json.loads((tmp_path / "whole" / "summary.json").read_text())["train_wall_s"]
    cut = tmp_path / "cut"
    proc = _start([*args, "--out", str(cut)])
    _wait_until(lambda: all((cut / f"seed-{s}" / "checkpoint.npz").exists() for s in (4, 5)), proc)
    time.sleep(0.2 * wall * (1 - every / trials))
    took, _, err = _stop(proc, signal.SIGINT, _children(proc))
    assert proc.returncode == 130, err
    line = _one_line(err)
    assert "seed 4: " in line and "seed 5: " in line and "--resume" in line, line
    assert took < STOP_WITHIN_S, took
    assert not (cut / "summary.json").exists() and _staging(cut) == []
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", *args, "--out", str(cut), "--resume"], cwd=ROOT,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for s in (4, 5):
        a = TabularController.load(tmp_path / "whole" / f"seed-{s}" / "policy.npz").learners.Q
        b = TabularController.load(cut / f"seed-{s}" / "policy.npz").learners.Q
        assert np.array_equal(a, b), s


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_on_animate_keeps_the_finished_files_and_leaves_no_part(tmp_path, signum):
    """`airjet animate` stopped by SIGINT / SIGTERM: exit 130 / 143, one line naming the file not written and those
    finished; no temporary file is left."""
    long = tmp_path / "long"
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "simulate", "--task", "stabilization", "--controller",
                        "pvf", "--duration", "19", "--out", str(long)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    proc = _start(["animate", str(long), "--every", "1", "--speed", "0.5", "--out", str(tmp_path / "a.gif")])
    time.sleep(3.0)  # 1901 frames of the strip: drawing takes longer than this
    assert proc.poll() is None, "the animation ended before the signal: make it longer"
    took, _, err = _stop(proc, signum, [])
    assert proc.returncode == 128 + signum, err
    line = _one_line(err)
    assert f"stopped by {signal.Signals(signum).name}" in line and "a.gif not written" in line, line
    assert "finished: none" in line and took < STOP_WITHIN_S, (line, took)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long"]  # no a.gif, no temporary file


def test_sigint_on_games_kills_workers_and_writes_nothing(tmp_path):
    """`airjet games` stopped by SIGINT: exit 130, one line saying how many cells had finished and that nothing was
    written; no file, no staging folder, no worker left."""
    out = tmp_path / "g"
    proc = _start(["games", "--runs", "50000", "--jobs", "2", "--quiet", "--out", str(out)])
    _wait_until(lambda: out.exists() and len(_children(proc)) >= 2, proc)
    time.sleep(1.0)
    children = _children(proc)
    took, _, err = _stop(proc, signal.SIGINT, children)
    assert proc.returncode == 130
    line = _one_line(err)
    assert "stopped by SIGINT" in line and "cells had finished; nothing written" in line, line
    assert took < STOP_WITHIN_S, took
    assert not out.exists()  # nothing written: the --out this run made is removed with its staging folder


def test_a_signal_inside_signals_held_is_raised_when_the_block_ends_even_with_another_thread():
    """A process-directed signal goes to any thread that does not mask it; the held step still ends whole."""
    import os
    import threading

    from co_sim.runs.lifecycle import Interrupted, graceful_stop, signals_held

    stop = threading.Event()
    other = threading.Thread(target=stop.wait, daemon=True)  # a thread that does not mask the stop signals
    other.start()
    steps = []
    try:
        with pytest.raises(Interrupted) as caught:
            with graceful_stop():
                with signals_held():
                    os.kill(os.getpid(), signal.SIGTERM)
                    time.sleep(0.05)  # the handler has run by now
                    steps.append("the held step ended")
                steps.append("after the block")  # never: the signal is raised as the block ends
    finally:
        stop.set()
    assert steps == ["the held step ended"] and caught.value.signum == signal.SIGTERM


#: the command lines stopped at any moment, and the window (s after the start) the moment is drawn from: from the
#: interpreter's start-up through the imports, the checks, the workers' start and the work, to the commit of the
#: small ones.  A signal in the interpreter's own start (its site packages, before the first line of
#: ``co_sim.cli`` runs: 40 ms on an idle machine, 0.1 s seen under load) is Python's and not AirJet's; it is not
#: drawn.  ``{sweep}`` is a sweep file with four short runs and two long ones
ANY_MOMENT = {
    "simulate": (["simulate", "--task", "stabilization", "--controller", "pvf", "--duration", "3"], 2.5),
    "demo": (["demo", "--duration", "1.5"], 2.5),
    "export": (["export", "pvf", "--as", "fmu", "--task", "stabilization"], 2.5),
    "bundle": (["bundle", "--policy", "pvf", "--task", "stabilization"], 4.0),
    "train": (["train", "--task", "stabilization", "--trials", "6"], 3.0),
    "table1": (["table1", "--runs", "2", "--episodes", "3", "--eval-episodes", "2", "--jobs", "2", "--no-progress"],
               4.0),
    "compare": (["compare", "--quick"], 4.0),
    "reproduce": (["reproduce", "--no-animations", "--quiet"], 4.0),
    "readings": (["readings", "--quick", "--seeds", "1", "--readings", "weak-damping", "--quiet"], 4.0),
    "sweep": (["sweep", "{sweep}", "--jobs", "2", "--quiet"], 4.0),
    "sweep-dask": (["sweep", "{sweep}", "--scheduler", "{scheduler}", "--quiet"], 4.0),
}
#: how a stop comes: a terminal's Ctrl-C (SIGINT to the whole process group, the workers included) or a
#: SIGTERM to the parent alone (a supervisor's, ``kill``'s)
HOW = {"SIGINT to the group": signal.SIGINT, "SIGTERM to the parent": signal.SIGTERM}
#: the address space each stopped command runs in (ulimit -v), set on the command's process: its workers inherit it
MEMORY_BOUND = 8 * 2**30


def _moments(n: int) -> list[tuple[str, str, float]]:
    """``n`` drawn moments for each command and each way of stopping it (seeded: the same moments every run)."""
    rng = np.random.default_rng(20261225)
    return [(c, how, round(float(rng.uniform(0.25, ANY_MOMENT[c][1])), 3))
            for c in ANY_MOMENT for how in HOW for _ in range(n)]


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """A Dask scheduler with one worker process (its scratch in a folder of its own), for ``sweep --scheduler``."""
    with local_cluster(tmp_path_factory.mktemp("dask"), n_workers=1, threads_per_worker=1) as cluster:
        yield cluster.scheduler_address


@pytest.mark.parametrize("command, how, delay", _moments(int(__import__("os").environ.get(
    "AIRJET_STOP_MOMENTS", "1"))))
def test_a_command_stopped_at_any_moment_exits_128_plus_the_signal_with_one_line_and_leaves_nothing(
        tmp_path, request, command, how, delay):
    """A terminal's Ctrl-C (SIGINT to the process group) or a SIGTERM to the parent at a drawn moment of every long
    command, its workers included (under ulimit -v 8 GiB): exit 0 or 128 + the signal with one line, no traceback,
    nothing half-written in --out (nothing, the checkpoint of train, or a run committed before the stop came), no
    process left, and nothing in the command's own TMPDIR."""
    import os
    import resource

    tmpdir, out = tmp_path / "tmp", tmp_path / "out"
    tmpdir.mkdir()
    (tmp_path / "sweep.toml").write_text(SWEEP)
    fill = {"sweep": str(tmp_path / "sweep.toml")}
    if "{scheduler}" in ANY_MOMENT[command][0]:
        fill["scheduler"] = request.getfixturevalue("scheduler")
    args = [a.format(**fill) for a in ANY_MOMENT[command][0]]
    signum = HOW[how]

    def bounded():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BOUND, MEMORY_BOUND))

    env = {**os.environ, "TMPDIR": str(tmpdir)}
    env.pop("AIRJET_SCRATCH", None)
    proc = _start([*args, "--out", str(out)], env=env, preexec_fn=bounded, start_new_session=True)
    time.sleep(delay)
    seen = _children(proc) if proc.poll() is None else []
    if how.endswith("group"):
        with __import__("contextlib").suppress(ProcessLookupError):
            os.killpg(proc.pid, signum)
    else:
        proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert "Traceback" not in err, err
    assert proc.returncode in (0, 128 + signum), (proc.returncode, err)
    if proc.returncode:
        assert len(err.strip().splitlines()) == 1 and err.startswith("airjet"), err
        assert f"stopped by {signal.Signals(signum).name}" in err, err
        left = sorted(p.name for p in out.iterdir()) if out.exists() else []
        # nothing half-written: --out holds nothing, or (a stop that came after the commit) the whole run with its
        # marker; a stopped train keeps its checkpoint, a stopped sweep its table of finished and not-run rows
        if ".airjet-complete" not in left:
            kept = {"train": {"checkpoint.npz"}, "sweep": {"results.csv"}, "sweep-dask": {"results.csv"}}
            assert set(left) <= kept.get(command, set()), left
        assert not [n for n in left if n.startswith(".airjet-tmp-")], left
    time.sleep(0.2)
    alive = [c.pid for c in seen if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    assert alive == [], f"child processes survived: {alive}"
    assert not list(tmpdir.iterdir()), sorted(str(p.relative_to(tmpdir)) for p in tmpdir.rglob("*"))


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_that_comes_once_the_command_is_done_leaves_its_exit_code(signum):
    """SIGINT or SIGTERM while Python exits after a finished command (sent by an atexit hook): the exit code is the
    command's, 0, not a death by the signal (Python's default handlers, restored, did that before)."""
    from conftest import fmu_path

    code = (f"import atexit, os, sys; atexit.register(lambda: os.kill(os.getpid(), {int(signum)})); "
            f"sys.argv = ['airjet', 'check', {str(fmu_path('strip'))!r}]; "
            "from co_sim.cli import program; program()")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip().endswith("fmu: accepted"), (r.returncode, r.stdout, r.stderr)
    assert r.stderr == ""
