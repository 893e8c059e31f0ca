"""Run a command (the test suite) with a ``TMPDIR`` of its own, and fail if anything is left in it at the end.

``python tests/own_tmpdir.py -m pytest ...`` runs ``python -m pytest ...`` with ``TMPDIR`` a new, empty folder
and pytest's own ``--basetemp`` beside it (pytest keeps its tests' ``tmp_path`` folders there on purpose).
Once every process of the run has exited (their ``atexit`` hooks included), that ``TMPDIR`` must be empty: a
folder or file left there is something that outlived its process, and is named with its size.  Both folders
are removed in every case (a failure, Ctrl-C, SIGTERM).  Exit code: the command's, or 1 if it passed but
left something.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path


def _size(path: Path) -> int:
    if path.is_file() or path.is_symlink():
        return path.lstat().st_size
    return sum(p.lstat().st_size for p in path.rglob("*"))


def main(argv: list[str]) -> int:
    work = Path(tempfile.mkdtemp(prefix="airjet-suite-"))
    tmp, basetemp = work / "tmp", work / "basetemp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    env.pop("AIRJET_SCRATCH", None)  # the run is a top-level process of its own
    pytest = len(argv) >= 2 and argv[:2] == ["-m", "pytest"]
    cmd = [sys.executable, *argv, *([f"--basetemp={basetemp}"] if pytest else [])]
    proc = None

    def forward(signum, frame):  # SIGTERM to this wrapper stops the run, then cleans up
        if proc is not None and proc.poll() is None:
            proc.send_signal(signum)

    signal.signal(signal.SIGTERM, forward)
    try:
        proc = subprocess.Popen(cmd, env=env)
        while True:
            try:
                code = proc.wait()
                break
            except KeyboardInterrupt:  # Ctrl-C reached the run too (one process group): wait for it to end
                continue
        left = sorted(tmp.iterdir())
        if left and os.environ.get("AIRJET_SHOW_LEFT"):  # a developer's look at what was left, two levels deep
            for p in left:
                print(p.name, sorted(q.name for q in p.iterdir()) if p.is_dir() else "", file=sys.stderr)
        if left:
            print(f"own_tmpdir: the run left {len(left)} entr{'y' if len(left) == 1 else 'ies'} in its TMPDIR "
                  f"{tmp}: " + ", ".join(f"{p.name} ({_size(p)} bytes)" for p in left), file=sys.stderr)
            return code or 1
        print(f"own_tmpdir: TMPDIR {tmp} empty at the end", file=sys.stderr)
        return code
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
