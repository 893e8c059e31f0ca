"""The learning FMUs of the cells and the FMI loops that run them: the second floor of the cells' wing.

:func:`build_learning_fmu` makes the surface's learning FMU (one FMU, every cell) from the same C
the studies learn with; :func:`per_cell_ssp` and :func:`learning_ssp` put the plant and the
learning FMUs in a closed loop any FMI master runs; :func:`run_learning_fmpy`,
:func:`run_learning_fmi3`, :func:`run_learning_libcosim` and :func:`run_per_cell_libcosim` run
those loops episode after episode, the tables carried from one episode to the next by the tables
files (:mod:`airjet_ctrl.cell_tables`); :func:`native_learning` is AirJet's own loop they are
compared with.  Imports :mod:`~co_sim.interop.cell_record` only (the wing's first floor).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from airjet_ctrl import scratch
from airjet_ctrl.local import OptionsController
from airjet_ctrl.randomness import CounterStream, episode_key
from airjet_gen.controllers import ExportError
from co_sim.core.master import TO_OBSERVATION
from co_sim.core.plant import checked_period, fmu_period

from .cell_record import cell_config

__all__ = ["build_learning_fmu", "episode_parameters", "learning_ssp", "native_learning", "per_cell_ssp",
           "run_learning_fmi3", "run_learning_fmpy", "run_learning_fmpy_ssp", "run_learning_libcosim",
           "run_per_cell_libcosim"]

def _guid(*texts: str) -> str:
    import hashlib
    import uuid

    return "{" + str(uuid.UUID(hashlib.sha256("\0".join(texts).encode()).hexdigest()[:32])) + "}"


def build_learning_fmu(out: Path, controller: OptionsController, reading, *, continues: bool, seed: int = 1,
                       max_periods: int | None = None, kind: str = "AirJetLearningController") -> Path:
    """A learning loop's FMU (FMI 2.0) at ``out`` (a ``.fmu`` path), for the cells of ``controller`` (its settings;
    with ``continues`` its tables too) on the conveying-local task's surface.

    ``kind``: ``AirJetLearningController`` (the surface's cells in one FMU), ``AirJetLearningController3`` (the
    same, FMI 3.0), ``AirJetLearningCell`` (one cell: its ``cell`` parameter says which) or ``AirJetReward``
    (eq. 13 and the episode's clock, for the cells).
    ``seed``: the parameter's start value (episode n draws from ``episode_key(seed, n)``);
    ``max_periods``: the time limit's start value (default: the task's ``max_duration`` in periods).
    """
    import tempfile

    from airjet_gen import learning_cells as lc
    from co_sim.core.plant import find_fmu, fmu_layout
    from co_sim.interop.export import _fmi2_include

    if kind not in (*lc.KINDS, *lc.KINDS3):
        raise ExportError(f"kind {kind!r}: expected one of {', '.join((*lc.KINDS, *lc.KINDS3))}")
    task = reading.task("conveying-local")
    layout = fmu_layout(task.fmu)
    period = fmu_period(task.fmu)
    limit = int(round(task.max_duration / period)) if max_periods is None else int(max_periods)
    config = cell_config(controller, continues, {"task": "conveying-local", "reading": reading.name})
    header = lc.fmu_header(guid="GUID", area=layout.area, x_target=task.x_target(layout), seed=seed,
                           max_periods=limit, period=period)
    view = lc.view_header(layout.view, layout.n_detectors)
    guid = _guid(kind, *config.values(), header, view, find_fmu(task.fmu).name)
    header = header.replace('"GUID"', f'"{guid}"')
    headers = {"airjet_learning_fmu.h": header, "airjet_learning_view.h": view,
               "airjet_fmu_guid.h": f'#define AIRJET_FMU_GUID "{guid}"\n'}
    about = {"learner": controller.learners.kind, "decision": controller.decide, "reading": reading.name}
    if kind in lc.KINDS3:  # FMI 3.0: its types (arrays for the surface's), its own stubs
        md3 = lc.learning_model_description3(
            token=guid, n_cells=layout.n_nozzles, n_detectors=layout.n_detectors, seed=seed, max_periods=limit,
            period=period, provenance=about) if kind == "AirJetLearningController3" else \
            lc.cell_model_description3(token=guid, n_cells=layout.n_nozzles, seed=seed, period=period,
                                       provenance=about) if kind == "AirJetLearningCell3" else \
            lc.reward_model_description3(token=guid, max_periods=limit, period=period)
        with tempfile.TemporaryDirectory(prefix="learning-fmu-", dir=scratch.root()) as tmp:
            return lc.build_learning_fmu3(out, config, headers, md3, _fmi2_include(), Path(tmp) / "fmu", kind=kind)
    md = {"AirJetLearningController": lambda: lc.learning_model_description(
              guid=guid, n_cells=layout.n_nozzles, n_detectors=layout.n_detectors, seed=seed, max_periods=limit,
              period=period, provenance=about),
          "AirJetLearningCell": lambda: lc.cell_model_description(guid=guid, n_cells=layout.n_nozzles, seed=seed,
                                                                  period=period, provenance=about),
          "AirJetReward": lambda: lc.reward_model_description(guid=guid, max_periods=limit, period=period)}[kind]()
    with tempfile.TemporaryDirectory(prefix="learning-fmu-", dir=scratch.root()) as tmp:
        return lc.build_kind_fmu(out, kind, config, headers, md, _fmi2_include(), Path(tmp) / "fmu")


_PER_CELL_SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
  xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"
  xmlns:oms="{oms_namespace}" version="1.0" name="AirJetLearningCells"
  generationTool="AirJet co_sim.interop.cells">
  <ssd:System name="AirJetLearningCells" description="An AirJet plant, its reward and one learning FMU per cell">
    <ssd:Elements>
{components}
    </ssd:Elements>
    <ssd:Connections>
{connections}
    </ssd:Connections>
{oms_annotation}
  </ssd:System>
{default_experiment}</ssd:SystemStructureDescription>
"""


def per_cell_ssp(out: Path, cell_fmu: Path, reward_fmu: Path, reading) -> Path:
    """The decentralized learning loop as SSP 1.0, one FMU per cell: the plant, the reward FMU (x, y in; call,
    flags, reward out) and one learning cell FMU per nozzle (``cell`` = its index; its five bits connected to its
    view's detectors, its valve to the plant's), stepped every period."""
    from airjet_gen.archive import zip_entries
    from airjet_gen.controllers import ssd_component, ssd_connector
    from co_sim.core.plant import find_fmu, fmu_layout

    task = reading.task("conveying-local")
    layout = fmu_layout(task.fmu)
    period = fmu_period(task.fmu)
    plant_fmu = find_fmu(task.fmu)
    M, D = layout.n_nozzles, layout.n_detectors
    cell_connectors = [ssd_connector(f"bit[{b + 1}]", "input", "Boolean") for b in range(5)]
    cell_connectors += [ssd_connector("reward", "input", "Real"), ssd_connector("call", "input", "Boolean"),
                        ssd_connector("flags", "input", "Integer"), ssd_connector("valve", "output", "Integer")]
    plant = [ssd_connector(f"valve[{i + 1}]", "input", "Integer") for i in range(M)]
    plant += [ssd_connector(n, "output", "Real") for n in ("x", "y", "theta", "vx", "vy", "omega")]
    plant += [ssd_connector(f"sensor[{j + 1}]", "output", "Boolean") for j in range(D)]
    reward = [ssd_connector("x", "input", "Real"), ssd_connector("y", "input", "Real"),
              ssd_connector("reward", "output", "Real"), ssd_connector("call", "output", "Boolean"),
              ssd_connector("flags", "output", "Integer"), ssd_connector("done", "output", "Boolean")]
    components = [ssd_component("plant", plant_fmu.name, plant, {**task.fixed, **reading.parameters_in_force}, "start"),
                  ssd_component("reward", reward_fmu.name, reward)]
    links = [("plant", "x", "reward", "x"), ("plant", "y", "reward", "y")]
    for i in range(M):
        name = f"cell_{i}"
        components.append(ssd_component(name, cell_fmu.name, cell_connectors, {"cell": i}, "cell"))
        links += [("reward", n, name, n) for n in ("reward", "call", "flags")]
        links += [("plant", f"sensor[{int(d) + 1}]", name, f"bit[{b + 1}]") for b, d in enumerate(layout.view[i])
                  if d >= 0]
        links.append((name, "valve", "plant", f"valve[{i + 1}]"))
    connections = "\n".join(f'      <ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                             f'endConnector="{d}"/>' for a, b, c, d in links)
    from airjet_gen.controllers import OMS_NAMESPACE, oms_system_annotation, ssd_default_experiment

    ssd = _PER_CELL_SSD.format(components="\n".join(components), connections=connections,
                               default_experiment=ssd_default_experiment(task.max_duration + 3 * period, period),
                               oms_namespace=OMS_NAMESPACE, oms_annotation=oms_system_annotation(period))
    zip_entries(out, [("SystemStructure.ssd", ssd.encode()), (f"resources/{plant_fmu.name}", plant_fmu.read_bytes()),
                      (f"resources/{reward_fmu.name}", reward_fmu.read_bytes()),
                      (f"resources/{cell_fmu.name}", cell_fmu.read_bytes())])
    return out


def run_per_cell_libcosim(ssp: Path, starts: list[dict], work: Path, seed: int = 1) -> tuple[list[dict], list[Path]]:
    """Learning episodes of the one-FMU-per-cell SSP in libcosim, one execution each (as
    :func:`run_learning_libcosim`), each cell's tables carried by its own tables files; the run of an episode
    ends when the cells have made its last call.  Returns per episode the plant's states and applied valves, and
    the cells' last tables files."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    out, previous = [], None
    for k, parameters in enumerate(starts):
        ex = CosimExecution.from_ssp_file(str(ssp))
        observer = CosimObserver.create_last_value()
        ex.add_observer(observer)
        plant = ex.slave_index_from_instance_name("plant")
        pv = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
        names = sorted((i.name.decode() for i in ex.slave_infos() if i.name.decode().startswith("cell_")),
                       key=lambda n: int(n.split("_")[1]))
        index = {n: ex.slave_index_from_instance_name(n) for n in names}
        cv = {v.name.decode(): v.reference for v in ex.slave_variables(index[names[0]])}
        for name, value in parameters.items():
            if isinstance(value, int) and not isinstance(value, bool):
                ex.integer_initial_value(plant, pv[name], value)
            else:
                ex.real_initial_value(plant, pv[name], float(value))
        tables = [work / f"cell_{i}_{k}.bin" for i in range(len(names))]
        for i, n in enumerate(names):
            ex.integer_initial_value(index[n], cv["seed"], int(seed))
            ex.string_initial_value(index[n], cv["tables_in"], "" if previous is None else str(previous[i]))
            ex.string_initial_value(index[n], cv["tables_out"], str(tables[i]))
        state_vr = [pv[n] for n in ("x", "y", "theta", "vx", "vy", "omega")]
        valve_vr = [pv[f"valve[{i + 1}]"] for i in range(len(names))]
        states, valves = [], []
        while True:
            if not ex.step():
                raise ExportError("libcosim: a step of the per-cell learning loop failed")
            states.append(observer.last_real_values(plant, state_vr))
            valves.append(observer.last_integer_values(plant, valve_vr))
            if observer.last_boolean_values(index[names[0]], [cv["done"]])[0]:
                break
        del ex
        out.append({"state": np.array(states) * TO_OBSERVATION, "valves": np.array(valves, dtype=np.int8)})
        previous = tables
    return out, previous


def episode_parameters(reading, seed: int, episode: int) -> dict:
    """The plant's parameters (SI) of episode ``episode`` of AirJet's learning loop: the task's fixed ones, the
    reading's, the start the task draws and the failure seed (``Simulation._begin``'s draws, in its order)."""
    from co_sim.core.plant import fmu_layout

    task = reading.task("conveying-local")
    rng = CounterStream(episode_key(seed, episode))
    start = task.start(fmu_layout(task.fmu), rng)
    start["seed"] = int(rng.integers(0, 2**31 - 1))
    return {**task.fixed, **reading.parameters_in_force, **start}


def native_learning(controller: OptionsController, reading, episodes: int, seed: int = 1,
                    command_delay: int = 1) -> list[dict]:
    """AirJet's own learning loop under ``command_delay`` (1: the FMI timing; 2: a reward FMU's): per episode the
    plant's states after each period (mm, rad, mm/s, rad/s: the master's observation units, the FMU's outputs times
    TO_OBSERVATION) and the valves it applied.  ``controller`` learns in place."""
    from co_sim.core.master import Simulation

    out = []
    with Simulation(reading.task("conveying-local"), reading.parameters_in_force, command_delay=command_delay) as sim:
        for k in range(episodes):
            ep = sim.run(controller, rng=CounterStream(episode_key(seed, k)), learn=True)
            out.append({"state": ep.state[1:], "valves": ep.valves})
    return out


def learning_ssp(out: Path, learning_fmu: Path, reading) -> Path:
    """The learning loop as SSP 1.0: the plant FMU and the learning controller FMU, connected name to name (valves,
    detectors, x and y), the plant's reading as its parameter set, stepped every period."""
    from airjet_gen.controllers import write_ssp
    from co_sim.core.plant import find_fmu, fmu_layout

    task = reading.task("conveying-local")
    layout = fmu_layout(task.fmu)
    period = fmu_period(task.fmu)
    return write_ssp(out, find_fmu(task.fmu), learning_fmu, n_nozzles=layout.n_nozzles, reads="detectors",
                     n_detectors=layout.n_detectors, plant_parameters={**task.fixed, **reading.parameters_in_force},
                     stop_time=task.max_duration + 2 * period, period=period, also_reads=("x", "y"))


def run_learning_libcosim(ssp: Path, starts: list[dict], work: Path, seed: int = 1) -> tuple[list[dict], Path]:
    """Learning episodes of the SSP in libcosim, one execution each: episode k's plant parameters ``starts[k]``
    (:func:`episode_parameters`, or a row of an export's ``episodes.csv``), the cells' ``seed``, and the tables the
    episode before wrote.

    Returns per episode the plant's states after each period (in the master's observation units, as
    :func:`native_learning`) and the valves it applied, until the cells were done, and the last tables file."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    out, previous = [], ""
    for k, parameters in enumerate(starts):
        ex = CosimExecution.from_ssp_file(str(ssp))
        observer = CosimObserver.create_last_value()
        ex.add_observer(observer)
        plant, ctrl = ex.slave_index_from_instance_name("plant"), ex.slave_index_from_instance_name("controller")
        pv = {v.name.decode(): (v.reference, v.type) for v in ex.slave_variables(plant)}
        cv = {v.name.decode(): v.reference for v in ex.slave_variables(ctrl)}
        for name, value in parameters.items():
            ref = pv[name][0]
            if isinstance(value, bool):
                ex.boolean_initial_value(plant, ref, value)
            elif isinstance(value, int):
                ex.integer_initial_value(plant, ref, value)
            else:
                ex.real_initial_value(plant, ref, float(value))
        ex.integer_initial_value(ctrl, cv["seed"], int(seed))
        tables = work / f"tables_{k}.bin"
        ex.string_initial_value(ctrl, cv["tables_in"], previous)
        ex.string_initial_value(ctrl, cv["tables_out"], str(tables))
        state_vr = [pv[n][0] for n in ("x", "y", "theta", "vx", "vy", "omega")]
        valve_vr = [pv[f"valve[{i + 1}]"][0] for i in range(sum(1 for n in pv if n.startswith("valve[")))]
        states, valves = [], []
        while True:
            if not ex.step():
                raise ExportError("libcosim: a step of the learning loop failed")
            states.append(observer.last_real_values(plant, state_vr))
            valves.append(observer.last_integer_values(plant, valve_vr))
            if observer.last_boolean_values(ctrl, [cv["done"]])[0]:
                break
        del ex
        out.append({"state": np.array(states) * TO_OBSERVATION, "valves": np.array(valves, dtype=np.int8)})
        previous = str(tables)
    return out, Path(previous)


class _Fmi2Loop:
    """The FMI 2.0 side of :func:`_learning_episodes`: fmpy's FMU2Slave, valves and sensors as scalars."""

    folders = ("plant", "learning")  # where the two FMUs are extracted, in the work folder
    tables = "fmpy_tables"  # the tables files' name, work/<tables>_<k>.bin

    def __init__(self, md_p, md_c, plant_fmu: Path):
        from fmpy.fmi2 import FMU2Slave

        from co_sim.core.plant import fmu_layout

        layout = fmu_layout(plant_fmu)
        self.slave = FMU2Slave
        self.pv = {v.name: v for v in md_p.modelVariables}
        self.cv = {v.name: v.valueReference for v in md_c.modelVariables}
        self.sensors_p = [self.pv[f"sensor[{j + 1}]"].valueReference for j in range(layout.n_detectors)]
        self.sensors_c = [self.cv[f"sensor[{j + 1}]"] for j in range(layout.n_detectors)]
        self.valves_p = [self.pv[f"valve[{i + 1}]"].valueReference for i in range(layout.n_nozzles)]
        self.valves_c = [self.cv[f"valve[{i + 1}]"] for i in range(layout.n_nozzles)]
        self.state_p = [self.pv[n].valueReference for n in ("x", "y", "theta", "vx", "vy", "omega")]

    def start(self, fmu) -> None:
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)

    def set_parameter(self, plant, name: str, value) -> None:
        var = self.pv[name]
        {"Real": plant.setReal, "Integer": plant.setInteger, "Boolean": plant.setBoolean}[var.type](
            [var.valueReference], [value])

    def set_seed(self, ctrl, seed: int) -> None:
        ctrl.setInteger([self.cv["seed"]], [int(seed)])

    def initialize(self, fmu) -> None:
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

    def exchange(self, plant, ctrl) -> list:
        """Each FMU gets the other's outputs at t_k; the command applied."""
        det = plant.getBoolean(self.sensors_p)
        xy = plant.getReal(self.state_p[:2])
        cmd = ctrl.getInteger(self.valves_c)
        ctrl.setBoolean(self.sensors_c, det)
        ctrl.setReal([self.cv["x"], self.cv["y"]], xy)
        plant.setInteger(self.valves_p, cmd)
        return cmd

    def state(self, plant) -> list:
        return plant.getReal(self.state_p)


class _Fmi3Loop:
    """The FMI 3.0 side of :func:`_learning_episodes`: fmpy's FMU3Slave, valves and sensors as arrays."""

    folders = ("plant3", "learning3")
    tables = "fmi3_tables"

    def __init__(self, md_p, md_c, plant_fmu: Path):
        from fmpy.fmi3 import FMU3Slave

        self.slave = FMU3Slave
        self.pv = {v.name: v for v in md_p.modelVariables}
        self.cv = {v.name: v.valueReference for v in md_c.modelVariables}
        self.m, self.d = int(self.pv["valve"].dimensions[0].start), int(self.pv["sensor"].dimensions[0].start)
        self.state_vr = [self.pv[n].valueReference for n in ("x", "y", "theta", "vx", "vy", "omega")]

    def start(self, fmu) -> None:
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)

    def set_parameter(self, plant, name: str, value) -> None:
        var = self.pv[name]
        {"Float64": plant.setFloat64, "Int32": plant.setInt32, "Boolean": plant.setBoolean}[var.type](
            [var.valueReference], [value])

    def set_seed(self, ctrl, seed: int) -> None:
        ctrl.setInt32([self.cv["seed"]], [int(seed)])

    def initialize(self, fmu) -> None:
        fmu.exitInitializationMode()

    def exchange(self, plant, ctrl) -> list:
        det = plant.getBoolean([self.pv["sensor"].valueReference], nValues=self.d)
        xy = plant.getFloat64(self.state_vr[:2])
        cmd = ctrl.getInt8([self.cv["valve"]], nValues=self.m)
        ctrl.setBoolean([self.cv["sensor"]], det)
        ctrl.setFloat64([self.cv["x"], self.cv["y"]], xy)
        plant.setInt8([self.pv["valve"].valueReference], list(cmd))
        return list(cmd)

    def state(self, plant) -> list:
        return plant.getFloat64(self.state_vr)


def _learning_episodes(side, plant_fmu: Path, learning_fmu: Path, starts: list[dict], work: Path,
                       seed: int) -> tuple[list[dict], Path]:
    """The one episode runner of both FMI versions (``side``: :class:`_Fmi2Loop` or :class:`_Fmi3Loop`): the plant
    and the learning FMU in a Jacobi loop of fmpy's slaves whose clock counts periods (step k from t_k = k T to
    t_(k+1), as AirJet's own master), one run of both per episode (the plant's parameters ``starts[k]``), the
    cells' tables carried by the tables files (``work/<side.tables>_<k>.bin``)."""
    from fmpy import extract, read_model_description

    md_p = read_model_description(str(plant_fmu), validate=False)
    md_c = read_model_description(str(learning_fmu), validate=False)
    io = side(md_p, md_c, plant_fmu)
    period = checked_period(md_p.defaultExperiment, plant_fmu)
    dirs = [extract(str(fmu), unzipdir=str(work / folder)) for fmu, folder in zip((plant_fmu, learning_fmu),
                                                                                     side.folders)]
    out, previous = [], ""
    for k, parameters in enumerate(starts):
        plant = io.slave(guid=md_p.guid, unzipDirectory=dirs[0], modelIdentifier=md_p.coSimulation.modelIdentifier,
                         instanceName="plant")
        ctrl = io.slave(guid=md_c.guid, unzipDirectory=dirs[1], modelIdentifier=md_c.coSimulation.modelIdentifier,
                        instanceName="controller")
        tables = work / f"{side.tables}_{k}.bin"
        try:
            for fmu in (plant, ctrl):
                io.start(fmu)
            for name, value in parameters.items():
                io.set_parameter(plant, name, value)
            io.set_seed(ctrl, seed)
            ctrl.setString([io.cv["tables_in"], io.cv["tables_out"]], [previous, str(tables)])
            for fmu in (plant, ctrl):
                io.initialize(fmu)
            states, valves, step = [], [], 0
            while True:  # Jacobi: each gets the other's outputs at t_k, then both step
                cmd = io.exchange(plant, ctrl)
                t, h = step * period, (step + 1) * period - step * period  # t_k = k T: the steps end on the grid
                plant.doStep(t, h)
                ctrl.doStep(t, h)
                step += 1
                states.append(io.state(plant))
                valves.append(cmd)
                if ctrl.getBoolean([io.cv["done"]])[0]:
                    break
            for fmu in (plant, ctrl):
                fmu.terminate()
        finally:
            for fmu in (plant, ctrl):
                fmu.freeInstance()
        out.append({"state": np.array(states) * TO_OBSERVATION, "valves": np.array(valves, dtype=np.int8)})
        previous = str(tables)
    return out, Path(previous)


def run_learning_fmpy(plant_fmu: Path, learning_fmu: Path, reading, episodes: int, work: Path,
                      seed: int = 1) -> tuple[list[dict], Path]:
    """The learning loop in a Jacobi loop of fmpy's FMU2Slave whose clock counts periods (step k from t_k = k T to
    t_(k+1), as AirJet's own master), one run of both FMUs per episode, the cells' tables carried by the tables
    files.

    Returns what :func:`run_learning_libcosim` returns."""
    starts = [episode_parameters(reading, seed, k) for k in range(episodes)]
    return _learning_episodes(_Fmi2Loop, plant_fmu, learning_fmu, starts, work, seed)


#: what ``airjet export --learning --as fmu|ssp`` writes (``ssp-per-cell``: ``--as ssp --per-cell``)
def run_learning_fmpy_ssp(ssp: Path, parameters: dict, periods: int, seed: int = 1) -> dict:
    """One learning episode of the surface's learning SSP in fmpy's SSP runner (``simulate_ssp``), from fresh tables:
    the plant's parameters ``parameters`` (:func:`episode_parameters`), ``periods`` steps.  Its parameter sets take no
    String, so the runner cannot chain episodes through the tables files: one episode, the first.

    Returns the plant's states after each step (observation units) and the valves it applied."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    period = fmu_period("surface")
    pset = ParameterSet(name="start", parameters=[Parameter(name=f"plant.{k}", value=v) for k, v in parameters.items()]
                        + [Parameter(name="controller.seed", value=int(seed))])
    result = simulate_ssp(str(ssp), stop_time=(periods - 0.5) * period, step_size=period, parameter_set=pset)
    names = ("x", "y", "theta", "vx", "vy", "omega")
    state = np.column_stack([result[f"plant.{n}"] for n in names])[:periods]
    # a row holds the connectors after the step's exchange: the plant's valve inputs of the *next* step
    sent = np.column_stack([result[f"plant.valve[{i + 1}]"] for i in range(96)])
    valves = np.vstack([np.zeros((1, 96)), sent])[:periods]
    return {"state": state * TO_OBSERVATION, "valves": valves.astype(np.int8)}


def run_learning_fmi3(plant_fmu: Path, learning_fmu: Path, starts: list[dict], work: Path,
                      seed: int = 1) -> tuple[list[dict], Path]:
    """The surface's FMI 3.0 learning FMU with the plant's FMI 3.0 build (valve and sensor arrays) in a Jacobi loop
    of fmpy's FMU3Slave whose clock counts periods, one run per episode, the tables carried by the tables files.

    Returns what :func:`run_learning_libcosim` returns."""
    return _learning_episodes(_Fmi3Loop, plant_fmu, learning_fmu, starts, work, seed)
