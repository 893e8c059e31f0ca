"""The ``airjet`` command, on top of every wing.

One module per wing: :mod:`~co_sim.cli.loop` (demo, simulate), :mod:`~co_sim.cli.studies` (animate,
train, table1, games, compare, reproduce, readings, sweep), :mod:`~co_sim.cli.interop` (export, bundle,
fmu-info, modelica-check, check), and :mod:`~co_sim.cli.options`: the shared options (``--out``/``--force``,
``--jobs``, ``--scheduler``/``--connect-timeout``, ``--reading``), each declared and checked once, when
the line is parsed.  Every command registers its runner; :func:`main` calls it
(:mod:`~co_sim.cli.command` holds the parser and the runner).

This module imports nothing heavy: :func:`main` makes SIGINT and SIGTERM stop the command (exit
130 / 143, one line, nothing left half-made) before it imports numpy, fmpy or the wings, so a stop
during those 0.3 s of imports is a stop like any other.
"""

from __future__ import annotations

import signal
import sys
import threading

from co_sim.runs.stops import Interrupted, send_again, swallowed_here

__all__ = ["build_parser", "main", "program", "UsageError"]


_FIRED: list[int] = []


def _stop(signum, frame):
    """The first stop signal as the :class:`~co_sim.runs.stops.Interrupted` that :func:`co_sim.cli.command.main`
    turns into 128 + the signal (sent again later where it would be dropped); the next ones are ignored, so that
    they do not cut the cleaning up short."""
    if _FIRED:
        return
    if swallowed_here(frame):
        send_again(signum)
        return
    _FIRED.append(signum)
    raise Interrupted(signum)


def _said_stop(signum: int) -> int:
    print(f"airjet: stopped by {signal.Signals(signum).name}", file=sys.stderr)
    return 128 + signum


def main(argv: list[str] | None = None, *, _after=None, _own_process: bool = False) -> int:
    """Run one ``airjet`` command: 0 on success, 2 with one line on stderr for a refused input, 128 + the
    signal when stopped (SIGINT, SIGTERM), at any moment after the call.

    The signal handlers in force before the call are restored after it (``_after``: :func:`program`'s
    instead: the handler for a stop that comes once the command is done; ``_own_process``: the process is this
    command's, and every temporary file it and its children make goes into its scratch root,
    :func:`airjet_ctrl.scratch.adopt`, removed at exit).
    """
    held = threading.current_thread() is threading.main_thread()
    _FIRED.clear()
    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)} if held else {}
    try:
        try:
            from .command import main as run

            if _own_process:
                from airjet_ctrl.scratch import adopt

                try:
                    adopt()
                except OSError:  # no root (a full or unwritable TMPDIR): whatever needs a temporary folder says so
                    pass
        except BaseException:
            # a stop during the imports: a library may have turned it into another error (numpy's import makes it
            # an ImportError); nothing was made yet
            if _FIRED:
                return _said_stop(_FIRED[0])
            raise
        if _FIRED:  # a library's import caught the stop and went on: it still stops the command
            return _said_stop(_FIRED[0])
        return run(argv)
    except KeyboardInterrupt as exc:  # stopped while the line was parsed: nothing was made
        return _said_stop(getattr(exc, "signum", signal.SIGINT))
    finally:
        for s, h in old.items():
            signal.signal(s, h if _after is None else _after)


def program() -> None:
    """The ``airjet`` program (its console script, and ``python -m co_sim.cli``): :func:`main`, then exit with its
    code. A stop that arrives once the command is done, while Python exits, is ignored: the command's outputs
    are whole and its exit code stands (else Python's default handlers would end it by the signal)."""
    raise SystemExit(main(sys.argv[1:], _after=signal.SIG_IGN, _own_process=True))


def __getattr__(name: str):
    if name in ("build_parser", "UsageError"):
        from . import command

        return getattr(command, name)
    raise AttributeError(f"module 'co_sim.cli' has no attribute {name!r}")
