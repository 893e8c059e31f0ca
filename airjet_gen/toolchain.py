"""The compilers and binutils the generator runs, each in a temporary folder of its own that goes on every exit.

A compiler writes its intermediate files (``cc*.s``, ``cc*.o``) into ``TMPDIR``.  When the
command that runs it is stopped (SIGINT, SIGTERM to AirJet alone, not to its process group),
``subprocess.run`` kills the compiler with SIGKILL, and those files would stay.  :func:`run_tool`
gives each tool a ``TMPDIR`` of its own (``cc-*`` in the process's scratch root,
:mod:`airjet_ctrl.scratch`), asks a tool still running to stop with SIGTERM (then SIGKILL after
5 s) when the caller is interrupted, and removes the folder in every case.
"""

from __future__ import annotations

import os
import subprocess
import tempfile

__all__ = ["run_tool"]


def _scratch() -> str | None:
    """The process's scratch root (airjet_ctrl.scratch), or None where the generator runs without AirJet's
    packages (a wheel's isolated build environment: its own TMPDIR, which the build removes)."""
    try:
        from airjet_ctrl import scratch
    except ImportError:
        return None
    return scratch.root()


def run_tool(cmd: list[str], *, check: bool = False) -> subprocess.CompletedProcess:
    """``cmd`` run to its end (text output captured), with a private ``TMPDIR``; as :func:`subprocess.run`."""
    root = _scratch()
    with tempfile.TemporaryDirectory(prefix="cc-" if root else "airjet-cc-", dir=root) as private:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env={**os.environ, "TMPDIR": private})
        try:
            out, err = proc.communicate()
        except BaseException:  # interrupted: the tool stops before its folder goes
            proc.terminate()
            try:
                proc.communicate(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
            raise
    result = subprocess.CompletedProcess(cmd, proc.returncode, out, err)
    if check:
        result.check_returncode()
    return result
