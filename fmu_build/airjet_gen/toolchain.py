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

from airjet_ctrl import scratch

__all__ = ["run_tool"]


def run_tool(cmd: list[str], *, check: bool = False) -> subprocess.CompletedProcess:
    """``cmd`` run to its end (text output captured), with a private ``TMPDIR``; as :func:`subprocess.run`."""
    with tempfile.TemporaryDirectory(prefix="cc-", dir=scratch.root()) as private:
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
