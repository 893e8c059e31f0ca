"""The `airjet` command fuzzed as the FMU is: argument lists drawn from each subcommand's own parser.

Every subcommand's options are read from its argparse parser (so a new option is fuzzed the day it
is added). An example draws a subcommand, a few of its options, and for each a value: one of its
choices, a number at an edge (0, -1, huge, nan, inf, a fraction), an empty or unicode string, or a
path that exists or not, a folder, or a file of a kind the commands read (a policy, a checkpoint, a
sweep TOML, a run folder, an FMU), valid, truncated or of another kind.  It runs in this process
(``co_sim.cli.main``) against a fresh ``--out``, and must:

* exit 0, or exit 2 with exactly one line on stderr (argparse's usage errors are two lines: its usage
  and its one error line), or 130 with one line when the SIGINT the example drew (Ctrl-C at a moment
  from 0.02 to 1.2 s, half the examples) stopped it, with nothing half-written in ``--out``;
* print no traceback (an exception escaping ``main`` fails the example);
* leave nothing in ``--out`` after an exit 2, and no ``airjet-*`` folder or file in the temporary
  directory after any run;
* never allocate past ``MEMORY_BOUND`` (8 GiB of address space, set with RLIMIT_AS as ``ulimit -v`` does:
  past it an allocation fails, and the failure is a traceback).

A run that passes every check starts real work; a budget (``RUN_BUDGET_S``, SIGALRM) cuts it, and it
counts as "ran". ``--jobs`` is always 1 (worker pools are fuzzed by tests/test_signals.py and
test_executor.py), and ``sweep`` with a scheduler address is not drawn (no network).

``pytest tests/cli/test_cli_fuzz.py -s --hypothesis-profile nightly`` (or ``AIRJET_FUZZ_EXAMPLES=N``) draws the
nightly size, 20,000, instead of CI's 300 (derandomized: the same examples on every machine) and prints the counts.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import shutil
import signal
import tempfile
from collections import Counter
from pathlib import Path

import pytest
from conftest import address_space
from hostile_files import hostile_files, make_valid_files
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from co_sim.cli import build_parser, main

RUN_BUDGET_S = 1.5
#: the address space the fuzzed commands run in (ulimit -v): a size read from a file and trusted meets it
MEMORY_BOUND = 8 * 2**30
OUTCOMES: Counter = Counter()
#: options the fuzzer leaves alone: --out (it is the run's), --jobs (always 1), help, --force (always given)
SKIPPED = {"--out", "--jobs", "-h", "--help", "--force", "--scheduler", "--connect-timeout"}
NUMBERS = ["0", "-1", "1", "2", "0.5", "-0.001", "1e300", "-1e300", "nan", "inf", "-inf", "3", "10", "1000000",
           "2.5", "0x10", "1_000"]
STRINGS = ["", " ", "é✓", "x" * 300, "a=b", "K=1", "K=nan", "=", "--", "-", "🙂"]


class _Budget(Exception):
    """The run passed its checks and started real work: cut."""


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


SUBCOMMANDS = _subcommands()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """(paths, valid files): one valid file of every kind the commands read, and paths that are not files of any."""
    d = tmp_path_factory.mktemp("fuzzfiles")
    valid = make_valid_files(d)
    (d / "garbage.npz").write_bytes(os.urandom(2000))
    (d / "empty").mkdir()
    return [str(p) for p in sorted(d.iterdir())] + [str(d / "missing.npz"), str(d / "no" / "such" / "dir")], valid


#: drawn where a value goes: a file of a kind the commands read, drawn anew (tests/hostile_files.py)
HOSTILE_FILE = "<a hostile file>"


def _option_values(action: argparse.Action, paths: list[str]):
    choices = [str(c) for c in action.choices] if action.choices else []
    pool = choices * 3 + NUMBERS + STRINGS + paths + [HOSTILE_FILE] * 6
    return st.sampled_from(pool)


def _value(draw, action, paths, valid, folder) -> str:
    value = draw(_option_values(action, paths))
    return str(draw(hostile_files(valid, folder))[1]) if value == HOSTILE_FILE else value


@st.composite
def command_lines(draw, paths, valid, folder):
    name = draw(st.sampled_from(sorted(n for n in SUBCOMMANDS if n not in ("sweep",)) + ["sweep"]))
    parser = SUBCOMMANDS[name]
    argv = [name]
    actions = [a for a in parser._actions if not set(a.option_strings) & SKIPPED and a.dest != "help"]
    positionals = [a for a in actions if not a.option_strings]
    options = [a for a in actions if a.option_strings]
    for a in positionals:
        if draw(st.booleans()) or a.nargs not in ("?", "*"):
            argv.append(_value(draw, a, paths, valid, folder))
    for a in draw(st.lists(st.sampled_from(options), max_size=4, unique_by=lambda a: a.dest)) if options else []:
        argv.append(a.option_strings[0])
        if a.nargs == 0:  # a flag
            continue
        count = 1 if a.nargs in (None, "?") else draw(st.integers(1, 3))
        argv += [_value(draw, a, paths, valid, folder) for _ in range(count)]
    if any(a.dest == "jobs" for a in parser._actions):
        argv += ["--jobs", "1"]
    return argv


def _import_everything() -> None:
    """Every module the commands import lazily, imported before the fuzzing: a run cut by the budget (an exception
    raised at any line, which a real process would not survive) must not cut an import in half and leave a
    partially initialized module (python-control's, say) to the examples after it."""
    import importlib
    import pkgutil

    for name in ("control", "matplotlib.pyplot", "scipy.linalg", "scipy.signal", "tqdm", "psutil"):
        importlib.import_module(name)
    for package in ("airjet_ctrl", "co_sim", "airjet_gen"):
        root = importlib.import_module(package)
        for info in pkgutil.walk_packages(root.__path__, f"{package}."):
            if info.name.endswith("__main__"):  # running it is the command itself
                continue
            with contextlib.suppress(ImportError):  # an optional extra (gymnasium, pettingzoo, dask) not installed
                importlib.import_module(info.name)


def _temp_leftovers() -> set:
    """AirJet's folders in TMPDIR, and in this process's scratch root (which itself lives until the exit)."""
    from airjet_ctrl import scratch

    tmp, mine = Path(tempfile.gettempdir()), Path(scratch.root())
    return ({p.name for p in tmp.glob("airjet-*") if p != mine} | {p.name for p in tmp.glob("tmp*airjet*")}
            | {f"{mine.name}/{p.name}" for p in mine.iterdir()})


def _run(argv: list[str], out: Path, stop_after: float | None = None) -> tuple[int, str, str]:
    """``main(argv + --out out)`` in this process, cut after RUN_BUDGET_S: (exit code, stdout, stderr).
    ``stop_after``: a SIGINT to this process that many seconds after the start (Ctrl-C at a drawn moment)."""
    stdout, stderr = io.StringIO(), io.StringIO()
    parser = SUBCOMMANDS[argv[0]]
    takes_out = any("--out" in a.option_strings for a in parser._actions)
    full = [*argv, *(["--out", str(out)] if takes_out else []),
            *(["--force"] if any("--force" in a.option_strings for a in parser._actions) else [])]

    stops = [stop_after] if stop_after is not None and stop_after < RUN_BUDGET_S else []

    def cut(signum, frame):
        if stops:  # the drawn stop: a real SIGINT, which the command handles; the budget runs on
            stops.clear()
            signal.setitimer(signal.ITIMER_REAL, RUN_BUDGET_S)
            os.kill(os.getpid(), signal.SIGINT)
            return
        raise _Budget

    old = signal.signal(signal.SIGALRM, cut)
    old_int = signal.signal(signal.SIGINT, lambda *_: None)  # a stop that lands once main is over is dropped
    cwd = os.getcwd()
    signal.setitimer(signal.ITIMER_REAL, stops[0] if stops else RUN_BUDGET_S)
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                code = main(full)
            except SystemExit as exc:  # argparse's usage errors and --help
                code = exc.code if isinstance(exc.code, int) else 2
    except _Budget:
        code = "ran"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        signal.signal(signal.SIGINT, old_int)
        os.chdir(cwd)  # a cut is an exception at any line: inside fmpy's load it leaves the process in the FMU's folder
    return code, stdout.getvalue(), stderr.getvalue()


def _stop_children() -> None:
    """A run cut by the budget may have started worker processes: they go, with what they held."""
    import psutil

    for child in psutil.Process().children(recursive=True):
        with contextlib.suppress(psutil.Error):
            child.kill()
    psutil.wait_procs(psutil.Process().children(recursive=True), timeout=5)


def _check(argv, code, err, out: Path) -> None:
    assert "Traceback" not in err, (argv, err)
    if code == "ran":
        OUTCOMES["ran past its checks (cut)"] += 1
        return
    assert code in (0, 2, 130, 143), (argv, code, err)
    if code == 130:  # stopped by the drawn SIGINT: one line, and --out holds nothing or a whole committed run
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("airjet") and "stopped by SIGINT" in lines[0], (argv, err)
        left = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
        assert not [n for n in left if n.startswith(".airjet-tmp-")], (argv, left)
    if code == 2:
        lines = err.strip().splitlines()
        # one line of ours, or argparse's usage line(s) and its one error line
        assert len(lines) == 1 or lines[-1].startswith("airjet"), (argv, err)
        assert len(lines) == 1 or lines[0].startswith("usage:"), (argv, err)
        assert not out.exists() or not any(out.iterdir()), (argv, sorted(p.name for p in out.iterdir()))
        OUTCOMES["refused (exit 2)"] += 1
    else:
        OUTCOMES[f"exit {code}"] += 1


#: CI's examples (``--hypothesis-profile nightly`` or AIRJET_FUZZ_EXAMPLES=N for more: tests/conftest.py)
CI_EXAMPLES = 300


@pytest.fixture
def own_tmpdir(tmp_path, monkeypatch):
    """A temporary directory of this test alone (other tests and processes share the machine's): what a run leaves
    there is its own."""
    folder = tmp_path / "tmpdir"
    folder.mkdir()
    monkeypatch.setenv("TMPDIR", str(folder))
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    return folder


@pytest.mark.filterwarnings("ignore")
def test_the_airjet_command_fuzzed_never_tracebacks_leaks_or_leaves_an_out(files, tmp_path, own_tmpdir,
                                                                          fuzz_examples):
    examples = fuzz_examples(CI_EXAMPLES)
    before = _temp_leftovers()
    counter = iter(range(10**9))
    paths, valid = files
    drawn = tmp_path / "drawn"

    @settings(max_examples=examples, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(argv=command_lines(paths, valid, drawn), stop_after=st.none() | st.floats(0.02, 1.2))
    def run(argv, stop_after):
        nonlocal before
        out = tmp_path / f"o{next(counter)}"
        code, _, err = _run(argv, out, stop_after)
        _check(argv, code, err, out)
        shutil.rmtree(drawn, ignore_errors=True)
        if code == "ran":  # cut by SIGALRM, which no command handles: its workers stopped, its leftovers forgiven
            _stop_children()
            before = _temp_leftovers()
            return
        left = _temp_leftovers() - before
        assert not left, (argv, left)

    _import_everything()
    with address_space(MEMORY_BOUND):
        run()
    print(f"\nairjet fuzzed: {sum(OUTCOMES.values())} examples: " + ", ".join(f"{k} {v}" for k, v in OUTCOMES.items()))
    assert OUTCOMES["refused (exit 2)"] > 0
