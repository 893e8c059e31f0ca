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

__all__ = ["build_parser", "main", "program", "UsageError"]


class Stopped(KeyboardInterrupt):
    """A stop signal that arrived before the command's own handlers (:func:`co_sim.runs.lifecycle.graceful_stop`).

    A subclass, not KeyboardInterrupt itself: CPython marks a bare KeyboardInterrupt that ends a string ``exec``
    (as a dataclass's generated ``__init__`` being made at import) as unhandled, even when it is caught, and
    ``python -m`` then exits by SIGINT whatever the exit code (``run_eval_code_obj`` compares the exact type).
    """

    def __init__(self, signum: int):
        self.signum, self.message = signum, f"stopped by {signal.Signals(signum).name}"
        super().__init__(self.message)


_FIRED: list[int] = []


def _stop(signum, frame):
    """The first stop signal as the :class:`Stopped` that :func:`co_sim.cli.command.main` turns into 128 + the
    signal; the next ones are ignored, so that they do not cut the cleaning up short."""
    if _FIRED:
        return
    _FIRED.append(signum)
    raise Stopped(signum)


def _said_stop(signum: int) -> int:
    print(f"airjet: stopped by {signal.Signals(signum).name}", file=sys.stderr)
    return 128 + signum


def main(argv: list[str] | None = None, *, _after=None) -> int:
    """Run one ``airjet`` command: 0 on success, 2 with one line on stderr for a refused input, 128 + the
    signal when stopped (SIGINT, SIGTERM), at any moment after the call.

    The signal handlers in force before the call are restored after it (``_after``: :func:`program`'s
    instead: the handler for a stop that comes once the command is done).
    """
    held = threading.current_thread() is threading.main_thread()
    _FIRED.clear()
    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)} if held else {}
    try:
        try:
            from .command import main as run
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
    raise SystemExit(main(sys.argv[1:], _after=signal.SIG_IGN))


def __getattr__(name: str):
    if name in ("build_parser", "UsageError"):
        from . import command

        return getattr(command, name)
    raise AttributeError(f"module 'co_sim.cli' has no attribute {name!r}")
