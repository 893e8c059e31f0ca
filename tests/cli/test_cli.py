"""Smoke tests of the ``airjet`` command."""

from __future__ import annotations

import csv
import subprocess
import sys

import pytest

from co_sim.cli import main


def test_demo_writes_trajectory_and_plot(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--duration", "0.3"]) == 0
    rows = list(csv.reader(open(tmp_path / "trajectory.csv")))
    assert rows[0][:3] == ["t_s", "x_SI", "y_SI"]
    assert len(rows) == 1 + 31
    assert float(rows[-1][0]) == pytest.approx(0.3)
    assert (tmp_path / "demo.png").stat().st_size > 10_000


def test_demo_refuses_to_overwrite_without_force(tmp_path, capsys):
    (tmp_path / "demo.png").write_bytes(b"keep me")
    assert main(["demo", "--out", str(tmp_path), "--duration", "0.1"]) == 2
    assert "demo.png exists" in capsys.readouterr().err
    assert (tmp_path / "demo.png").read_bytes() == b"keep me"
    assert main(["demo", "--out", str(tmp_path), "--duration", "0.1", "--force"]) == 0
    assert (tmp_path / "demo.png").read_bytes() != b"keep me"


def test_bad_option_value_is_one_line_and_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "demo", "--out", str(tmp_path), "--duration", "-1"],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "--duration -1" in r.stderr
    assert not (tmp_path / "trajectory.csv").exists()


@pytest.mark.parametrize("argv,message", [
    (["train", "--task", "stabilization", "--trials", "0", "--no-progress"],
     "--trials: '0': expected a whole number in [1, 1000000] (episodes)"),
    (["train", "--task", "stabilization", "--trials", "1.7", "--no-progress"],
     "--trials: '1.7': expected a whole number in [1, 1000000] (episodes)"),
    (["train", "--task", "conveying", "--lam", "1.5", "--no-progress"], "lam = 1.5: expected a value in [0, 1]"),
    (["train", "--task", "stabilization", "--lam", "0.5", "--no-progress"],
     "--lam 0.5: lambda applies to --algo qlambda only"),
    (["train", "--task", "conveying", "--algo", "q", "--lam", "0.5"],
     "--lam 0.5: lambda applies to --algo qlambda only"),
    (["train", "--task", "stabilization", "--resume", "--no-progress"], "is not the folder of an earlier run"),
    (["train", "--task", "stabilization", "--no-bias"], "--no-bias: only the conveying task starts from a bias"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--perturb", "nan"],
     "--perturb: 'nan': expected finite numbers (no nan or inf)"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--perturb", "0,12"],
     "--perturb 12: expected push times in [0, 10) s"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--seed", "-1"],
     "--seed: '-1': expected a whole number in [0, 9223372036854775807] (a seed)"),
    (["demo", "--duration", "nan"], "--duration: 'nan': expected a finite number"),
    (["--learner-path", "fortran", "table1"], "--learner-path: invalid choice: 'fortran'"),
    (["table1", "--runs", "0"], "--runs and --episodes: expected positive numbers"),
    (["table1", "--jobs", "0"], "--jobs 0: expected a positive number of processes"),
    (["compare", "--jobs", "-1"], "--jobs -1: expected a positive number of processes"),
    (["simulate", "--task", "stabilization", "--controller", "learned"],
     "--policy FILE goes with --controller learned"),
    (["simulate", "--task", "stabilization", "--controller", "learned", "--policy", "missing.npz"],
     "policy file missing.npz does not exist"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--seed", "x"],
     "--seed: 'x': expected a whole number"),
    (["train", "--task", "stabilization", "--seeds", "1", "2", "1"], "--seeds 1 2 1: each seed once"),
    (["train", "--task", "stabilization", "--seeds", "1", "-2"], "--seeds: '-2': expected a whole number"),
    (["train", "--task", "stabilization", "--seed", "1", "--seeds", "2", "3"], "not allowed with argument --seed"),
    (["table1", "--batch", "0"], "--batch: '0': expected a whole number in [1, 1000] (runs per batch)"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--param", "Q=1"],
     "unknown parameter 'Q' of AirJetStrip.fmu; known: Cx, J, K"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--param", "K=-1"],
     "parameter K = -1: expected a finite Real in [0, 1000] (Geometric viscosity coefficient K"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--param", "m=-1"],
     "AirJetStrip.fmu refuses K = 0.00275, m = -1, numerics = 0: [Error] fmi2SetReal: m = -1 must be > 0"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--choice", "numerics=ode45"],
     "--choice numerics='ode45': expected one of switch-located, paper-ode45"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--param", "numerics=2"],
     "--param numerics=2: expected 0 (switch-located) or 1 (paper-ode45), or --choice numerics=NAME"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--param", "numerics=1", "--choice",
      "numerics=switch-located"], "disagree: give one of them"),
    (["readings", "--vary", "fmu.m=1e-6,0"], "--vary fmu.m: AirJetStrip.fmu refuses m = 0: [Error] fmi2SetReal: m = 0 "
                                            "must be > 0"),
    (["readings", "--vary", "beta=2"], "--vary beta = 2.0: expected a number in ]0, 1]"),
    (["train", "--task", "stabilization", "--param", "K"], "--param 'K': expected NAME=VALUE"),
    (["compare", "--param", "K=x"], "--param K=x: value 'x' is not a number"),
    (["table1", "--reading", "K-in-km"], "argument --reading: invalid choice: 'K-in-km'"),
    (["train", "--task", "stabilization", "--choice", "kick_mm_s=-3"], "--choice kick_mm_s=-3: outside [0, 200] mm/s"),
    (["table1", "--choice", "soan_bootstrap=maybe"],
     "--choice soan_bootstrap='maybe': expected one of swung, optimistic"),
    (["compare", "--also-reading", "K-in-km"], "--also-reading 'K-in-km': expected names among weak-damping"),
    (["readings", "--seeds", "0"], "--seeds: '0': expected a whole number in [1, 100]"),
    (["readings", "--jobs", "0"], "--jobs 0: expected a positive number of processes"),
    (["sweep", "examples/sweep.toml", "--batch", "2.5"], "--batch: '2.5': expected a whole number in [1, 1000]"),
    (["export", "pvf", "--as", "c"], "pvf: a built-in controller needs --task"),
    (["export", "dvf", "--task", "conveying", "--as", "pdf"], "argument --as: invalid choice: 'pdf'"),
    (["export", "qlearning", "--as", "fmu"], "qlearning: expected a policy file (.npz of airjet train or airjet "
                                             "table1) or one of pvf, dvf"),
    (["bundle", "--policy", "dvf"], "dvf: a built-in controller needs --task"),
    (["bundle"], "bundle: expected --policy FILE (a policy file or a built-in controller)"),
    (["export", "--as", "c", "--learner", "q"], "--policy, --learner, --choice, --calls, --episodes and --per-cell go "
                                                "with --learning"),
    (["export", "pvf", "--as", "c", "--learning"], "--learning: 'pvf': a learning export takes no positional source"),
    (["export", "--as", "c", "--learning", "--policy", "missing.npz"], "policy file missing.npz does not exist"),
    (["export", "--as", "c", "--learning", "--policy", "p.npz", "--learner", "q"],
     "--policy and --learner: a policy file names its own learner"),
    (["export", "--as", "c", "--learning", "--calls", "0"], "--calls 0: expected a number of recorded period calls"),
    (["export", "--as", "fmu", "--learning", "--calls", "10"], "--calls: the record of the C export's replay harness"),
    (["export", "--as", "c", "--learning", "--episodes", "3"], "--episodes: the episodes of the SSP's reference"),
    (["export", "--as", "fmu", "--learning", "--per-cell"], "--per-cell: the loop of one FMU per cell is an SSP"),
    (["export", "--as", "fmu", "--learning", "--task", "conveying-local"],
     "--task conveying-local: the learning cells are the conveying-local task's, whatever --task says"),
    (["table1", "--choice", "command_delay=2"], "--choice command_delay=2: outside [0, 1] periods"),
    (["table1", "--choice", "command_delay=0.5"], "--choice command_delay=0.5: expected a whole number in [0, 1]"),
    (["train", "--task", "stabilization", "--choice", "decision_rule=sometimes"],
     "--choice decision_rule='sometimes': expected one of every-period, on-change"),
    (["table1", "--choice", "soan_frequency=farsight"],
     "--choice soan_frequency='farsight': expected one of myopic, farsighted"),
    (["table1", "--choice", "soan_swing_threshold=1.5"], "--choice soan_swing_threshold=1.5: outside [0, 1]"),
    (["readings", "--cross"], "--cross: crosses the values of --vary; give at least one --vary"),
    (["readings", "--choice", "soan_evaluation=none"],
     "--choice soan_evaluation='none': expected one of interpolate, swing"),
    (["readings", "--cross", "--vary", "soan_alpha_f=0.01,0.02,0.03,0.04,0.05,0.06,0.07,0.08,0.09,0.1,0.11,0.12,0.13,"
      "0.14,0.15", "--vary", "soan_f0=0.1,0.2,0.3,0.4,0.5,0.6,0.7,0.8,0.9,1.0,0.15,0.25,0.35,0.45"],
     "rows; at most 200"),
    (["games", "--runs", "0"], "--runs: '0': expected a whole number in [1, 100000]"),
    (["games", "--learners", "sarsa"], "argument --learners: invalid choice: 'sarsa'"),
    (["games", "--doc", "missing.md"], "--doc missing.md: cannot read it"),
    (["games", "--jobs", "0"], "--jobs 0: expected a positive number of processes"),
    (["games", "--episodes", "0"], "--episodes: '0': expected a whole number in [1, 1000000]"),
    (["table1", "--eval-episodes", "-1"], "--eval-episodes: '-1': expected a whole number in [0, 10000]"),
    (["readings", "--connect-timeout", "0"], "--connect-timeout: '0': expected seconds in (0, 600]"),
    (["readings", "--connect-timeout", "nan"], "--connect-timeout: 'nan': expected a finite number"),
    (["readings", "--jobs", "two"], "--jobs two: expected a positive number of processes"),
    (["simulate", "--task", "stabilization", "--controller", "pvf", "--y0", "19"],
     "--y0 19.0: expected a position on the strip, in (0, 19) mm"),
    (["simulate", "--task", "conveying", "--controller", "pvf", "--vx0", "-501"],
     "--vx0: expected speeds in [-500, 500] mm/s"),
    # issue 32: refused before --out is made, from the FMU's own numbers (its period, its declared ranges)
    (["demo", "--vx0", "1e300"], "--vx0 1e+300: expected a speed in [-10000, 10000] mm/s (the plant FMU's range"),
    (["demo", "--duration", "0.001"], "--duration 0.001: expected at least one sample period of the plant, 0.01 s"),
    (["simulate", "--task", "conveying", "--controller", "pvf", "--duration", "0.001"],
     "--duration 0.001: expected at least one sample period of the plant, 0.01 s"),
])
def test_cli_bad_values_are_one_line_errors_with_exit_code_2(tmp_path, argv, message):
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", *argv, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert message in r.stderr and "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0, r.stderr
    assert not (tmp_path / "o").exists()  # refused before any output folder is made


@pytest.mark.parametrize("env,argv,message", [
    ({"AIRJET_LEARNER_PATH": "fortran"}, ["table1"],
     "AIRJET_LEARNER_PATH = 'fortran': expected one of c, python, auto"),
    ({"AIRJET_LEARN_LIBRARY": "/nonexistent/libairjet_step.so"}, ["--learner-path", "c", "table1"],
     "/nonexistent/libairjet_step.so: no C learner step"),
])
def test_a_learner_path_that_cannot_run_is_refused_before_the_command_starts(tmp_path, env, argv, message):
    """A bad $AIRJET_LEARNER_PATH, or the C path without its library: one line, exit 2, no --out made."""
    import os

    r = subprocess.run([sys.executable, "-m", "co_sim.cli", *argv, "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, cwd=tmp_path, env={**os.environ, **env})
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert message in r.stderr and "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0, r.stderr
    assert not (tmp_path / "o").exists()


def test_modelica_check_exit_code_follows_the_per_scenario_limits(monkeypatch, capsys):
    """Exit 1 as soon as one scenario is over its own limit, even far below the old blanket 1e-6 m."""
    import numpy as np

    from co_sim import cli
    from co_sim.interop import modelica_check
    from co_sim.interop.modelica_check import SCENARIOS, ScenarioResult

    def results(offset):
        out = []
        for name, sc in SCENARIOS.items():
            t = np.linspace(0, 1, 11)
            ref = np.zeros((11, 3))
            moved = ref.copy()
            moved[5, 0] = sc.max_position_difference * (offset if name == "SingleJet" else 0.5)
            out.append(ScenarioResult(name, t, ref, moved, {}, 0.0, 0.0))
        return out

    monkeypatch.setattr(modelica_check, "check", lambda rtol, atol: results(0.5))
    assert cli.main(["modelica-check"]) == 0
    monkeypatch.setattr(modelica_check, "check", lambda rtol, atol: results(2.0))  # 8e-11 m: over SingleJet's 4e-11
    assert cli.main(["modelica-check"]) == 1
    assert "OVER its limits: SingleJet" in capsys.readouterr().out
    assert cli.main(["modelica-check", "--limit", "1e-6"]) == 0  # an explicit blanket limit still works
    assert cli.main(["modelica-check", "--rtol", "1e-6"]) == 2  # limits measured at 1e-9 only
    assert "pass --limit M" in capsys.readouterr().err


def _temp_leftovers(tmpdir) -> set:
    import glob
    import os

    return set(glob.glob(os.path.join(str(tmpdir), "airjet-*")))


def test_the_machine_refusing_the_fmus_extraction_is_one_line(tmp_path):
    """`airjet demo` under a file-size limit smaller than the FMU's binary: one line naming the FMU and the cause,
    exit 2, no --out, no extraction folder left (it was an OSError traceback, the folders left behind)."""
    import os
    import resource

    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()

    def limit():  # in the child only: 20 KB per file
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "demo", "--out", str(tmp_path / "o")], capture_output=True,
                       text=True, env={**os.environ, "TMPDIR": str(tmpdir)}, preexec_fn=limit)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "cannot be extracted into" in r.stderr, r.stderr
    assert "File too large" in r.stderr
    assert not (tmp_path / "o").exists() and not _temp_leftovers(tmpdir)


def test_an_output_the_machine_refuses_is_one_line_and_leaves_no_out(tmp_path):
    """`airjet simulate` whose outputs meet a file-size limit (the FMU extracts; its trajectory does not fit): one
    line, exit 2, nothing half-written, and the --out this run made removed (it was left empty)."""
    import os
    import resource

    def limit():  # 110 KB per file: above the FMU's largest file (its binary, 99 KB), below the trajectory (136 KB)
        resource.setrlimit(resource.RLIMIT_FSIZE, (110_000, 110_000))

    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "simulate", "--task", "stabilization", "--controller",
                        "pvf", "--y0", "6", "--duration", "10", "--out", str(tmp_path / "o")], capture_output=True,
                       text=True, env=os.environ.copy(), preexec_fn=limit)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "cannot write" in r.stderr, r.stderr
    assert "File too large" in r.stderr and "nothing of this run was kept" in r.stderr
    assert not (tmp_path / "o").exists()  # the --out this run made, empty: removed


def test_games_doc_on_a_binary_file_is_one_line(tmp_path):
    """`airjet games --doc` on a binary file (an FMU): one line, exit 2, no --out (found by tests/cli/test_cli_fuzz.py:
    a UnicodeDecodeError traceback before)."""
    binary = tmp_path / "doc.fmu"
    binary.write_bytes(bytes(range(256)) * 8)
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "games", "--doc", str(binary), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.strip().count("\n") == 0 and "not a UTF-8 text file" in r.stderr
    assert not (tmp_path / "o").exists()


def test_an_error_of_several_lines_as_a_compilers_reaches_stderr_as_one_line(monkeypatch, tmp_path, capsys):
    """ExportError carries the compiler's output (several lines): stderr still gets exactly one line, exit 2."""
    import co_sim.interop.export as export
    from airjet_gen.controllers import ExportError

    def failing(*a, **k):
        raise ExportError("compilation failed:\ngcc -O2 x.c\nx.c:1: error: expected ';'\n")

    monkeypatch.setattr(export, "exportable", failing)
    code = main(["export", "pvf", "--as", "c", "--task", "stabilization", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and err.splitlines() == [
        "airjet export: error: compilation failed: | gcc -O2 x.c | x.c:1: error: expected ';'"], err
    assert not (tmp_path / "o").exists()


def test_a_file_name_with_a_newline_that_the_machine_refuses_is_still_one_line(tmp_path, capsys):
    """a name of 300 characters with a newline in it (the system refuses it: too long): one line, exit 2."""
    code = main(["check", str(tmp_path / ("ab\ncd" + "x" * 300 + ".npz"))])
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err


def test_an_error_a_stop_caused_is_the_stop():
    """an error whose cause is the stop (CPython's RuntimeError from a class's __set_name__, numpy's ImportError):
    the stop, so the command exits 128 + the signal with one line; an error of its own is not."""
    import signal

    from co_sim.cli.command import stop_behind
    from co_sim.runs.stops import Interrupted

    stop = Interrupted(signal.SIGTERM)
    try:
        try:
            raise stop
        except Interrupted as exc:
            raise RuntimeError("Error calling __set_name__") from exc
    except RuntimeError as wrapped:
        assert stop_behind(wrapped) is stop
    assert stop_behind(ValueError("a bug")) is None
