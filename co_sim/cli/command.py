"""The ``airjet`` command's parser and runner (:mod:`co_sim.cli` is its light door), on top of every wing.

One module per wing: :mod:`~co_sim.cli.loop` (demo, simulate), :mod:`~co_sim.cli.studies` (animate,
train, table1, games, compare, reproduce, readings, sweep), :mod:`~co_sim.cli.interop` (export, bundle,
fmu-info, modelica-check), and :mod:`~co_sim.cli.options`: the shared options (``--out``/``--force``,
``--jobs``, ``--scheduler``/``--connect-timeout``, ``--reading``), each declared and checked once, when
the line is parsed.  Every command registers its runner; :func:`main` calls it.
"""

from __future__ import annotations

import argparse
import os
import sys

from airjet_ctrl import AirJetError
from airjet_ctrl.errors import MACHINE_ERRNOS
from co_sim.core.learner_path import CHOICES as LEARNER_PATHS
from co_sim.core.learner_path import check_path

from . import interop, loop, studies
from .options import Parser, UsageError, remove_empty_outs

__all__ = ["build_parser", "main", "UsageError"]


def build_parser() -> argparse.ArgumentParser:
    """The ``airjet`` parser: every subcommand, in the order of ``airjet --help``."""
    parser = Parser(prog="airjet", description="AirJet: control of distributed-air-jet micromanipulators.")
    parser.add_argument("--learner-path", choices=LEARNER_PATHS, default=None,
                        help="where the learners' period runs: c (the C step), python (the reference, bit for bit "
                             "the same numbers, slower) or auto (C where it is built; the default, or "
                             "$AIRJET_LEARNER_PATH); every result records the path that ran as learner_path")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for add in (loop.add_simulate, studies.add_animate, studies.add_train, loop.add_demo, studies.add_compare,
                studies.add_sweep, interop.add_fmu_info, studies.add_games, studies.add_table1, studies.add_readings,
                interop.add_export, interop.add_bundle, interop.add_modelica_check, interop.add_check):
        add(sub)
    return parser


def one_line(message: str, limit: int = 2000) -> str:
    """A message as the one line stderr carries: its lines joined by `` | `` (a compiler's output, say), cut at
    ``limit`` characters."""
    text = " | ".join(line.strip() for line in message.splitlines() if line.strip())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def stop_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The stop (SIGINT, SIGTERM) that caused ``exc``, if one is among its causes and contexts: Python and some
    libraries turn an exception raised inside them into one of their own (CPython 3.11 a ``RuntimeError`` from a
    class's ``__set_name__``, numpy an ``ImportError``), and the stop is then that error's cause."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _stopped(command: str, stop: KeyboardInterrupt) -> int:
    remove_empty_outs()
    print(f"airjet {command}: {getattr(stop, 'message', None) or 'stopped by SIGINT'}", file=sys.stderr)
    return 128 + getattr(stop, "signum", 2)


def main(argv: list[str] | None = None) -> int:
    """Run one ``airjet`` command: 0 on success, 2 with one line on stderr for a refused input, 128 + the
    signal when stopped."""
    parser = build_parser()
    args = parser.parse_args(argv)
    before = os.environ.get("AIRJET_LEARNER_PATH")
    if args.learner_path is not None:  # through the environment: the worker processes inherit it
        os.environ["AIRJET_LEARNER_PATH"] = args.learner_path
    try:
        check_path()  # a bad path, or c without its library: refused before the command makes anything
        code = args.handler(args)
    except AirJetError as exc:  # the errors AirJet raises on purpose: one line, exit 2
        remove_empty_outs()
        print(f"airjet {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # the machine's refusals (a full disk, a file-size limit, no permission): one line, exit 2
        if exc.errno not in MACHINE_ERRNOS:
            raise
        remove_empty_outs()
        name = str(exc.filename) if exc.filename else ""
        where = f": {name[:80]}..." if len(name) > 80 else (f": {name}" if name else "")
        print(one_line(f"airjet {args.command}: error: the machine refused{where}: {exc.strerror} (a full disk, a "
                       "file-size limit, a quota, a folder it may not write, or a path it cannot take)"),
              file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # SIGINT / SIGTERM (co_sim.runs.lifecycle.Interrupted): one line, 128 + signal
        return _stopped(args.command, exc)
    except Exception as exc:  # a library turned the stop into an error of its own (a class made when it came)
        stop = stop_behind(exc)
        if stop is None:
            raise
        return _stopped(args.command, stop)
    finally:
        if args.learner_path is not None:
            if before is None:
                os.environ.pop("AIRJET_LEARNER_PATH", None)
            else:
                os.environ["AIRJET_LEARNER_PATH"] = before
    # anything else is a bug: it raises with its traceback
    return int(code or 0)


if __name__ == "__main__":
    sys.exit(main())
