"""Mutation testing of the pure parts (``make mutation``): mutmut over a copy of the tree, survival per module.

The targets (``only_mutate``) and the fast unit tests that must kill their mutants
(``pytest_add_cli_args_test_selection``) are the ``[tool.mutmut]`` section of
``pyproject.toml``: the metrics (``co_sim/core/metrics.py``), the aggregation
(``co_sim/studies/aggregate.py``), the tasks' rewards, ends and crossings (``co_sim/core/tasks.py``)
and the tile coding (``airjet_ctrl/tiles.py``).

mutmut writes its mutated copy (``mutants/``) beside the sources it is run from.  So that
the working tree is never touched (others edit it meanwhile), this script copies the
packages and the tests into a temporary folder, writes there a ``pyproject.toml`` holding
only the mutmut and pytest settings, runs ``mutmut run`` in it, and reads the verdicts
back from mutmut's per-file ``.meta`` records.  The FMUs are not copied: tests that need
one find the working tree's ``build/`` through ``AIRJET_FMU_DIR``.

Usage::

    python tests/mutation/run.py                      # the configured tests
    python tests/mutation/run.py --tests tests/core/test_master.py::test_stabilization_reward_eq12 ...
    python tests/mutation/run.py --show-survivors     # also print each survivor's diff
    python tests/mutation/run.py --keep DIR           # keep the copy (``cd DIR && mutmut show NAME``)

A survivor is a mutant that every selected test passes; a mutant no selected test runs
("no tests") is counted as a survivor too.  Exit status 0 when the run completed.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("airjet_ctrl", "co_sim")
#: verdicts that count as killed (a timeout or a crash is the test run noticing the mutant)
KILLED = {"killed", "timeout", "segfault", "caught by type check"}


def _status(code) -> str:
    """mutmut's verdict for a mutant's exit code (imported here: mutmut is an optional dependency)."""
    from mutmut.stats import status_by_exit_code

    return status_by_exit_code[code]


def _settings() -> dict:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    try:
        return data["tool"]["mutmut"]
    except KeyError:
        sys.exit("pyproject.toml has no [tool.mutmut] section")


def _toml_list(values) -> str:
    return "[" + ", ".join(json.dumps(str(v)) for v in values) + "]"


def prepare(work: Path, targets: list[str], tests: list[str]) -> None:
    """Copy the packages and the tests into ``work`` with a pyproject.toml of mutmut's settings only."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "mutants")
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, work / pkg, ignore=ignore)
    shutil.copytree(ROOT / "tests", work / "tests", ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "mutation"))
    (work / "pyproject.toml").write_text(
        "[tool.mutmut]\n"
        f"source_paths = {_toml_list(PACKAGES)}\n"
        f"only_mutate = {_toml_list(targets)}\n"
        f"pytest_add_cli_args_test_selection = {_toml_list(tests)}\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
        "\n[tool.pytest.ini_options]\n"
        'addopts = "-p no:randomly"\n'
    )


def verdicts(work: Path, targets: list[str]) -> dict[str, dict[str, str]]:
    """mutant name -> verdict, per target file."""
    out = {}
    for path in targets:
        meta = work / "mutants" / (path + ".meta")
        codes = json.loads(meta.read_text())["exit_code_by_key"] if meta.exists() else {}
        out[path] = {name: _status(code) for name, code in codes.items()}
    return out


def report(results: dict[str, dict[str, str]]) -> tuple[int, int]:
    """Print the survival rate per module and the survivors; return (survivors, mutants) over all."""
    print(f"\n{'module':<24} {'mutants':>8} {'killed':>7} {'survived':>9} {'no tests':>9} {'survival':>9}")
    all_surv = all_n = 0
    for path, v in results.items():
        c = Counter(v.values())
        n = len(v)
        surv = sum(k not in KILLED for k in v.values())
        all_surv, all_n = all_surv + surv, all_n + n
        rate = f"{100 * surv / n:.1f} %" if n else "-"
        print(f"{path:<24} {n:>8} {n - surv:>7} {c['survived']:>9} {c['no tests']:>9} {rate:>9}")
    if all_n:
        print(f"{'all':<24} {all_n:>8} {all_n - all_surv:>7} {'':>9} {'':>9} {100 * all_surv / all_n:>7.1f} %")
    for path, v in results.items():
        left = sorted(name for name, k in v.items() if k not in KILLED)
        if left:
            print(f"\nsurvivors in {path}:")
            for name in left:
                print(f"  {name}: {v[name]}")
    return all_surv, all_n


def main(argv: list[str] | None = None) -> int:
    cfg = _settings()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tests", nargs="+", default=cfg.get("pytest_add_cli_args_test_selection", []),
                    help="pytest paths or node ids (default: pyproject's [tool.mutmut] selection)")
    ap.add_argument("--targets", nargs="+", default=cfg.get("only_mutate", []),
                    help="files to mutate (default: pyproject's [tool.mutmut] only_mutate)")
    ap.add_argument("--max-children", type=int, default=os.cpu_count() or 1, help="parallel mutant runs")
    ap.add_argument("--keep", type=Path, help="keep the mutated copy in this (new) folder")
    ap.add_argument("--show-survivors", action="store_true", help="print the diff of every survivor")
    args = ap.parse_args(argv)
    if importlib.util.find_spec("mutmut") is None:
        print("mutmut is not installed: pip install -e '.[mutation]'", file=sys.stderr)
        return 2
    if args.keep:
        args.keep.mkdir(parents=True)
        work = args.keep
    else:
        work = Path(tempfile.mkdtemp(prefix="airjet-mutation-"))
    try:
        prepare(work, args.targets, args.tests)
        env = {**os.environ, "AIRJET_FMU_DIR": os.environ.get("AIRJET_FMU_DIR", str(ROOT / "build")),
               "MPLBACKEND": "Agg", "PYTHONDONTWRITEBYTECODE": "1"}
        env.pop("PYTHONPATH", None)
        run = subprocess.run([sys.executable, "-m", "mutmut", "run", "--max-children", str(args.max_children)],
                             cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             check=False)
        tail = run.stdout.strip().splitlines()[-3:]
        print("mutmut:", *tail, sep="\n  ")
        results = verdicts(work, args.targets)
        if not any(results.values()):
            print(run.stdout[-4000:], file=sys.stderr)
            print("mutmut produced no verdict", file=sys.stderr)
            return 1
        print(f"tests: {' '.join(args.tests)}")
        report(results)
        if args.show_survivors:
            for v in results.values():
                for name in sorted(n for n, k in v.items() if k not in KILLED):
                    diff = subprocess.run([sys.executable, "-m", "mutmut", "show", name], cwd=work, env=env,
                                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, check=False)
                    print(f"\n{diff.stdout.strip()}")
        return 0
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
