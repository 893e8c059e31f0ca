"""The exported FMUs by the standard, as the plant is (issue 40): their logging rule and their FMU states' mode.

- Logging: the plant's rule (fmu_build/src/instance.c, aj_log). FMI 3.0 logs nothing with logging off (2.3.1:
  "any logging is disabled"), errors included: fmusim starts FMUs so and got "[Error] fmi3FreeFMUState" from the
  learning FMU. FMI 2.0 logs errors even then (2.1.3: they are not debug output). The status codes report the
  errors either way.
- FMU states hold the FMU's mode: restored into a fresh instance, a state saved in step mode steps on (fmusim's
  `fmi2DoStep ... not allowed in state Instantiated` before); a state saved before initialization takes a
  stepping instance back there.
"""

from __future__ import annotations

import ctypes
import subprocess
import sys

import pytest
from conftest import ROOT
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave

from co_sim.core.plant import fmu_layout
from co_sim.interop import cells
from co_sim.studies.readings import DEFAULT_READING, READINGS
from co_sim.studies.training import make_local_controller

READING = READINGS[DEFAULT_READING]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The SOaN surface's learning FMU in FMI 2.0 and 3.0, and the static field's controller FMU in FMI 3.0."""
    tmp = tmp_path_factory.mktemp("standard")
    ctl = make_local_controller("soan", fmu_layout("surface"), choices=READING.choices)
    out = {"learning2": cells.build_learning_fmu(tmp / "l2.fmu", ctl, READING, continues=False),
           "learning3": cells.build_learning_fmu(tmp / "l3.fmu", ctl, READING, continues=False,
                                                 kind="AirJetLearningController3")}
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "pvf", "--task", "stabilization", "--as", "fmu",
                        "--out", str(tmp / "ctl")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    out["controller3"] = tmp / "ctl" / "fmi3" / "AirJetController.fmu"
    for kind, name in (("AirJetLearningCell3", "cell3"), ("AirJetReward3", "reward3")):
        out[name] = cells.build_learning_fmu(tmp / f"{name}.fmu", ctl, READING, continues=False, kind=kind)
    return out, tmp


class Log3:
    """An FMI 3.0 logMessage callback that keeps what it is given."""

    def __init__(self):
        self.messages = []

        def log(env, status, category, message):
            self.messages.append((status, message.decode() if message else ""))
        self.callback = log


def slave3(fmu, folder, name, logging_on: bool, log: Log3, init: bool = True) -> FMU3Slave:
    md = read_model_description(str(fmu), validate=False)
    s = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate(loggingOn=logging_on, logMessage=log.callback)
    if init:
        s.enterInitializationMode(startTime=0.0)
        s.exitInitializationMode()
    return s


@pytest.mark.parametrize("kind", ["learning3", "controller3", "cell3", "reward3"])
def test_fmi3_exported_fmus_log_nothing_with_logging_off_and_still_report_the_error(fmus, kind, tmp_path):
    paths, _ = fmus
    folder = extract(str(paths[kind]), unzipdir=str(tmp_path / "x"))
    for logging_on in (False, True):
        log = Log3()
        s = slave3(paths[kind], folder, f"i{int(logging_on)}", logging_on, log)
        with pytest.raises(FMICallException) as info:
            s.doStep(0.0, 0.0)  # refused: a step of no length
        assert info.value.status == 3  # fmi3Error
        if logging_on:
            assert any("communicationStepSize must be > 0" in m for _, m in log.messages), log.messages
        else:
            assert log.messages == []
        s.freeInstance()


def test_fmi3_learning_fmu_refuses_another_fmus_state_silently_with_logging_off(fmus, tmp_path):
    """fmusim's case: fmi3FreeFMUState of a state this FMU does not know, logging off: fmi3Error, no message."""
    paths, _ = fmus
    folder = extract(str(paths["learning3"]), unzipdir=str(tmp_path / "x"))
    log = Log3()
    s = slave3(paths["learning3"], folder, "a", False, log)
    with pytest.raises(FMICallException) as info:
        s.freeFMUState(ctypes.c_void_p(12345))  # a pointer the FMU never gave: looked up, not followed
    assert info.value.status == 3
    assert log.messages == []
    s.freeInstance()


def _callbacks2(messages: list):
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, category, message, *args:
                                       messages.append((status, message.decode())))
    cb.allocateMemory, cb.freeMemory = defaultCallbacks.allocateMemory, defaultCallbacks.freeMemory
    return cb


def test_fmi2_learning_fmu_logs_errors_with_logging_off_as_the_plant(fmus, tmp_path):
    paths, _ = fmus
    fmu = paths["learning2"]
    md = read_model_description(str(fmu), validate=False)
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    messages: list = []
    cb = _callbacks2(messages)
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="a")
    s.instantiate(callbacks=cb, loggingOn=False)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(FMICallException):
        s.doStep(0.0, 0.0)
    # the shell logs ("%s", message): ctypes does not see the variadic part, the status tells the error
    assert [status for status, _ in messages] == [3]
    s.terminate()
    s.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_a_restored_state_puts_the_learning_fmu_back_in_its_mode(fmus, version, tmp_path):
    paths, _ = fmus
    fmu = paths[f"learning{version}"]
    md = read_model_description(str(fmu), validate=False)
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    messages: list = []
    log = Log3()

    def make(name, init):
        if version == 3:
            return slave3(fmu, folder, name, True, log, init=init)
        s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate(callbacks=_callbacks2(messages), loggingOn=True)
        if init:
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
        return s

    get = (lambda s: s.getFMUState()) if version == 3 else (lambda s: s.getFMUstate())
    put = (lambda s, st: s.setFMUState(st)) if version == 3 else (lambda s, st: s.setFMUstate(st))
    free = (lambda s, st: s.freeFMUState(st)) if version == 3 else (lambda s, st: s.freeFMUstate(st))
    stepping = make("stepping", True)
    for k in range(3):
        stepping.doStep(k * 0.01, 0.01)
    saved = get(stepping)
    fresh = make("fresh", False)  # instantiated only
    put(fresh, saved)
    fresh.doStep(0.03, 0.01)  # in step mode, as the state was saved
    before = make("before", False)
    early = get(before)  # saved in the instantiated mode
    put(stepping, early)
    with pytest.raises(FMICallException):
        stepping.doStep(0.03, 0.01)  # back in the instantiated mode: no step
    if version == 3:
        assert any("not allowed in state Instantiated" in m for _, m in log.messages), log.messages
    else:
        assert 3 in [status for status, _ in messages]
    free(stepping, saved)
    free(before, early)
    for s in (stepping, fresh, before):
        s.freeInstance()


OMS = "{https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd}"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"


def _oms_master(ssp) -> list:
    """The fixed-step masters OMSimulator reads from the SSP's system (its vendor annotation, well-formed XML)."""
    import xml.etree.ElementTree as ET
    import zipfile

    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))  # raises on XML that is not well-formed
    system = root.find(f"{SSD}System")
    assert [child.tag for child in system][-1] == f"{SSD}Annotations"  # last, as the SSD schema orders a system
    return [m.attrib for a in system.findall(f"{SSD}Annotations/{SSC}Annotation[@type='org.openmodelica']")
            for m in a.findall(f"{OMS}Annotations/{OMS}SimulationInformation/{OMS}FixedStepMaster")]


def test_every_ssp_carries_omsimulators_system_annotation(fmus, tmp_path):
    """OMSimulator's command line reads a system's type from its vendor annotation and aborts without it
    (`[NewSystem] internal error`, rc 134): the closed loop's, the learning loop's and the per-cell SSPs carry a
    fixed-step master at the plant's period."""
    paths, tmp = fmus
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "pvf", "--task", "stabilization", "--as", "ssp",
                        "--out", str(tmp_path / "loop")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    ctl = make_local_controller("soan", fmu_layout("surface"), choices=READING.choices)
    cell = cells.build_learning_fmu(tmp_path / "AirJetLearningCell.fmu", ctl, READING, continues=False,
                                    kind="AirJetLearningCell")
    reward = cells.build_learning_fmu(tmp_path / "AirJetReward.fmu", ctl, READING, continues=False, kind="AirJetReward")
    for ssp in (tmp_path / "loop" / "AirJetClosedLoop.ssp", cells.learning_ssp(tmp_path / "l.ssp", paths["learning2"],
                                                                               READING),
                cells.per_cell_ssp(tmp_path / "c.ssp", cell, reward, READING)):
        assert _oms_master(ssp) == [{"description": "oms-ma", "stepSize": "0.01", "relativeTolerance": "0.0001"}], ssp


def test_the_learning_export_names_each_file_with_its_folder_and_fmi_version(tmp_path):
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "--as", "fmu", "--learning", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("AirJetLearningController.fmu (FMI 2.0), fmi3/AirJetLearningController.fmu "
                                     "(FMI 3.0)"), r.stdout
    assert (tmp_path / "o" / "fmi3" / "AirJetLearningController.fmu").is_file()


# -- a period is time ---------------------------------------------------------------------------------------------

PERIOD = 0.01


def random_cuts(seed: int):
    """splits(k) for the drivers: each period cut into 1 to 3 sub-steps at random points (fractions summing to 1)."""
    import numpy as np

    rng = np.random.default_rng(seed)

    def cut(k):
        n = int(rng.integers(1, 4))
        return list(np.diff(np.concatenate([[0.0], np.sort(rng.random(n - 1)), [1.0]])))
    return cut


def _learning_slave(fmu, folder, version, name):
    md = read_model_description(str(fmu), validate=False)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if version == 3:
        s = slave3(fmu, folder, name, False, Log3())
    else:
        s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate(callbacks=_callbacks2([]))
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
    return s, vr


def _drive_learning(fmu, folder, version, splits, periods=100, seed=3):
    """Per-period valves of the surface's learning FMU: the inputs (detectors, x, y) set on the grid only, each
    period stepped in the sub-steps ``splits(k)`` gives (fractions of the period summing to 1)."""
    import math

    import numpy as np

    s, vr = _learning_slave(fmu, folder, version, f"run{seed}")
    rng = np.random.default_rng(seed)
    out, t = [], 0.0
    for k in range(periods):
        bits = [bool(b) for b in rng.random(100) < 0.2]
        xy = [0.0075 + 0.001 * math.sin(k), 0.0075]
        if version == 3:
            s.setBoolean([vr["sensor"]], bits)
            s.setFloat64([vr["x"], vr["y"]], xy)
        else:
            s.setBoolean([vr[f"sensor[{j + 1}]"] for j in range(100)], bits)
            s.setReal([vr["x"], vr["y"]], xy)
        for f in splits(k):
            s.doStep(t, f * PERIOD)
            t += f * PERIOD
        t = (k + 1) * PERIOD  # the master lands on the grid
        if version == 3:
            out.append(list(s.getInt8([vr["valve"]], nValues=96)))
        else:
            out.append(list(s.getInteger([vr[f"valve[{i + 1}]"] for i in range(96)])))
    s.freeInstance()
    return out


@pytest.mark.parametrize("version", [2, 3])
def test_a_learning_fmu_stepped_off_the_grid_gives_the_on_grid_commands_bit_for_bit(fmus, version, tmp_path):
    """fmusim and fmpy split steps at an input table's times: 100 periods, each cut into 1 to 3 sub-steps at random
    points, the inputs changing on the grid only: the same commands every period as one step per period (before
    issue 40 each call was a period: 116 calls, 440 of 9,696 valve values differed)."""

    paths, _ = fmus
    fmu = paths[f"learning{version}"]
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    cut = random_cuts(11)

    on_grid = _drive_learning(fmu, folder, version, lambda k: [1.0])
    off_grid = _drive_learning(fmu, folder, version, cut)
    assert any(any(v != 0 for v in row) for row in on_grid)  # the cells command valves
    assert off_grid == on_grid


@pytest.mark.parametrize("version", [2, 3])
def test_a_step_over_several_periods_runs_each_period_in_order(fmus, version, tmp_path):
    """One step of 3 periods (the inputs held over them, as a master that steps over them holds them) gives the
    commands of three steps of one period with the same inputs, and learns as they do."""
    import math

    import numpy as np

    paths, _ = fmus
    fmu = paths[f"learning{version}"]
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))

    def run(one_step: bool):
        s, vr = _learning_slave(fmu, folder, version, f"r{int(one_step)}")
        rng = np.random.default_rng(5)
        out = []
        for j in range(20):
            bits = [bool(b) for b in rng.random(100) < 0.2]
            xy = [0.0075 + 0.001 * math.sin(j), 0.0075]
            if version == 3:
                s.setBoolean([vr["sensor"]], bits)
                s.setFloat64([vr["x"], vr["y"]], xy)
            else:
                s.setBoolean([vr[f"sensor[{i + 1}]"] for i in range(100)], bits)
                s.setReal([vr["x"], vr["y"]], xy)
            if one_step:
                s.doStep(3 * j * PERIOD, 3 * PERIOD)
            else:
                for m in range(3):
                    s.doStep((3 * j + m) * PERIOD, PERIOD)
            if version == 3:
                out.append(list(s.getInt8([vr["valve"]], nValues=96)))
            else:
                out.append(list(s.getInteger([vr[f"valve[{i + 1}]"] for i in range(96)])))
        s.freeInstance()
        return out

    assert run(True) == run(False)


@pytest.fixture(scope="module")
def dvf_fmus(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dvf")
    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "dvf", "--task", "stabilization", "--as", "fmu",
                        "--out", str(tmp / "o")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return {2: tmp / "o" / "AirJetController.fmu", 3: tmp / "o" / "fmi3" / "AirJetController.fmu"}


def _drive_controller(fmu, folder, version, splits, periods=100):
    """Per-period valves of a controller FMU reading the state: a damped swing about y_g fed on the grid only."""
    import math

    md = read_model_description(str(fmu), validate=False)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    if version == 3:
        s = slave3(fmu, folder, "c", False, Log3())
        n = next(int(d.start) for v in md.modelVariables if v.name == "valve" for d in v.dimensions)
    else:
        s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="c")
        s.instantiate(callbacks=_callbacks2([]))
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        n = sum(v.name.startswith("valve[") for v in md.modelVariables)
    out, names = [], ("x", "y", "theta", "vx", "vy", "omega")
    for k in range(periods):
        t = k * PERIOD
        state = [1e-3, 9.5e-3 + 2e-3 * math.exp(-t) * math.cos(9 * t), 0.0, 0.0,
                 -2e-3 * math.exp(-t) * 9 * math.sin(9 * t), 0.0]
        (s.setFloat64 if version == 3 else s.setReal)([vr[x] for x in names], state)
        for f in splits(k):
            s.doStep(t, f * PERIOD)
            t += f * PERIOD
        out.append(list(s.getInt8([vr["valve"]], nValues=n)) if version == 3 else
                   list(s.getInteger([vr[f"valve[{i + 1}]"] for i in range(n)])))
    s.freeInstance()
    return out


@pytest.mark.parametrize("version", [2, 3])
def test_a_controller_fmu_stepped_off_the_grid_gives_the_on_grid_commands_bit_for_bit(dvf_fmus, version, tmp_path):

    fmu = dvf_fmus[version]
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    cut = random_cuts(13)

    on_grid = _drive_controller(fmu, folder, version, lambda k: [1.0])
    off_grid = _drive_controller(fmu, folder, version, cut)
    assert len({tuple(r) for r in on_grid}) > 3  # the commands follow the state
    assert off_grid == on_grid
    # two periods in one step: both instants run, in order (the first is not a sample: closed; the second samples
    # the inputs held from the step's start), where one step counted as one period left the valves closed
    assert on_grid[0] == [0] * len(on_grid[0])
    held = _drive_controller(fmu, folder, version, lambda k: [2.0] if k % 2 == 0 else [], periods=2)
    assert held[0] != [0] * len(on_grid[0])


def _drive(fmu, folder, inputs, outputs, splits, periods=100):
    """Per-period outputs of an FMI 2.0 or 3.0 FMU whose ``inputs(k)`` (name -> value) are set on the grid only,
    each period stepped in the sub-steps ``splits(k)`` gives."""
    md = read_model_description(str(fmu), validate=False)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    kinds = {v.name: v.type for v in md.modelVariables}
    if md.fmiVersion == "3.0":
        s = slave3(fmu, folder, "k3", False, Log3())
        setter = {"Float64": s.setFloat64, "Int32": s.setInt32, "Boolean": s.setBoolean}
        getter = {"Float64": s.getFloat64, "Int32": s.getInt32, "Boolean": s.getBoolean, "Int8": s.getInt8}
    else:
        s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="k")
        s.instantiate(callbacks=_callbacks2([]))
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        setter = {"Real": s.setReal, "Integer": s.setInteger, "Boolean": s.setBoolean}
        getter = {"Real": s.getReal, "Integer": s.getInteger, "Boolean": s.getBoolean}
    out = []
    for k in range(periods):
        for name, value in inputs(k).items():
            setter[kinds[name]]([vr[name]], [value])
        t = k * PERIOD
        for f in splits(k):
            s.doStep(t, f * PERIOD)
            t += f * PERIOD
        out.append(tuple(getter[kinds[n]]([vr[n]])[0] for n in outputs))
    s.terminate()
    s.freeInstance()
    return out


@pytest.mark.parametrize("kind", ["AirJetLearningCell", "AirJetReward"])
def test_the_cell_and_reward_fmus_stepped_off_the_grid_give_the_on_grid_outputs(kind, tmp_path):
    """The per-cell loop's FMUs share the learning shell's clock: off-grid sub-steps change nothing (a Q-learning
    cell, whose exploration opens its valve from the first periods on)."""
    import math

    import numpy as np

    ctl = make_local_controller("q", fmu_layout("surface"), choices=READING.choices)
    fmu = cells.build_learning_fmu(tmp_path / f"{kind}.fmu", ctl, READING, continues=False, kind=kind)
    folder = extract(str(fmu), unzipdir=str(tmp_path / "x"))
    if kind == "AirJetReward":
        def inputs(k):
            return {"x": 0.0075 + 0.004 * math.sin(0.1 * k), "y": 0.002 + 0.00015 * k}
        outputs = ["reward", "call", "flags", "done"]
    else:
        def inputs(k):
            r = np.random.default_rng([7, k])
            # the first call (the second step: the first is no exchange) starts an episode (flags: start 1, end 2,
            # terminal 4, airjet_ctrl.native.CELL_FLAGS)
            return {**{f"bit[{j + 1}]": bool(b) for j, b in enumerate(r.random(5) < 0.4)},
                    "reward": float(r.normal()), "call": True, "flags": 1 if k == 1 else 0}
        outputs = ["valve", "done"]
    cut = random_cuts(17)

    on_grid = _drive(fmu, folder, inputs, outputs, lambda k: [1.0])
    assert len(set(on_grid)) > 2  # the outputs follow the inputs
    assert _drive(fmu, folder, inputs, outputs, cut) == on_grid


def test_the_fmi3_reward_fmu_gives_the_fmi2_outputs_on_and_off_the_grid(tmp_path):
    import math

    from fmpy.validation import validate_fmu

    ctl = make_local_controller("q", fmu_layout("surface"), choices=READING.choices)
    fmu2 = cells.build_learning_fmu(tmp_path / "r2.fmu", ctl, READING, continues=False, kind="AirJetReward")
    fmu3 = cells.build_learning_fmu(tmp_path / "r3.fmu", ctl, READING, continues=False, kind="AirJetReward3")
    assert validate_fmu(str(fmu3)) == []
    assert read_model_description(str(fmu3)).fmiVersion == "3.0"

    def inputs(k):
        return {"x": 0.0075 + 0.004 * math.sin(0.1 * k), "y": 0.002 + 0.00015 * k}

    outputs = ["reward", "call", "flags", "done"]
    cut = random_cuts(19)

    two = _drive(fmu2, extract(str(fmu2), unzipdir=str(tmp_path / "a")), inputs, outputs, lambda k: [1.0])
    folder3 = extract(str(fmu3), unzipdir=str(tmp_path / "b"))
    three = _drive(fmu3, folder3, inputs, outputs, lambda k: [1.0])
    assert [tuple(float(v) for v in r) for r in three] == [tuple(float(v) for v in r) for r in two]
    assert len(set(two)) > 2 and any(r[3] for r in two)  # rewards change, and the episode ends (y crosses)
    assert _drive(fmu3, folder3, inputs, outputs, cut) == three


def test_the_fmi3_cell_fmu_gives_the_fmi2_cells_commands_on_and_off_the_grid(tmp_path):
    import numpy as np
    from fmpy.validation import validate_fmu

    ctl = make_local_controller("q", fmu_layout("surface"), choices=READING.choices)
    fmu2 = cells.build_learning_fmu(tmp_path / "c2.fmu", ctl, READING, continues=False, kind="AirJetLearningCell")
    fmu3 = cells.build_learning_fmu(tmp_path / "c3.fmu", ctl, READING, continues=False, kind="AirJetLearningCell3")
    assert validate_fmu(str(fmu3)) == []

    def inputs(names):
        def of(k):
            r = np.random.default_rng([7, k])
            return {**{names(j): bool(b) for j, b in enumerate(r.random(5) < 0.4)},
                    "reward": float(r.normal()), "call": True, "flags": 1 if k == 1 else 0}
        return of

    two = _drive(fmu2, extract(str(fmu2), unzipdir=str(tmp_path / "a")), inputs(lambda j: f"bit[{j + 1}]"),
                  ["valve", "done"], lambda k: [1.0])
    folder3 = extract(str(fmu3), unzipdir=str(tmp_path / "b"))
    three = _drive(fmu3, folder3, inputs(lambda j: f"bit_{j + 1}"), ["valve", "done"], lambda k: [1.0])
    assert [(int(v), bool(d)) for v, d in three] == [(int(v), bool(d)) for v, d in two]
    assert len({v for v, _ in two}) > 1
    cut = random_cuts(23)

    assert _drive(fmu3, folder3, inputs(lambda j: f"bit_{j + 1}"), ["valve", "done"], cut) == three


def test_the_per_cell_export_carries_the_fmi3_cell_and_reward_fmus(tmp_path):
    from fmpy.validation import validate_fmu

    r = subprocess.run([sys.executable, "-m", "co_sim.cli", "export", "--as", "ssp", "--learning", "--per-cell",
                        "--episodes", "1", "--out", str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "fmi3/AirJetLearningCell.fmu (FMI 3.0)" in r.stdout and "fmi3/AirJetReward.fmu (FMI 3.0)" in r.stdout
    for name in ("AirJetLearningCell", "AirJetReward"):
        fmu = tmp_path / "o" / "fmi3" / f"{name}.fmu"
        assert read_model_description(str(fmu)).fmiVersion == "3.0" and validate_fmu(str(fmu)) == []
    assert "fmi3/AirJetLearningCell.fmu" in (tmp_path / "o" / "README.md").read_text()
