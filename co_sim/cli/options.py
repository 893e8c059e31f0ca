"""The options every command shares, each declared and checked once, when the line is parsed.

Option types turn a bad value into one line and exit code 2 before any output folder is made or any
run starts; :func:`add_out`, :func:`add_jobs`, :func:`add_scheduler`, :func:`add_quiet` and
:func:`add_reading` declare the shared options the same way for every command.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from airjet_ctrl import InputError
from airjet_ctrl.randomness import MAX_SEED


class UsageError(InputError):
    """A command-line value is invalid (reported in one line, exit code 2)."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2), no usage dump."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# --- option types: every option value is checked here, when the line is parsed, before any
# output folder is made or any run starts (argparse turns these errors into one line, exit 2)

def floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected finite numbers (no nan or inf)")
    return values


def finite(text: str) -> float:
    """A finite number (nan and inf refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number (no nan or inf)")
    return value


def whole(low: int, high: int, what: str):
    """An argparse type: a whole number in [low, high] (no fraction, no truncation)."""

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number in [{low}, {high}] ({what})")
        return value

    return parse


#: seeds: numpy's SeedSequence takes any non-negative integer; 2^63 - 1 keeps them portable
SEED = whole(0, MAX_SEED, "a seed")
#: at most 10^6 training episodes: up to 10^9 periods, about 40 hours at this machine's rate
TRIALS = whole(1, 10**6, "episodes")
#: runs stepped together: a batch of 1000 surfaces holds 1000 FMU instances and their tables
BATCH = whole(1, 1000, "runs per batch")


def real_time_factor(text: str) -> float:
    value = finite(text)
    if not 0.01 <= value <= 100:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a factor of real time in [0.01, 100]")
    return value


#: the --out folders this process made (out_dir): a command that fails removes the ones still empty
MADE_OUT: list[Path] = []


def out_dir(path: Path, files: list[str], force: bool) -> Path:
    from co_sim.runs.lifecycle import check_out

    check_out(path)  # not a file, not under one, names not too long, writable: before any computing
    existing = [f for f in files if (path / f).exists()]
    if existing and not force:
        raise UsageError(f"--out {path}: {existing[0]} exists; choose another folder or pass --force")
    if not path.exists():
        MADE_OUT.append(path)
    path.mkdir(parents=True, exist_ok=True)
    return path


def remove_empty_outs() -> None:
    """The --out folders this command made and left empty (it failed before writing anything): removed."""
    while MADE_OUT:
        path = MADE_OUT.pop()
        try:
            path.rmdir()  # only an empty folder
        except OSError:
            pass


def add_quiet(p) -> None:
    """``--quiet`` (alias ``--no-progress``): no progress bar (there is none anyway when stderr is not a terminal)."""
    p.add_argument("--quiet", "--no-progress", dest="quiet", action="store_true",
                   help="no progress bar (none is drawn either when stderr is not a terminal)")


def add_reading(p, choices: bool = True) -> None:
    """``--reading`` and ``--param`` (co_sim.studies.readings): the paper's open choices, named and recorded
    (and ``--choice`` unless ``choices`` is False: the export of a controller uses none)."""
    from co_sim.studies.readings import DEFAULT_READING, READINGS

    p.add_argument("--reading", choices=list(READINGS), default=DEFAULT_READING,
                   help="the reading of the paper's open choices (default %(default)s: " +
                        "; ".join(f"{r.name}: {r.summary}" for r in READINGS.values()) + "); recorded in the outputs")
    p.add_argument("--param", action="append", default=None, metavar="NAME=VALUE",
                   help="set an FMU parameter (SI units) on top of the reading, e.g. --param K=0.275; repeatable; "
                        "recorded in the outputs")
    if not choices:
        return
    from co_sim.studies.readings import CHOICES

    p.add_argument("--choice", action="append", default=None, metavar="NAME=VALUE",
                   help="set an open choice outside the FMU on top of the reading (" + ", ".join(CHOICES) +
                        "), e.g. --choice kick_mm_s=10; repeatable; recorded in the outputs")


def reading_of(args, fmus: list[str]):
    """The reading in force (``--reading``, ``--param``, ``--choice``: a
    :class:`~co_sim.studies.readings.Reading`), its FMU parameters checked against the FMUs before anything is
    made."""
    from co_sim.studies.readings import check_against_fmus, resolve

    reading = resolve(args.reading, args.param, getattr(args, "choice", None))
    check_against_fmus(reading.parameters_in_force, fmus)
    return reading


class _PositiveJobs(argparse.Action):
    """``--jobs N``: a positive whole number of processes, refused when parsed."""

    def __call__(self, parser, namespace, values, option_string=None):
        try:
            jobs = int(values, 10)
        except ValueError:
            jobs = None
        if jobs is None or jobs < 1:
            parser.error(f"{option_string} {values}: expected a positive number of processes")
        setattr(namespace, self.dest, jobs)


def add_jobs(p, help: str = "parallel processes (default: all cores)") -> None:
    """``--jobs N``: worker processes, a positive whole number (above the cores: capped with a note)."""
    p.add_argument("--jobs", action=_PositiveJobs, default=None, metavar="N", help=help)


def add_out(p, *, required: bool = True, help: str = "output folder",
            force_help: str = "overwrite existing outputs in --out") -> None:
    """``--out DIR`` and ``--force``."""
    p.add_argument("--out", type=Path, required=required, default=None, help=help)
    p.add_argument("--force", action="store_true", help=force_help)


def connect_timeout(text: str) -> float:
    """Seconds to wait for a Dask scheduler, in (0, 600] (:class:`co_sim.runs.executor.Executor`)."""
    from co_sim.runs.executor import MAX_CONNECT_TIMEOUT

    value = finite(text)
    if not 0 < value <= MAX_CONNECT_TIMEOUT:
        raise argparse.ArgumentTypeError(f"{text!r}: expected seconds in (0, {MAX_CONNECT_TIMEOUT:g}]")
    return value


def add_scheduler(p) -> None:
    """``--scheduler ADDRESS`` and ``--connect-timeout S``: a Dask cluster instead of local processes."""
    p.add_argument("--scheduler", default=None, help="a dask.distributed scheduler address (default: local processes)")
    p.add_argument("--connect-timeout", type=connect_timeout, default=10.0,
                   help="seconds to wait for --scheduler to answer (default 10)")
