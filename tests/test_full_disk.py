"""A full disk for real (issue 41): --out on a tmpfs of a few MB that holds an earlier output and is then filled.

For each kind of output (a run folder, a policy with its checkpoint, table1, compare, a sweep, an export, a
bundle, an animation) the command is run again with --force on the full disk: one line on stderr, exit 2,
nothing half-written (no staging folder, no part file) and the earlier outputs byte for byte as they were.
Mounting needs root (CI runs as root); elsewhere the tests skip and say why.  The disk that fills *while* the
outputs are written is tests/runs/test_atomic_outputs.py's (160 kB and 400 kB tmpfs, ulimit -f).
"""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import ROOT, mount_tmpfs

SIM = ["simulate", "--task", "stabilization", "--controller", "pvf", "--duration", "0.2"]
SWEEP = '[sweep]\ntask = "stabilization"\ncontroller = "pvf"\nepisodes = 1\nseed = [1, 2]\n'

#: each output kind: the command line that makes the earlier output (a small one), and the one rerun on the full
#: disk (``None``: the same); ``OUT`` is the output (a folder, or the animation's file), ``RUN`` a recorded run
KINDS = {
    "run folder": (SIM, None),
    "policy and checkpoint": (["train", "--task", "stabilization", "--trials", "4", "--checkpoint-every", "2",
                               "--no-progress"], None),
    "table1": (["table1", "--runs", "1", "--episodes", "2", "--eval-episodes", "2", "--no-progress"], None),
    "compare": (None, ["compare", "--quick", "--no-animations", "--quiet"]),
    "sweep": (["sweep", "SWEEP", "--jobs", "1", "--quiet"], None),
    "export": (["export", "pvf", "--as", "fmu", "--task", "stabilization"], None),
    "bundle": (["bundle", "--policy", "pvf", "--task", "stabilization"], None),
    "animation": (["animate", "RUN"], None),
}


def _airjet(args, **kw):
    return subprocess.run([sys.executable, "-m", "co_sim.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=600, **kw)


def _fill(disk: Path) -> Path:
    """Write one file until the disk says ENOSPC; the file."""
    filler = disk / "filler"
    chunk = b"\0" * 65536
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(chunk)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC, exc
    with open(filler, "ab", buffering=0) as f:  # the last partial blocks too
        with contextlib.suppress(OSError):
            while True:
                f.write(b"\0")
    return filler


def _files(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("recorded") / "run"
    assert _airjet([*SIM, "--out", str(run)]).returncode == 0
    return run


@pytest.mark.parametrize("kind", list(KINDS))
def test_a_full_disk_gives_one_line_exit_2_and_keeps_the_earlier_outputs(tmp_path, recorded_run, kind):
    """The earlier output on a 16 MB tmpfs, the disk then filled, the command rerun with --force: one line naming
    the full disk, exit 2, no staging folder or part file, and the earlier files unchanged."""
    first, again = KINDS[kind]
    (tmp_path / "sweep.toml").write_text(SWEEP)
    fill = {"SWEEP": str(tmp_path / "sweep.toml"), "RUN": str(recorded_run)}
    with mount_tmpfs(tmp_path / "disk", "size=16m") as disk:
        out = disk / ("a.gif" if kind == "animation" else "out")
        if first is None:  # compare takes minutes: its earlier report is planted
            out.mkdir()
            (out / "REPORT.md").write_text("the earlier report\n")
            (out / "tables.md").write_text("the earlier tables\n")
        else:
            r = _airjet([*[fill.get(a, a) for a in first], "--out", str(out)],
                        env={**os.environ, "TMPDIR": str(tmp_path)})
            assert r.returncode == 0, r.stderr
        before = _files(disk) if kind == "animation" else _files(out)
        assert before
        filler = _fill(disk)
        args = [fill.get(a, a) for a in (again or first)]
        r = _airjet([*args, "--out", str(out), "--force"], env={**os.environ, "TMPDIR": str(tmp_path)})
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert "No space left on device" in lines[0], lines[0]
        filler.unlink()
        after = _files(disk) if kind == "animation" else _files(out)
        assert after == before, sorted(set(after) ^ set(before))
        left = [p.name for p in disk.rglob("*") if p.name.startswith(".airjet-tmp-") or ".part" in p.name
                or p.name.startswith(".airjet-probe-")]
        assert left == [], left


def test_a_nearly_full_disk_is_refused_before_minutes_of_computing(tmp_path):
    """--out on a disk with 32 kB free (under lifecycle.MIN_FREE_BYTES): compare, minutes of work, is refused at once
    with one line naming the free bytes, exit 2, and --out is not made."""
    import time

    from co_sim.runs.lifecycle import MIN_FREE_BYTES

    with mount_tmpfs(tmp_path / "disk", "size=4m") as disk:
        filler = _fill(disk)
        os.truncate(filler, filler.stat().st_size - 32 * 1024)
        free = os.statvfs(disk).f_bfree * os.statvfs(disk).f_frsize
        assert 0 < free < MIN_FREE_BYTES, free
        t0 = time.perf_counter()
        r = _airjet(["compare", "--quick", "--quiet", "--out", str(disk / "out")],
                    env={**os.environ, "TMPDIR": str(tmp_path)})
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert f"has {free} bytes free" in lines[0] and f"at least {MIN_FREE_BYTES}" in lines[0], lines[0]
        assert time.perf_counter() - t0 < 60
        assert sorted(p.name for p in disk.iterdir()) == ["filler"]
