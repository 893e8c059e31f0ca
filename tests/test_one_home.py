"""One home per fact: the period, the plant constants and the action coding each live once.

And the error taxonomy and the closed Plant boundary that go with it.
"""

from __future__ import annotations

import ast
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import fmu_path
from gymnasium import error as gym_error

from airjet_ctrl import (
    CLOSED_ACTION,
    N_ACTIONS,
    VALVE_COMMANDS,
    AirJetError,
    FileFormatError,
    InputError,
    LayoutError,
    PartModel,
    actions_of_valves,
    design_axis_gain,
    valves_of_actions,
)
from airjet_ctrl.learners import LearnerConfig
from airjet_ctrl.tabular import PolicyFileError
from co_sim import FMIError, FMUFileError, Plant, PlantClosedError
from co_sim.cli import UsageError
from co_sim.core.controllers import make_controller
from co_sim.core.master import Simulation
from co_sim.core.tasks import get_task
from co_sim.interop.envs import ClosedEnvironmentError, ResetNeeded
from co_sim.studies.training import TrainConfig

ROOT = Path(__file__).resolve().parent.parent


def _fmu_with_step(tmp_path: Path, step: str | None) -> Path:
    """A copy of the strip FMU whose DefaultExperiment stepSize is ``step`` (None: no stepSize)."""
    src = fmu_path("strip")
    out = tmp_path / f"strip_step_{step}.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                new = "" if step is None else f' stepSize="{step}"'
                text, n = re.subn(r'\sstepSize="[^"]*"', new, text)
                assert n == 1
                data = text.encode()
            zout.writestr(item, data)
    return out


# -- the sample period ---------------------------------------------------------------
def test_the_period_is_the_fmus_default_step(tmp_path):
    with Plant("strip") as p:
        assert p.period == 0.01
    with Plant(_fmu_with_step(tmp_path, "0.02")) as p:
        assert p.period == 0.02
        p.reset(y0=5e-3)
        for _ in range(7):
            p.step(np.zeros(p.layout.n_nozzles))
        assert p.time == 7 * 0.02


def test_the_master_and_the_environment_step_the_fmus_period(tmp_path):
    from co_sim.interop.envs import _Episode

    task = get_task("stabilization")
    with Simulation(task, fmu=str(_fmu_with_step(tmp_path, "0.02"))) as sim:
        ep = sim.run(make_controller("pvf", sim), rng=np.random.default_rng(0), start={"y0": 6.0}, duration=0.5)
        assert len(ep.t) == 26 and ep.t[1] == 0.02 and ep.t[-1] == 25 * 0.02
    env = _Episode("stabilization", None)
    try:
        assert env.period == 0.01 and env.n_max == round(task.max_duration / 0.01)
    finally:
        env.sim.close()


def test_an_fmu_without_a_default_step_is_refused(tmp_path):
    with pytest.raises(FMUFileError, match="stepSize"):
        Plant(_fmu_with_step(tmp_path, None))


def test_the_plant_counts_periods_so_time_stays_on_the_grid():
    """After 1000 periods the plant's time is exactly 10 s (summing 0.01 gives 9.999999999999831)."""
    with Simulation(get_task("stabilization"), {"failure_probability": 0.0}) as sim:
        sim.run(make_controller("pvf", sim), rng=np.random.default_rng(1), start={"y0": 9.5}, duration=10.0)
        assert sim.plant.time == 10.0
    assert sum([0.01] * 1000) != 10.0  # what the old loop did


# -- the plant's constants in force ---------------------------------------------------
def test_parameters_in_force_are_read_from_the_fmu():
    with Plant("strip", {"m": 1.3e-5}) as p:
        assert p.parameter("m") == 1.3e-5            # before initialization: the value to be set
        assert p.parameter("K") == pytest.approx(2.75e-3)  # the FMU's start value
        p.reset(K=5e-3)
        assert (p.parameter("m"), p.parameter("K")) == (1.3e-5, 5e-3)  # read back from the FMU
        with pytest.raises(InputError, match="unknown parameter 'mass'"):
            p.parameter("mass")


def test_the_dynamic_vector_field_is_designed_on_the_plant_in_force():
    task = get_task("stabilization")
    gains = {}
    for m in (6.6e-6, 2 * 6.6e-6):
        with Simulation(task, {"m": m, "K": 1e-3}) as sim:
            ctl = make_controller("dvf", sim)
            K, _ = design_axis_gain(m, 1e-3 * 1.81e-5, 0.01, 1e-4, 2e-2, 5e-6)
            assert (ctl.law_y.k_p, ctl.law_y.k_v) == (K[0], K[1])
            assert ctl.c == 1e-3 * 1.81e-5
            gains[m] = ctl.law_y.k_p
    assert gains[6.6e-6] != gains[2 * 6.6e-6]


def test_part_model_refuses_non_physical_constants():
    with pytest.raises(InputError, match=r"PartModel.m = -1"):
        PartModel(-1.0, 1e-8, 0.01)
    with pytest.raises(InputError, match="missing plant parameter 'eta'"):
        PartModel.from_parameters({"m": 1.0, "K": 1.0}, 0.01)


def test_the_identification_uses_the_plants_jet_speed():
    from co_sim.core.identify import identify_thrust_map

    slow = identify_thrust_map("strip", {"v_jet": 2.75}, along_mm=2.0, lateral_mm=0.4, step_mm=0.4)
    fast = identify_thrust_map("strip", {}, along_mm=2.0, lateral_mm=0.4, step_mm=0.4)
    # eq. (1): thrust ~ v^2 for a part at rest, so half the jet speed (eq. 3's d >= 0 branch) gives a
    # quarter of the force; offsets in a counter-jet (d < 0, v_counter unchanged) keep theirs
    big = np.abs(fast.force) > 1e-3 * np.abs(fast.force).max()
    ratio = slow.force[big] / fast.force[big]
    jet = np.isclose(ratio, 0.25, rtol=1e-9)
    assert jet.sum() > big.sum() // 2 and np.allclose(ratio[~jet], 1.0, rtol=1e-9)


def test_set_valves_and_thrust_without_stepping():
    with Plant("strip", {"lock_x": True, "lock_y": True, "lock_theta": True, "failure_probability": 0.0}) as p:
        p.reset(y0=5e-3)
        closed = p.thrust()
        assert np.array_equal(closed, np.zeros(3))
        p.set_valves(np.ones(p.layout.n_nozzles))
        assert np.linalg.norm(p.thrust()[:2]) > 0 and p.time == 0.0


# -- the action coding -------------------------------------------------------------------
def test_the_action_coding_is_one_table():
    assert VALVE_COMMANDS.tolist() == [-1, 0, 1] and N_ACTIONS == 3 and VALVE_COMMANDS[CLOSED_ACTION] == 0
    v = np.array([-1, 0, 1, 1, 0], dtype=np.int8)
    assert np.array_equal(valves_of_actions(actions_of_valves(v)), v)
    with pytest.raises(InputError, match=r"valves: expected commands in \{-1, 0, 1\}, got \[0, 2\]"):
        actions_of_valves(np.array([0, 2]))


def test_no_module_types_the_coding_again():
    """The literal [-1, 0, 1] table lives in airjet_ctrl/controller.py alone."""
    pattern = re.compile(r"\[\s*-1\s*,\s*0\s*,\s*1\s*\]\s*,\s*dtype|\[\s*0\s*,\s*1\s*,\s*-1\s*\]\s*,\s*dtype")
    hits = [str(f.relative_to(ROOT)) for d in ("airjet_ctrl", "co_sim") for f in (ROOT / d).rglob("*.py")
            if pattern.search(f.read_text())]
    assert hits == ["airjet_ctrl/controller.py"]


def _code_constants(name: str) -> list[tuple[int, object]]:
    """(line, value) of every constant in a module's code, docstrings left out."""
    tree = ast.parse((ROOT / name).read_text())
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and n.body
                  and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    return [(n.lineno, n.value) for n in ast.walk(tree) if isinstance(n, ast.Constant) and id(n) not in docstrings]


@pytest.mark.parametrize("name", ["co_sim/core/master.py", "co_sim/interop/envs.py", "co_sim/core/controllers.py"])
def test_no_stepping_module_types_the_period(name):
    assert [line for line, value in _code_constants(name) if value == 0.01] == []


#: every Python source of the house, the benchmarks' included
SOURCES = sorted(p for d in ("airjet_ctrl", "co_sim", "fmu_build", "benchmarks") for p in (ROOT / d).rglob("*.py")
                 if "mutation" not in p.parts)
#: every C source and header of the house
C_SOURCES = sorted(p for d in ("fmu_build/src", "airjet_gen/controller_src", "benchmarks")
                   for ext in ("*.c", "*.h") for p in (ROOT / d).glob(ext))


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT))


def test_the_period_is_typed_once_in_the_generator_and_read_once():
    """The value 0.01 is typed in airjet_gen/variables.py (SAMPLE_PERIOD) and nowhere else of the generator; a
    model description's stepSize is read by co_sim.core.fmu_files.checked_period alone (fmu-info only shows it)."""
    typed = [f"{_rel(p)}:{line}" for p in (ROOT / "airjet_gen").glob("*.py")
             for line, value in _code_constants(_rel(p)) if value == 0.01]
    assert typed == ["airjet_gen/variables.py:93"] or (
        len(typed) == 1 and typed[0].startswith("airjet_gen/variables.py:")), typed
    readers = set()
    for path in SOURCES:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr == "stepSize":
                readers.add(_rel(path))
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "getattr" and len(node.args) > 1 \
                    and isinstance(node.args[1], ast.Constant) and node.args[1].value == "stepSize":
                readers.add(_rel(path))
    assert readers == {"co_sim/core/fmu_files.py", "co_sim/interop/fmu_info.py"}, readers


def test_no_c_source_types_the_period():
    """The C harnesses and the FMUs' C take the period from AIRJET_SAMPLE_PERIOD (generated into the plant's
    configuration header, given to the harnesses by benchmarks/harnesses.py) or from the model's own variables."""
    number = re.compile(r"(?<![\w.])0\.01(?![\d])")
    hits = []
    for path in C_SOURCES:
        code = re.sub(r"/\*.*?\*/|//[^\n]*", "", path.read_text(encoding="utf-8"), flags=re.S)
        hits += [f"{_rel(path)}:{i + 1}" for i, line in enumerate(code.splitlines()) if number.search(line)]
    assert hits == []


def test_the_modelica_examples_run_at_the_fmus_period():
    """Each Modelica example's experiment Interval is the FMU's sample period (modelica-check compares them)."""
    from co_sim.core.plant import fmu_period

    intervals = {p.name: float(re.search(r"Interval\s*=\s*([0-9.eE+-]+)", p.read_text()).group(1))
                 for p in (ROOT / "modelica" / "AirJet" / "Examples").glob("*.mo") if "Interval" in p.read_text()}
    assert intervals and set(intervals.values()) == {fmu_period("strip")}, intervals


def _tuples_of(values, near: str = "") -> list[str]:
    """Where the tuple literal ``values`` is typed in the Python sources (on a line that says ``near``, or one of the
    two lines above it)."""
    want, out = tuple(values), []
    for p in SOURCES:
        text = p.read_text(encoding="utf-8")
        lines = text.splitlines()
        out += [f"{_rel(p)}:{n.lineno}" for n in ast.walk(ast.parse(text))
                if isinstance(n, ast.Tuple) and all(isinstance(e, ast.Constant) for e in n.elts)
                and tuple(e.value for e in n.elts) == want
                and near in " ".join(lines[max(0, n.lineno - 3):n.lineno])]
    return out


def test_the_command_delays_are_typed_once():
    """COMMAND_DELAYS (airjet_ctrl/controller.py) is the one list; the batched master's narrower set is derived from
    it, and so are the readings' range and the policy files' check."""
    from airjet_ctrl.controller import COMMAND_DELAYS
    from co_sim.core import master
    from co_sim.studies.readings import CHOICES

    assert [h.split(":")[0] for h in _tuples_of(COMMAND_DELAYS, "DELAY")] == ["airjet_ctrl/controller.py"]
    for other in ((0, 1), (0, 1, 2), (0, 1, 2, 3)):  # a set of delays typed beside its use
        assert _tuples_of(other, "delay") == [], other
    assert set(master.COMMAND_DELAYS) <= set(COMMAND_DELAYS) and master.SINGLE_RUN_DELAYS == COMMAND_DELAYS
    choice = CHOICES["command_delay"]
    assert (choice.low, choice.high) == (min(master.COMMAND_DELAYS), max(master.COMMAND_DELAYS))


def test_every_reading_choice_takes_its_values_from_their_owner():
    """The open choices of SOaN and the decision rule list the values their owners define (SOAN_PARTS, DECISION_RULES),
    and those tuples are typed in the owner alone."""
    from airjet_ctrl.learners import SOAN_PARTS, SOaNRule
    from airjet_ctrl.local import DECISION_RULES
    from co_sim.studies.readings import CHOICES

    choice_of = {"target": "soan_bootstrap"}  # the choice's name says what the part does
    for part, values in SOAN_PARTS.items():
        choice = CHOICES[choice_of.get(part, f"soan_{part}")]
        assert choice.options == values and choice.default == getattr(SOaNRule(), part), part
        assert [h.split(":")[0] for h in _tuples_of(values)] == ["airjet_ctrl/learners.py"], (part, _tuples_of(values))
    assert CHOICES["decision_rule"].options == DECISION_RULES
    assert [h.split(":")[0] for h in _tuples_of(DECISION_RULES)] == ["airjet_ctrl/local.py"]


@pytest.mark.parametrize("name", ["co_sim/core/master.py", "co_sim/interop/envs.py", "co_sim/core/controllers.py",
                                  "co_sim/studies/training.py", "airjet_ctrl/dynamic_vf.py"])
def test_no_controller_module_types_appendix_a(name):
    """m = 6.6e-6 kg, K = 2.75 mm, eta = 1.81e-5: read from the FMU, typed nowhere else."""
    assert [line for line, value in _code_constants(name) if value in (6.6e-6, 2.75e-3, 1.81e-5)] == []


# -- the Plant boundary --------------------------------------------------------------------
@pytest.mark.parametrize("module", ["core/master", "core/identify", "interop/envs", "core/controllers",
                                    "studies/training", "core/tasks", "studies/compare", "studies/table1",
                                    "studies/sweep", "cli/__init__"])
def test_no_fmi_name_or_fmpy_internal_outside_the_plant(module):
    tree = ast.parse((ROOT / "co_sim" / f"{module}.py").read_text())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
            found += [n for n in names if n.startswith("fmpy")]
        elif isinstance(node, ast.Attribute) and node.attr in ("call", "vr", "_fmu", "_raw", "_functions", "dll"):
            found.append(node.attr)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and re.match(r"fmi2[A-Z]", node.value):
            if not node.value.count(" "):  # a docstring may name FMI functions in prose
                found.append(node.value)
    assert found == []


# -- the error taxonomy --------------------------------------------------------------------------
@pytest.mark.parametrize("kind,builtin", [(InputError, ValueError), (FileFormatError, ValueError),
                                          (LayoutError, FileFormatError), (PolicyFileError, FileFormatError),
                                          (FMUFileError, FileNotFoundError), (FMUFileError, FileFormatError),
                                          (FMIError, RuntimeError), (PlantClosedError, RuntimeError),
                                          (UsageError, InputError), (ResetNeeded, gym_error.ResetNeeded),
                                          (ClosedEnvironmentError, gym_error.ClosedEnvironmentError)])
def test_every_kind_is_an_airjet_error_and_its_builtin(kind, builtin):
    assert issubclass(kind, AirJetError) and issubclass(kind, builtin)


@pytest.mark.parametrize("raise_it,kind", [
    (lambda: Plant("strip", {"no_such": 1}), InputError),
    (lambda: Plant("strip").reset(seed=0.5), InputError),
    (lambda: get_task("juggling"), InputError),
    (lambda: TrainConfig.paper("juggling"), InputError),
    (lambda: LearnerConfig(alpha=2.0), InputError),
    (lambda: Plant("nowhere.fmu"), FMUFileError),
])
def test_the_code_raises_the_kinds(raise_it, kind):
    with pytest.raises(kind):
        raise_it()


def test_the_cli_reports_airjet_errors_in_one_line_and_lets_bugs_raise(monkeypatch, capsys, tmp_path):
    from co_sim import cli

    def bad_input(args):
        raise InputError("--y0 99: expected a position on the strip")

    def bug(args):
        raise ZeroDivisionError("a bug")

    argv = ["simulate", "--task", "stabilization", "--controller", "pvf", "--out", str(tmp_path)]
    monkeypatch.setattr(cli.loop, "run_simulate", bad_input)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.strip() == "airjet simulate: error: --y0 99: expected a position on the strip"
    monkeypatch.setattr(cli.loop, "run_simulate", bug)
    with pytest.raises(ZeroDivisionError):  # not swallowed into an exit code 2
        cli.main(argv)
    monkeypatch.setattr(cli.loop, "run_simulate", lambda args: int("not a number"))
    with pytest.raises(ValueError):  # a plain ValueError is a bug too
        cli.main(argv)
