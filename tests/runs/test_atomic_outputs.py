"""Outputs and resources: --out checked before computing, runs staged then committed, workers bounded."""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT, mount_tmpfs

SIM = ["simulate", "--task", "stabilization", "--controller", "pvf", "--duration", "0.2"]


def _airjet(args, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "co_sim.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, **kw)


def _one_line_exit_2(r):
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


@pytest.mark.parametrize("kind", ["a file", "under a file", "/dev/null", "a too long name"])
def test_bad_out_is_refused_in_one_line_before_computing(tmp_path, kind):
    """--out that is an existing file, lies under a file, is /dev/null, or has a name over 255 bytes: one line naming
    --out, exit 2, nothing computed or created."""
    (tmp_path / "f").write_text("x")
    out = {"a file": tmp_path / "f", "under a file": tmp_path / "f" / "sub", "/dev/null": Path("/dev/null"),
           "a too long name": tmp_path / ("n" * 300)}[kind]
    t0 = time.perf_counter()
    r = _airjet([*SIM, "--out", str(out)])
    line = _one_line_exit_2(r)
    assert "--out" in line, line
    assert (tmp_path / "f").read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["f"]
    assert time.perf_counter() - t0 < 30


def test_read_only_out_is_refused_before_the_run(tmp_path):
    """--out in a read-only folder (a read-only tmpfs as root, chmod 0o500 otherwise): one line, exit 2, before any
    computing (table1 of 10^5 episodes refused at once)."""
    ro = tmp_path / "ro"
    if os.geteuid() == 0:
        ctx = mount_tmpfs(ro, "ro,size=64k")
    else:
        ro.mkdir()
        ro.chmod(0o500)
        ctx = contextlib.nullcontext(ro)
    with ctx:
        t0 = time.perf_counter()
        r = _airjet(["table1", "--runs", "1", "--episodes", "100000", "--no-progress", "--out", str(ro / "t")])
        line = _one_line_exit_2(r)
        assert f"--out {ro / 't'}: cannot write in {ro}" in line, line
        assert time.perf_counter() - t0 < 30


def _limit_file_size(limit):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_write_failure_during_simulate_force_keeps_the_earlier_run_whole(tmp_path):
    """A file-size limit hit during `simulate --force` (ulimit -f, SIGXFSZ ignored): one line, exit 2; the earlier run's
    trajectory.csv, summary.json and PNG are unchanged and nothing of the new run is left."""
    out = tmp_path / "sim"
    assert _airjet([*SIM, "--out", str(out)]).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    r = _airjet([*SIM[:-1], "60", "--force", "--out", str(out)], preexec_fn=_limit_file_size(200_000))
    line = _one_line_exit_2(r)
    assert "File too large" in line and "unchanged" in line, line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_full_disk_during_simulate_force_keeps_the_earlier_run_whole(tmp_path):
    """A full disk (a 400 kB tmpfs) during `simulate --force`: one line, exit 2; the earlier run's files are unchanged
    and nothing of the new run is left."""
    with mount_tmpfs(tmp_path / "small", "size=400k") as disk:
        out = disk / "sim"
        first = _airjet([*SIM, "--out", str(out)])
        assert first.returncode == 0, first.stderr
        before = {p.name: p.read_bytes() for p in out.iterdir()}
        r = _airjet([*SIM[:-1], "60", "--force", "--out", str(out)])
        line = _one_line_exit_2(r)
        assert "No space left on device" in line, line
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_two_trainings_on_one_out_the_second_is_refused(tmp_path):
    """Two `train --out SAME` at once: the second gets one line (another airjet process writes there), exit 2, and
    leaves the first's checkpoint alone; the first goes on (stopped here by SIGINT: its checkpoint is whole)."""
    from airjet_ctrl.tabular import TabularController

    out = tmp_path / "same"
    args = ["train", "--task", "stabilization", "--trials", "100000", "--checkpoint-every", "1", "--no-progress"]
    first = subprocess.Popen([sys.executable, "-m", "co_sim.cli", *args, "--out", str(out)], cwd=ROOT,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while not (out / "checkpoint.npz").exists() and time.time() < deadline and first.poll() is None:
            time.sleep(0.02)
        second = _airjet([*args, "--force", "--out", str(out)])
        line = _one_line_exit_2(second)
        assert "another airjet process is writing" in line, line
        assert first.poll() is None
    finally:
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=60)
    assert first.returncode == 130, err
    assert TabularController.load(out / "checkpoint.npz").meta["checkpoint_episode"] >= 1
    assert not [p for p in out.iterdir() if ".tmp" in p.name or p.name.endswith(".part")]


def test_absurd_table1_runs_are_refused_with_the_bound():
    """`table1 --runs 1000000000`: one line giving the bound (at most 1000 runs), exit 2, at once."""
    t0 = time.perf_counter()
    r = _airjet(["table1", "--runs", "1000000000", "--out", "/tmp/airjet_never_made"])
    line = _one_line_exit_2(r)
    assert "at most 1000" in line and "1000000000" in line, line
    assert not Path("/tmp/airjet_never_made").exists() and time.perf_counter() - t0 < 30


def test_jobs_far_above_the_cores_is_capped_with_a_note(tmp_path):
    """`table1 --jobs 64` on a machine with fewer cores: a note on stderr, at most min(runs, cores) worker processes."""
    psutil = pytest.importorskip("psutil")
    from co_sim.runs.lifecycle import available_cores

    cores = available_cores()
    if cores >= 64:
        pytest.skip("this machine has 64 cores or more")
    proc = subprocess.Popen([sys.executable, "-m", "co_sim.cli", "table1", "--runs", "2", "--episodes", "30",
                             "--jobs", "64", "--eval-episodes", "2", "--no-progress", "--out", str(tmp_path / "t")],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    most = 0
    while proc.poll() is None:
        with contextlib.suppress(psutil.Error):
            most = max(most, len(psutil.Process(proc.pid).children()))
        time.sleep(0.02)
    _, err = proc.communicate()
    assert proc.returncode == 0, err
    assert f"--jobs 64 is more than the {cores} core(s) here; using {min(cores, 6)}" in err
    assert 1 <= most <= min(cores, 6), most


def test_a_large_sweep_is_submitted_in_a_bounded_window(tmp_path, monkeypatch):
    """A 300-run sweep on 2 workers never has more than 4 runs queued at once (futures made as runs finish, not all
    first).

    The runs differ in alpha, so none shares a batch: 300 work items.
    """
    import concurrent.futures.process as cfp

    import co_sim.studies.sweep

    monkeypatch.setattr(co_sim.studies.sweep, "run_settings", _fake_runs)
    _fake_runs.__module__ = __name__
    live, most = set(), [0]
    real_submit = cfp.ProcessPoolExecutor.submit

    def counting_submit(self, fn, *a, **kw):
        f = real_submit(self, fn, *a, **kw)
        live.add(f)
        most[0] = max(most[0], len(live))
        f.add_done_callback(live.discard)
        return f

    monkeypatch.setattr(cfp.ProcessPoolExecutor, "submit", counting_submit)
    cfg = tmp_path / "big.toml"
    cfg.write_text('[sweep]\ntask = "conveying-local"\ncontroller = "q"\nepisodes = 1\nalpha = ['
                   + ", ".join(f"{0.001 * (k + 1):.3f}" for k in range(300)) + "]\n")
    rows = co_sim.studies.sweep.sweep(cfg, tmp_path / "o", jobs=2)
    assert len(rows) == 300 and all(r["status"] == "ok" for r in rows)
    assert most[0] <= 4, most[0]


def _fake_runs(settings):
    return [{"success_pct": 100.0, "mean_return": float(s["alpha"]), "steps": 1} for s in settings]


def test_what_a_sigkilled_train_left_is_removed_by_the_next_run(tmp_path):
    """`airjet train` killed by SIGKILL: the next run in that --out removes its staging folder and temporary files (a
    live process's are kept)."""
    out = tmp_path / "run"
    args = ["train", "--task", "stabilization", "--trials", "100000", "--checkpoint-every", "1", "--quiet"]
    first = subprocess.Popen([sys.executable, "-m", "co_sim.cli", *args, "--out", str(out)], cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not (out / "checkpoint.npz").exists() and time.time() < deadline:
        time.sleep(0.02)
    first.kill()
    first.wait()
    left = [p for p in out.iterdir() if p.name.startswith(".airjet-tmp-")]
    assert left, "a SIGKILLed run leaves its staging folder (what this test is about)"
    alive = out / f".airjet-tmp-{os.getpid()}-keep"  # a name of a live process: kept
    alive.mkdir()
    stray = out / f".checkpoint.npz.{first.pid}-0badcafe.tmp.npz"  # a dead process's temporary file: removed
    stray.write_bytes(b"half")
    mine = [out / ".notes.2024-01.tmp.txt", out / f".budget.{first.pid}-v2.tmp"]  # the user's: kept
    for f in mine:
        f.write_text("keep")
    r = _airjet(["train", "--task", "stabilization", "--trials", "2", "--quiet", "--force", "--out", str(out)])
    assert r.returncode == 0, r.stderr
    assert not any(p.exists() for p in left) and not stray.exists() and alive.is_dir()
    assert all(f.read_text() == "keep" for f in mine)
    assert (out / "policy.npz").exists()


def test_a_forced_run_replaces_every_file_of_the_previous_run(tmp_path):
    """`simulate --force` into a folder of an earlier run: the earlier run's files go, even those the new run does not
    write (its PNG of another controller)."""
    out = tmp_path / "run"
    assert _airjet([*SIM, "--out", str(out)]).returncode == 0
    assert (out / "stabilization_pvf.png").exists()
    other = [a if a != "pvf" else "dvf" for a in SIM]
    r = _airjet([*other, "--force", "--out", str(out)])
    assert r.returncode == 0, r.stderr
    assert (out / "stabilization_dvf.png").exists() and not (out / "stabilization_pvf.png").exists()
    (out / "mine.txt").write_text("not a run's")  # a file no run listed stays
    assert _airjet([*SIM, "--force", "--out", str(out)]).returncode == 0
    assert (out / "mine.txt").read_text() == "not a run's" and not (out / "stabilization_dvf.png").exists()


#: a failing run of each kind that makes temporary files: the FMU's extraction (one plant, a batch), an export's
#: compilation, an animation; each with its temporary directory full, or its --out on a full disk
FULL = {
    "simulate, TMPDIR full": (SIM, "tmp"),
    "train, TMPDIR full": (["train", "--task", "stabilization", "--trials", "2", "--no-progress"], "tmp"),
    "export, TMPDIR full": (["export", "pvf", "--as", "fmu", "--task", "stabilization"], "tmp"),
    "animate, TMPDIR full": (["animate", "RUN"], "tmp"),
    "train, --out full": (["train", "--task", "stabilization", "--trials", "2", "--no-progress"], "out"),
    "export, --out full": (["export", "pvf", "--as", "fmu", "--task", "stabilization"], "out"),
    "animate, --out full": (["animate", "RUN"], "out"),
    "simulate, file-size limit": (SIM, "fsize"),
    "train, file-size limit": (["train", "--task", "stabilization", "--trials", "2", "--no-progress"], "fsize"),
    "export, file-size limit": (["export", "pvf", "--as", "fmu", "--task", "stabilization"], "fsize"),
    "animate, file-size limit": (["animate", "RUN"], "fsize"),
}


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("recorded") / "run"
    assert _airjet([*SIM[:-1], "3", "--out", str(run)]).returncode == 0  # 3 s: an animation larger than the disk
    return run


@pytest.mark.parametrize("case", list(FULL))
def test_a_full_disk_under_each_kind_of_temporary_file_gives_one_line_and_leaves_nothing(tmp_path, recorded_run,
                                                                                         case):
    """The temporary directory (or --out's disk) a 160 kB tmpfs, or a file-size limit of 64 kB (ulimit -f): the run
    fails with one line naming the machine's refusal, exit 2; the temporary directory holds nothing after it, and
    --out nothing of it."""
    args, small = FULL[case]
    args = [str(recorded_run) if a == "RUN" else a for a in args]
    if small == "fsize":
        tmpdir, out = tmp_path / "tmp", tmp_path / ("out.gif" if args[0] == "animate" else "out")
        tmpdir.mkdir()
        r = _airjet([*args, "--out", str(out)], env={**os.environ, "TMPDIR": str(tmpdir)},
                    preexec_fn=_limit_file_size(64_000))
        line = _one_line_exit_2(r)
        assert "File too large" in line, line
        assert not list(tmpdir.iterdir()), sorted(p.name for p in tmpdir.iterdir())
        assert not out.exists() or (out.is_dir() and not any(out.iterdir())), out
        return
    with mount_tmpfs(tmp_path / "small", "size=160k") as disk:
        tmpdir = disk / "tmp" if small == "tmp" else tmp_path / "tmp"
        tmpdir.mkdir()
        out = (tmp_path if small == "tmp" else disk) / ("out.gif" if args[0] == "animate" else "out")
        before = sorted(p.name for p in tmpdir.iterdir())
        r = _airjet([*args, "--out", str(out)], env={**os.environ, "TMPDIR": str(tmpdir)})
        line = _one_line_exit_2(r)
        assert "No space left on device" in line or "refused" in line, line
        assert sorted(p.name for p in tmpdir.iterdir()) == before, sorted(p.name for p in tmpdir.iterdir())
        if small == "out":  # the full disk holds nothing of the run: no --out, no staging folder, no part file
            assert not list(disk.iterdir()), sorted(p.name for p in disk.rglob("*"))
        else:
            assert not out.exists() or not any(out.iterdir()), sorted(p.name for p in out.rglob("*"))


def test_a_read_only_temporary_directory_is_passed_over_and_the_run_completes(tmp_path):
    """TMPDIR a read-only tmpfs: Python's tempfile passes over it to the next writable candidate (/tmp), the run
    completes (exit 0) and nothing is written there."""
    with mount_tmpfs(tmp_path / "ro", "ro,size=64k") as ro:
        r = _airjet([*SIM, "--out", str(tmp_path / "out")], env={**os.environ, "TMPDIR": str(ro)})
        assert r.returncode == 0, r.stderr
        assert not list(ro.iterdir())
