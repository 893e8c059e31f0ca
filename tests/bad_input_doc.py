"""Write ``docs/BAD_INPUT.md`` from the tests, so the document cannot drift from what the code does.

Usage::

    python tests/bad_input_doc.py            # print the document
    python tests/bad_input_doc.py --write    # write docs/BAD_INPUT.md (``make bad-input-doc``)
    python tests/bad_input_doc.py --check    # exit 1 when docs/BAD_INPUT.md is stale

Every row of the document is a test: a case of a parametrized test (its ``case`` or command
line, and the message pattern the test matches) or a test whose docstring's first line
states the case and the behaviour.  ``tests/test_docs.py`` fails when the file is stale.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "BAD_INPUT.md"

HEADER = """# Bad input: what each entry point gets

Generated from the tests by `python tests/bad_input_doc.py --write` (`make bad-input-doc`);
`tests/test_docs.py` fails when it is stale. Every row is a test: a parametrized case with
the message pattern (a regular expression or a substring) the test matches, or a test whose
first docstring line states the case and the behaviour. None crashes, hangs or overwrites
anything.

## The error kinds (`airjet_ctrl/errors.py`, `co_sim/core/errors.py`)

Every error AirJet raises on purpose is an `AirJetError`, of one kind, and each kind is
also the built-in exception a caller would expect:

| kind | also a | raised when |
|---|---|---|
| `airjet_ctrl.InputError` | `ValueError` | an argument, option or parameter is out of its range or form \
(`co_sim.cli.UsageError` is one) |
| `airjet_ctrl.FileFormatError` | `ValueError` | a file exists but is not what it should be: `LayoutError`, \
`PolicyFileError`, `SweepConfigError`, `co_sim.FMUFileError` (also a `FileNotFoundError`) |
| `co_sim.FMIError` | `RuntimeError` | an FMI function returned an error status; `.function`, `.status` (the FMU's \
own: 2 discard, 3 error, 4 fatal) and `.log` |
| `co_sim.PlantClosedError` | `RuntimeError` | a closed `Plant` is used |

The `airjet` command turns an `AirJetError` into one line and exit code 2; anything else
is a bug and raises with its traceback.
"""

#: (section title, what the section's entry point does with bad input, test files)
SECTIONS = [
    ("The FMU (FMI 2.0 and 3.0)",
     "Each bad call returns an error status and logs a message naming the variable or argument and "
     "the value; the instance survives (`fmi2Reset` or a saved state goes on), and a rejected set "
     "stores none of its values.",
     ["fmu/test_bad_input.py", "fmu/test_plant_hostile.py", "fmu/test_fmi3_instance.py", "fmu/test_fmu_fuzz.py",
      "fmu/test_handles.py", "fmu/test_portable_states.py"]),
    ("The `airjet` command",
     "A bad option value prints one line `airjet CMD: error: ...` naming the option and the expected "
     "form, exits with code 2, prints no traceback and makes no output folder; an existing output is "
     "never overwritten without `--force`.",
     ["cli/test_cli.py", "studies/test_sweep_validation.py", "runs/test_atomic_outputs.py", "test_full_disk.py",
      "test_signals.py", "studies/test_readings.py", "studies/test_sweep_keys.py", "test_left_open.py"]),
    ("Animations (`airjet animate`, `simulate --animate`)",
     "A run folder that is not one of `airjet simulate` (a file missing, a column missing, a command or "
     "detector string of the wrong length) is refused with an `AnimationError` naming the file and line; "
     "a bad option names the option and its range; no file is written and none overwritten without "
     "`--force`.",
     ["studies/test_animate.py"]),
    ("The environments (Gymnasium, PettingZoo)",
     "Actions are checked against the action spaces; calls out of the APIs' order are refused.",
     ["interop/test_envs_strict.py", "interop/test_envs_vector.py", "interop/test_envs_render.py"]),
    ("Files: policies, checkpoints, sweeps, run folders, layouts, thrust maps, FMUs",
     "Each kind of file has one reader, which checks it whole (every size against the bytes the file holds "
     "and the layout it will drive, before anything of that size is allocated) and refuses it with a "
     "`FileFormatError` naming the file and the field; nothing is half-loaded. Next to each reader, one "
     "`why_refused` returns that message (`co_sim.studies.files`), and `airjet check FILE...` prints it.",
     ["studies/test_readers.py", "ctrl/test_policy_files.py", "ctrl/test_learning.py", "fmu/test_layouts.py"]),
    ("Sweeps under faults (a failing run, a killed worker)",
     "No run is lost: a failed batch is run again (each run alone), a lost worker is replaced, and the row "
     "records its attempts.",
     ["interop/test_ecosystem.py"]),
    ("The batched master (`co_sim.core.batch`) and the episode keys",
     "Bad commands and keys are refused with an InputError naming the value, before any instance steps.",
     ["core/test_batch.py"]),
    ("Exported controllers (`airjet export`, `airjet bundle`, the controller FMUs)",
     "A corrupted or foreign policy is refused in one line before `--out` is made; a bad call to a "
     "controller FMU gets an error status and a log message, never a crash.",
     ["interop/test_export.py", "interop/test_learning_fmu.py"]),
]

_EXPECTED_PARAMS = ("message", "match", "error", "expected")
#: files that test more than bad input: only their parametrized cases with a message are rows
_CASES_ONLY = {"fmu/test_layouts.py", "ctrl/test_learning.py", "fmu/test_fmi3_instance.py"}
#: files that test more than bad input: only the tests whose name holds the word are rows
_ONLY_NAMED = {"core/test_batch.py": ("refuse", "saves_as_a_one_run"),
               "interop/test_ecosystem.py": ("killed", "failing"),
               "interop/test_learning_fmu.py": ("refuse", "never_crash")}


class _Collector:
    def __init__(self) -> None:
        self.items = []

    def pytest_collection_modifyitems(self, items) -> None:
        self.items.extend(items)


def _doc_statement(item) -> str | None:
    """The first paragraph of a test's docstring, on one line."""
    doc = getattr(getattr(item, "function", None), "__doc__", None)
    if not doc or not doc.strip():
        return None
    return " ".join(doc.strip().split("\n\n")[0].split())


def _case_of(params: dict, item) -> str:
    if isinstance(params.get("case"), str):
        return params["case"]
    if "argv" in params:
        return "`airjet " + " ".join(str(a) for a in params["argv"]) + "`"
    text = next((v for v in params.values() if isinstance(v, str) and "\n" in v), None)
    if text is not None:  # a file's text (a sweep file): its lines, shortened
        shown = "; ".join(line for line in text.splitlines() if line.strip())
        return "`" + (shown if len(shown) <= 100 else shown[:97] + "...") + "`"
    return item.callspec.id.replace("<lambda>-", "")


def collect() -> dict[str, list[tuple[str, str]]]:
    """Rows per test file, in file order, from pytest's own collection (nothing is run).

    A parametrized test whose cases carry their own expected message gives a row per case;
    any other test gives one row from its docstring ("case: behaviour"), its parameter ids
    listed when it has some; a test without such a docstring documents no case.
    """
    files = [f for _, _, fs in SECTIONS for f in fs if (ROOT / "tests" / f).exists()]
    collector = _Collector()
    with contextlib.redirect_stdout(io.StringIO()):  # pytest's own listing is not the document
        code = pytest.main(["--collect-only", "-q", "-p", "no:cacheprovider", "--no-header",
                            *[str(ROOT / "tests" / f) for f in files]], plugins=[collector])
    if code not in (0, 5):
        raise SystemExit(f"bad_input_doc: collecting the tests failed (pytest exit code {code})")
    rows: dict[str, list[tuple[str, str]]] = {f: [] for f in files}
    grouped: dict[tuple[str, str], list[str]] = {}  # (file, test) -> parameter ids, for one-row tests
    order: list[tuple[str, str, object]] = []
    for item in collector.items:
        name = Path(str(item.path)).resolve().relative_to(ROOT / "tests").as_posix()  # e.g. fmu/test_handles.py
        if name not in rows:
            continue
        params = getattr(getattr(item, "callspec", None), "params", None) or {}
        expected = next((params[k] for k in _EXPECTED_PARAMS if isinstance(params.get(k), str)), None)
        if expected is not None:
            order.append((name, "case", (_case_of(params, item), f"`{expected}`")))
            continue
        key = (name, getattr(item, "originalname", item.name))
        if key not in grouped:
            grouped[key] = []
            order.append((name, "test", (key, item)))
        if params:
            grouped[key].append(_case_of(params, item))
    for name, kind, payload in order:
        if kind == "case":
            row = payload
        else:
            key, item = payload
            doc = _doc_statement(item)
            if name in _ONLY_NAMED and not any(w in key[1] for w in _ONLY_NAMED[name]):
                continue
            if name in _CASES_ONLY or not doc or ": " not in doc:
                continue  # a documented case states "case: behaviour"
            case, _, behaviour = doc.partition(": ")
            if grouped[key]:
                behaviour += f" (cases: {', '.join(grouped[key])})"
            row = (case.strip(), behaviour.strip())
        if row not in rows[name]:
            rows[name].append(row)
    return rows


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def render(rows: dict[str, list[tuple[str, str]]]) -> str:
    out = [HEADER]
    total = 0
    for title, intro, files in SECTIONS:
        present = [f for f in files if rows.get(f)]
        if not present:
            continue
        out += [f"## {title}", "", intro, ""]
        for f in present:
            out += [f"`tests/{f}`:", "", "| case | what happens (message pattern or behaviour) |", "|---|---|"]
            out += [f"| {_cell(case)} | {_cell(expected)} |" for case, expected in rows[f]]
            out.append("")
            total += len(rows[f])
    out.append(f"{total} cases, each a test.")
    out += ["", FUZZER]
    return "\n".join(out) + "\n"


#: what the command's fuzzer checks (tests/cli/test_cli_fuzz.py): beyond the cases above, the classes they stand for
FUZZER = """## Beyond the cases: the fuzzers

A list of cases cannot close a class. Four fuzzers draw hostile input instead, and their properties
hold for every example. The files they draw come from one stock (`tests/hostile_files.py`): one valid
file of every kind the commands read (a policy, a checkpoint, a sweep TOML, a run folder, a layout, a
thrust map, an FMU, a serialized FMU state, a learning FMU's tables file), copied and then kept,
truncated at a drawn byte, with up to eight bytes overwritten, with a word of its text replaced by a
hostile value (nan, -1, 1e300, a string, a list, a table, null, 99999999999), with a field put out of
its range but the file otherwise well-formed and checksummed anew (`OUT_OF_RANGE`: a Q-value of 1e30,
10^12 episodes, a nozzle at 1e300 mm, a speed of 1e300 mm/s, a thrust of 1e300 N, a period of 1e300 s,
K = 1e30 inside a serialized state, a frequency of 2 in a tables file; each refused, tested one by one),
or, for policies and checkpoints, with one field of the record (or of a table in it) replaced by None,
-1, 10^12, nan, a string, a list or a table, or one table replaced by one of another shape or dtype, the
checksum made anew so that only the record's own checks can refuse it.

- **The readers** (`tests/studies/test_readers.py`; 200 examples in CI, 20,000 with `--hypothesis-profile nightly`),
  under an address-space bound of 4 GiB (`ulimit -v`): each file's `why_refused` returns None or one line,
  and nothing but the reader's own error escapes; a file it accepts loads.
- **The `airjet` command** (`tests/cli/test_cli_fuzz.py`, hypothesis, derandomized; 300 examples in CI,
  20,000 with `--hypothesis-profile nightly`), in the fuzzer's process under an address-space
  bound of 8 GiB. Argument lists are drawn from every subcommand's own argparse parser (a new option is
  fuzzed the day it is added): a subcommand, up to four of its options, each with one of its choices, an
  edge number (0, -1, 1e300, nan, inf, 0x10, 1_000), an empty, unicode or 300-character string, a path
  that exists or not, a folder, or a file drawn from the stock. Every run exits 0, or 2 with one line
  (argparse's usage errors: its usage and one error line), prints no traceback, leaves nothing in
  `--out` after an exit 2 and no `airjet-*` file or folder in the temporary directory. Half the examples
  also draw a Ctrl-C (a real SIGINT to the process) 0.02 to 1.2 s after the start: such a run exits 130
  with one line and nothing half-written in `--out` (or finished first). A run that passes every check and
  starts real work is cut after 1.5 s and counted as such; `--jobs` is 1 and no scheduler address is drawn.
- **Stops at any moment** (`tests/test_signals.py`, `test_a_command_stopped_at_any_moment...`): a real
  `airjet` process (simulate, demo, export, bundle, train, table1, compare, reproduce, readings, sweep on
  the local pool and on Dask), each under `ulimit -v` 8 GiB (which its workers inherit: each process has
  the bound) and a temporary directory of its own, gets a terminal's Ctrl-C (SIGINT to its whole process
  group, the workers included) or a SIGTERM to the parent alone at a drawn moment from 0.25 s to 2.5-4 s
  after its start (in the imports, the checks, the workers' start or the work; one moment per command and
  way in CI, `AIRJET_STOP_MOMENTS=N` for N): it exits 0 (done first) or 128 + the signal with one line, no
  traceback, nothing half-written in `--out` (a stopped `train` keeps its checkpoint, a sweep its table),
  no process left and nothing in its temporary directory. A signal in the interpreter's own start, before
  the first line of `co_sim.cli` runs (40 ms idle), is Python's.
- **The FMUs' raw functions** (`tests/fmu/test_fmu_fuzz.py`, `tests/fmu/test_fmu3_fuzz.py`) and **the
  controller FMUs** (`tests/interop/test_controller_fuzz.py`, and `tests/interop/test_learning_fmu.py` for the
  learning one, learning on): hostile call orders, handles, value references and states; a status, never a
  crash."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help=f"write {DOC.relative_to(ROOT)}")
    group.add_argument("--check", action="store_true", help=f"exit 1 when {DOC.relative_to(ROOT)} is stale")
    args = parser.parse_args()
    text = render(collect())
    if args.write:
        tmp = DOC.with_name(DOC.name + ".part")
        tmp.write_text(text)
        tmp.replace(DOC)
    elif args.check:
        if not DOC.is_file() or DOC.read_text() != text:
            print(f"{DOC.relative_to(ROOT)} is stale: run `python tests/bad_input_doc.py --write`", file=sys.stderr)
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
