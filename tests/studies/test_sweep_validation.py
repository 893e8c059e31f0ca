"""Sweep files checked whole before any run starts; an unreachable --scheduler; sweep sizes bounded."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest
from conftest import ROOT

HEAD = '[sweep]\ntask = "conveying-local"\ncontroller = "q"\n'


@pytest.mark.parametrize("text,message", [
    (HEAD + 'episodes = "ten"\n', "episodes = 'ten': expected a whole number of episodes in [1, 100000]"),
    (HEAD + 'reading = "K-in-km"\n', "reading = 'K-in-km': expected one of weak-damping, strong-damping"),
    (HEAD + "fmu.Q = [1.0]\n", "fmu.Q: unknown parameter 'Q' of AirJetSurface.fmu; known: Cx, J, K"),
    (HEAD + "fmu.K = [2.75e-3, -1.0]\n", "fmu.K: parameter K = -1.0: expected a finite Real in [0, 1000]"),
    (HEAD + "fmu.m = [6.6e-6, 0.0]\n", "AirJetSurface.fmu refuses K = 0.00275, m = 0.0: [Error] fmi2SetReal: m = 0 "
     "must be > 0"),
    (HEAD + 'fmu.K = "big"\n', "fmu.K = 'big': expected a number (or true/false)"),
    (HEAD + "fmu = 3\n", "fmu = 3: expected FMU parameters as fmu.NAME = value"),
    (HEAD + "episodes = 1.7\n", "episodes = 1.7: expected a whole number of episodes"),
    (HEAD + "episodes = [2, 0]\n", "episodes = 0: expected a whole number of episodes"),
    (HEAD + "episodes = true\n", "episodes = True: expected a whole number"),
    (HEAD + "alpha = 5.0\n", "alpha = 5.0: expected a value in ]0, 1]"),
    (HEAD + "gamma = [0.5, 1.0]\n", "gamma = 1.0: expected a value in [0, 1["),
    (HEAD + 'epsilon = "a lot"\n', "epsilon = 'a lot': expected a finite number"),
    (HEAD + "alpha = nan\n", "alpha = nan: expected a finite number"),
    (HEAD + "seed = -1\n", "seed = -1: expected a whole number in [0, 2**63 - 1]"),
    (HEAD + "seed = []\n", "seed = []: an empty list gives no runs"),
    (HEAD + "lambda = 3\n", "unknown key 'lambda' (= 3); known:"),
    (HEAD + '[[run]]\nseed = [1, 2]\n', "[[run]] 1: seed = [1, 2]: expected one value"),
    (HEAD + '[[run]]\nepisodes = 0\n', "[[run]] 1: episodes = 0: expected a whole number"),
    ('[sweeep]\ntask = "conveying"\n', "unknown top-level key(s) sweeep"),
    # every learner's hyper-parameters and every open choice: range, owner, one name
    (HEAD + "beta = 0.01\n", "beta = 0.01 does not apply to controller 'q' (it is a setting of hysteretic)"),
    (HEAD.replace('"q"', '"hysteretic"') + "beta = [0.01, 0.5]\n", "beta = 0.5: expected a value in ]0, alpha] "
     "(alpha = 0.1 in this run, the default)"),
    (HEAD.replace('"q"', '"hysteretic"') + "beta = 0\n", "beta = 0: expected a number in ]0, 1]"),
    (HEAD.replace('"q"', '"hysteretic"') + "alpha = 0.005\n", "the default beta (0.01) = 0.01: expected a value in "
     "]0, alpha] (alpha = 0.005 in this run)"),
    (HEAD.replace('"q"', '"soan"') + "alpha_f = [0.05, 2.0]\n", "alpha_f: soan_alpha_f=2: outside [0.0001, 1]"),
    (HEAD.replace('"q"', '"soan"') + 'soan_bootstrap = "pessimistic"\n',
     "soan_bootstrap: soan_bootstrap='pessimistic': expected one of swung, optimistic"),
    (HEAD.replace('"q"', '"soan"') + "alpha_f = 0.1\nchoice.soan_alpha_f = 0.2\n",
     "alpha_f and choice.soan_alpha_f are the same setting: give one of them"),
    (HEAD + "alpha_f = 0.1\n", "alpha_f = 0.1 does not apply to controller 'q' (it is a setting of soan)"),
    (HEAD + "lam = 0.5\n", "lam = 0.5 does not apply to controller 'q' (it is a setting of qlambda)"),
    ('[sweep]\ntask = "conveying"\ncontroller = "qlambda"\nlam = 1.5\n', "lam = 1.5: expected a value in [0, 1]"),
    ('[sweep]\ntask = "conveying"\ncontroller = "qlambda"\ntrace_threshold = 1\n',
     "trace_threshold = 1.0: expected a value in ]0, 1["),
    ('[sweep]\ntask = "conveying"\ncontroller = "q"\nbias = -1\n', "bias = -1: expected a number in [0, 100]"),
    ('[sweep]\ntask = "stabilization"\ncontroller = "q"\nbias = 1\n', "bias = 1: only the conveying task starts "
     "from a bias"),
    (HEAD + "choice.kick_mm_s = [10, 500]\n", "choice.kick_mm_s: kick_mm_s=500: outside [0, 200] mm/s"),
    (HEAD + "choice.colour = 1\n", "unknown open choice 'choice.colour'; known: choice.stabilization_dy_mm"),
    (HEAD + 'choice.kick_mm_s = "big"\n', "kick_mm_s='big': expected a number in [0, 200] mm/s"),
    (HEAD + "choice.kick_mm_s = 10\n", "choice.kick_mm_s = 10 does not apply to task 'conveying-local' with "
     "controller 'q' (it is used by stabilization)"),
    (HEAD + "choice.soan_alpha_f = [0.01, 0.2]\n", "choice.soan_alpha_f = 0.01 does not apply to task "
     "'conveying-local' with controller 'q' (it is used by conveying-local with soan)"),
    ('[sweep]\ntask = "stabilization"\ncontroller = "pvf"\nchoice.stabilization_dy_mm = 1.0\n',
     "choice.stabilization_dy_mm = 1.0 does not apply to task 'stabilization' with controller 'pvf'"),
    (HEAD + '[[grid]]\ncontroller = "soan"\nalpha_f = [0.1, 0]\n', "[[grid]] 1: alpha_f:"),
    (HEAD + '[[grid]]\ncontroller = "hysteretic"\nalpha_f = 0.1\n',
     "alpha_f = 0.1 does not apply to controller 'hysteretic'"),
    ('grid = 3\n' + HEAD, "grid = 3: expected [[grid]] tables"),
    ('[sweep]\ncontroller = "q"\n', "task missing"),
    (HEAD + "seed = [" + ", ".join(map(str, range(400))) + "]\nepisodes = [" + ", ".join(map(str, range(1, 300)))
     + "]\n", "the grid has 119600 runs; at most 100000"),
])
def test_bad_sweep_values_are_refused_before_any_run(tmp_path, text, message):
    """A sweep file with a value of the wrong type or range, an empty grid, an unknown key or table, or a grid over
    100000 runs: SweepConfigError naming the key, the value and the expected form (no run tried)."""
    from co_sim.studies.sweep import SweepConfigError, load_sweep

    cfg = tmp_path / "s.toml"
    cfg.write_text(text)
    with pytest.raises(SweepConfigError) as info:
        load_sweep(cfg)
    assert message in str(info.value) and str(cfg) in str(info.value)


def test_bad_sweep_value_on_the_command_line_is_one_line_and_makes_no_folder(tmp_path):
    """`airjet sweep` on a file with `episodes = "ten"`: one line naming the key, value and form, exit 2, --out not
    created."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(HEAD + 'episodes = "ten"\n')
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "sweep", str(cfg), "--out", str(tmp_path / "o")],
                       cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "episodes = 'ten'" in r.stderr, r.stderr
    assert not (tmp_path / "o").exists()


def test_learner_hyper_parameters_are_checked_by_the_learners_own_config(tmp_path, monkeypatch):
    """Sweep hyper-parameters go through airjet_ctrl.learners.LearnerConfig's checks (one copy of the ranges)."""
    import co_sim.studies.sweep
    from airjet_ctrl.errors import InputError
    from co_sim.studies.sweep import SweepConfigError, load_sweep

    class Strict:
        def __init__(self, **kw):
            if kw.get("alpha", 0.1) > 0.5:
                raise InputError(f"alpha = {kw['alpha']}: refused by the learners")

    monkeypatch.setattr(co_sim.studies.sweep, "LearnerConfig", Strict)
    cfg = tmp_path / "s.toml"
    cfg.write_text(HEAD + "alpha = 0.6\n")
    with pytest.raises(SweepConfigError, match="refused by the learners"):
        load_sweep(cfg)


def test_unreachable_scheduler_is_one_line_after_the_connect_timeout(tmp_path):
    """`airjet sweep --scheduler` on a closed port of 127.0.0.1 with --connect-timeout 2: one line naming the address
    and the timeout, exit 2, within the timeout (plus start-up)."""
    pytest.importorskip("dask.distributed")
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cfg = tmp_path / "s.toml"
    cfg.write_text(HEAD + "episodes = 1\n")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "sweep", str(cfg), "--out", str(tmp_path / "o"),
                        "--scheduler", f"tcp://127.0.0.1:{port}", "--connect-timeout", "2"],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    took = time.perf_counter() - t0
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert f"--scheduler tcp://127.0.0.1:{port}: no Dask scheduler answered within 2 s" in lines[0]
    assert took < 20, took
