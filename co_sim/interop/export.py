"""Controllers for hardware partners: ``airjet export`` and ``airjet bundle``.

A trained policy (of ``airjet train`` or ``airjet table1``) or a built-in classical
controller (``pvf``, ``dvf``) of a task becomes:

* freestanding C (``--as c``): the logic of ``airjet_gen/controller_src`` and the tables
  of this controller, with a replay tool and a README;
* a controller FMU (``--as fmu``): FMI 2.0 co-simulation, inputs named after the plant's
  outputs, outputs ``valve[i]``;
* a closed loop (``--as ssp``): an SSP 1.0 archive holding the plant FMU, the controller
  FMU, their connections and the plant's step, that fmpy's SSP runner and libcosim run.

``airjet bundle`` writes all of them and the plant FMUs for a partner.  The C generator
(:mod:`airjet_gen.controllers`, the package ``airjet_gen``) is called from here only.
The sample period every file states is the plant FMU's (its DefaultExperiment stepSize, read
by :class:`co_sim.core.plant.Plant`): :attr:`Exportable.period`.

Timing in an FMI master.  A master that exchanges values between steps (Jacobi: fmpy's
SSP runner, libcosim) gives the controller FMU the plant's outputs at t_k and the plant the
controller's outputs of the previous step: the command applied over period k is the one
computed from the sample at t_(k-1) (one period of computation delay, as on a real cell).
The controller FMU ignores its first step's inputs (masters differ on what they pass
before their first exchange), so its valves stay closed over the first two periods.
That is the native master's ``command_delay`` = 1 (:class:`co_sim.core.master.Simulation`, the
reading's ``command_delay`` choice, under which a policy can also be trained);
:class:`SampledController` gives the same timing to a controller in a loop without the delay
(tested equal).  The native closed loop under that timing is the trajectory the SSP loop must give.
"""

from __future__ import annotations

import importlib.util
import io
import json
import shutil
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from airjet_ctrl import scratch
from airjet_ctrl.controller import VALVE_DTYPE, Controller
from airjet_ctrl.policies import load_policy
from airjet_ctrl.policy_files import PolicyFileError, controller_kind, file_checksum, read_policy
from airjet_gen import controllers as gen
from airjet_gen.controllers import ExportError
from co_sim.core.errors import FMUFileError, InputError
from co_sim.core.learner_path import on_path

__all__ = ["ExportError", "SampledController", "Exportable", "exportable", "export", "bundle",
           "policy_command_delay",
           "native_closed_loop", "run_ssp_fmpy", "run_ssp_libcosim",
           "run_fmi3_closed_loop", "BUILTIN", "FORMATS"]

#: the classical controllers ``airjet export`` builds for a task
BUILTIN = {"pvf": "static programmable vector field", "dvf": "closed-loop dynamic vector field"}
FORMATS = ("c", "fmu", "ssp")


class SampledController(Controller):
    """A controller as a Jacobi FMI master runs its controller FMU: one period late, blind at the first step.

    Over period k the plant gets the command computed from the observation at t_(k-1) for
    k >= 2, and closed valves over periods 0 and 1 (the observation at t_0 is not sampled).
    """

    def __init__(self, inner: Controller) -> None:
        self.inner = inner
        self.n_nozzles = inner.n_nozzles
        self.observation = inner.observation
        self._k = 0
        self._pending = np.zeros(self.n_nozzles, dtype=VALVE_DTYPE)

    def reset(self, rng=None) -> None:
        self.inner.reset(rng)
        self._k = 0
        self._pending = np.zeros(self.n_nozzles, dtype=VALVE_DTYPE)

    def act(self, obs: np.ndarray) -> np.ndarray:
        out = self._pending
        if self._k >= 1:
            self._pending = np.array(self.inner.act(obs), dtype=VALVE_DTYPE)
        self._k += 1
        return out


@dataclass
class Exportable:
    """A controller ready to export, with the task and plant it was made for and where it comes from."""

    controller: Controller
    task: object
    parameters: dict
    plant_fmu: Path
    period: float
    """The plant FMU's sample period, s (its DefaultExperiment stepSize): the step every exported file states."""
    provenance: dict = field(default_factory=dict)
    source_file: Path | None = None
    trained_command_delay: int | None = None
    """The command timing a learned policy was trained under (None: a built-in controller)."""

    def timing_note(self, as_: str) -> str | None:
        """One line when a policy trained under AirJet's loop (command_delay 0) goes into an FMI loop, else None."""
        if as_ in ("fmu", "ssp") and self.trained_command_delay == 0:
            return (f"note: {self.source_file.name if self.source_file else 'the policy'} was trained with "
                    "command_delay = 0 (the command acts on its own sample's period); in an FMI master (and this "
                    "SSP) it acts one period later: train with --choice command_delay=1 for that timing "
                    "(docs/EXPORT.md, 'Timing in an FMI master')")
        return None


def _policy_task(meta: dict, path: Path):
    from co_sim.core.tasks import TASKS, get_task

    name = meta.get("task") or (meta.get("train_config") or {}).get("task")
    if name is None and controller_kind(meta) == "local":
        name = "conveying-local"
    if name not in TASKS:
        raise PolicyFileError(f"{path}: the policy names no known task ({name!r})")
    return get_task(name)


def exportable(source: str, task_name: str | None = None, parameters: dict | None = None,
               reading: str | None = None) -> Exportable:
    """A policy file (frozen: :mod:`airjet_ctrl.frozen`) or a built-in controller (``pvf``, ``dvf``) of a task.

    ``parameters`` (SI) and ``reading`` (its name, for the provenance): the plant a built-in
    controller is designed for (the dynamic field's LQR and thrust map are made on it).

    Raises
    ------
    PolicyFileError
        A corrupted or foreign policy file (:func:`airjet_ctrl.policy_files.read_policy`).
    InputError
        ``source`` is neither a file nor a built-in name, or a built-in without ``task_name``.
    """
    from airjet_ctrl.frozen import freeze
    from co_sim.core.controllers import make_controller
    from co_sim.core.master import Simulation
    from co_sim.core.tasks import get_task

    if source in BUILTIN:
        if task_name is None:
            raise InputError(f"{source}: a built-in controller needs --task (stabilization, conveying, ...)")
        task = get_task(task_name)
        with Simulation(task, parameters) as sim:
            ctl = make_controller(source, sim)
            plant, period = Path(sim.plant.path), sim.period
            params = dict(parameters or {})
        prov = {"source": f"built-in {source} ({BUILTIN[source]}) of task {task.name}",
                **({"reading": reading} if reading else {}),
                "fmu_parameters": json.dumps(params, sort_keys=True) if params else "the FMU's defaults"}
        return Exportable(ctl, task, params, plant, period, prov)
    path = Path(source)
    if not path.is_file():
        raise InputError(f"{source}: expected a policy file (.npz of airjet train or airjet table1) or one of "
                         f"{', '.join(BUILTIN)}")
    meta, _ = read_policy(path)
    task = _policy_task(meta, path)
    if task_name is not None and task_name != task.name:
        raise PolicyFileError(f"{path}: a policy for task {task.name!r}, not for --task {task_name!r}")
    reading = meta.get("reading") or {}
    params = dict(reading.get("fmu_parameters") or meta.get("fmu_parameters") or {})
    if parameters:
        params.update(parameters)
    with Simulation(task, params) as sim:
        layout, plant, period = sim.layout, Path(sim.plant.path), sim.period
    learned = on_path(load_policy(path, layout, task=task.name, reward_bound=task.reward_bound))
    training = {k: meta[k] for k in ("algo", "learner", "run", "episodes", "seed", "train_config", "config",
                                     "decision_rule") if k in meta}
    delay = policy_command_delay(meta)
    prov = {"source": path.name, "source_sha256": file_checksum(path), "task": task.name,
            "learner": meta.get("learner"), "reading": reading.get("reading", "(not recorded)"),
            "choices": json.dumps(reading.get("choices", {}), sort_keys=True),
            "fmu_parameters": json.dumps(params, sort_keys=True) if params else "the FMU's defaults",
            "training": json.dumps(training, sort_keys=True),
            "freezing": "greedy; ties: SOaN's last choice, else closed, else first (airjet_ctrl.frozen)",
            "trained with command_delay": f"{delay} period(s)"}
    return Exportable(freeze(learned), task, params, plant, period, prov, path, delay)


def policy_command_delay(meta: dict) -> int:
    """The command timing a policy file was trained under: its ``command_delay``, else its reading's choice, else 0
    (files written before the choice were trained under AirJet's loop)."""
    if "command_delay" in meta:
        return int(meta["command_delay"])
    return int(((meta.get("reading") or {}).get("choices") or {}).get("command_delay", 0))


def _fmi2_include() -> Path:
    spec = importlib.util.find_spec("fmpy")
    return Path(spec.origin).parent / "c-code"


README_C = """# {title}

Freestanding C99 of an AirJet controller, exported by `airjet export` (no heap, no global
mutable state, const tables).  Provenance (also in `airjet_policy.h`):

{provenance}

## Files
- `airjet_controller.h`, `airjet_controller.c`: the per-period API (`airjet_controller_step`:
  observation in, one command per nozzle out) for every kind of controller; the units are in the header.
- `airjet_cell.h`, `airjet_cell.c`: the per-cell call of a fully decentralized controller
  (`airjet_cell_command`: one nozzle's five detector bits in, its command out).
- `airjet_policy.h`, `airjet_policy.c`: this controller's tables ({kind}, {n_nozzles} nozzles, {table_bytes} bytes).
- `replay.c`: replays recorded observations through the controller (the check of the commands).
- `cells/cell_NNN.c` (fully decentralized controllers only): the 32 commands of nozzle NNN (the FMU's
  `valve[NNN]`), with its position, axis and detectors: a cell's firmware compiles `airjet_cell.c`
  and its own file (60 B of code and 32 B of table on a Cortex-M0+).

## Build
    gcc -std=c99 -O2 -Wall -Wextra -Werror -ffp-contract=off -c airjet_controller.c airjet_cell.c airjet_policy.c
    gcc -std=c99 -O2 -ffp-contract=off airjet_controller.c airjet_cell.c airjet_policy.c replay.c -o replay -lm

`-ffp-contract=off` keeps the arithmetic of the dynamic vector field and of the tiling
identical to the Python controllers' on every target (no fused multiply-add).

## Use
    airjet_controller_state state;
    airjet_controller_reset(&state);            /* start of an episode */
    for (;;) {{                                  /* every {period:g} s (the plant FMU's step) */
        /* obs: x, y (mm), theta (rad), vx, vy (mm/s), omega (rad/s); detectors: one byte each */
        airjet_controller_step(&AIRJET_POLICY, &state, obs, detectors, valves);
    }}
"""


def _readme_c(ex: Exportable, tables) -> str:
    prov = "\n".join(f"- {k}: {v}" for k, v in ex.provenance.items())
    return README_C.format(title=f"AirJet controller for task {ex.task.name}", provenance=prov, kind=tables.kind,
                           n_nozzles=tables.n_nozzles, table_bytes=tables.table_bytes, period=ex.period)


def _write_c(ex: Exportable, out: Path, cc: str = "gcc") -> list[Path]:
    files = gen.write_c(ex.controller, out, ex.provenance, period=ex.period)
    tables = gen.tables_of(ex.controller)
    scratch = out / ".compile-check"
    scratch.mkdir()
    try:
        gen.compile_c(out, scratch / "replay", cc)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    (out / "README.md").write_text(_readme_c(ex, tables))
    return [*files, out / "README.md"]


def _build_fmu(ex: Exportable, out: Path, work: Path) -> Path:
    return gen.build_fmu(ex.controller, out, ex.provenance, _fmi2_include(), period=ex.period, work=work)


#: the FMI 3.0 controller FMUs, beside the plant's FMI 3.0 builds of the same names
FMI3_VARIANTS = {"fmi3": False, "fmi3-scalar": True}


def _build_fmus3(ex: Exportable, stage: Path) -> list[Path]:
    """The FMI 3.0 controller FMUs (array and scalar variables) in ``stage/fmi3`` and ``stage/fmi3-scalar``."""
    out = []
    for sub, scalar in FMI3_VARIANTS.items():
        (stage / sub).mkdir(exist_ok=True)
        work = stage / f".fmu3-work-{sub}"
        try:
            out.append(gen.build_fmu3(ex.controller, stage / sub / "AirJetController.fmu", ex.provenance,
                                      _fmi2_include(), period=ex.period, work=work, scalar=scalar))
        finally:
            shutil.rmtree(work, ignore_errors=True)
    return out


def native_closed_loop(ex: Exportable, seed: int = 1, episode: int = 0, duration: float | None = None):
    """The native master's episode of the controller under the Jacobi timing (``command_delay`` = 1, which
    :class:`SampledController` wraps around a controller for a loop without the delay).

    Returns the :class:`~co_sim.core.master.Episode` and the plant's parameters of that episode
    (the task's, the reading's, and the episode's start and failure seed), SI.
    """
    from airjet_ctrl.randomness import CounterStream, episode_key
    from co_sim.core.master import Simulation

    with Simulation(ex.task, ex.parameters, command_delay=1) as sim:
        ep = sim.run(ex.controller, rng=CounterStream(episode_key(seed, 0, episode)), duration=duration)
    return ep, {**ex.task.fixed, **ex.parameters, **ep.start}


def _write_ssp(ex: Exportable, out: Path, controller_fmu: Path, stop_time: float, plant_parameters: dict) -> Path:
    tables = gen.tables_of(ex.controller)
    return gen.write_ssp(out, ex.plant_fmu, controller_fmu, n_nozzles=tables.n_nozzles, reads=tables.reads,
                         n_detectors=tables.n_detectors, plant_parameters=plant_parameters, stop_time=stop_time,
                         period=ex.period)


def export(source: str, as_: str, out: Path, *, task: str | None = None, parameters: dict | None = None,
           seed: int = 1, reading: str | None = None) -> list[Path]:
    """``airjet export``: the controller ``source`` as C, an FMU or an SSP closed loop, into ``out``.

    The files appear together when all are written (:class:`~co_sim.runs.lifecycle.OutputFolder`);
    a refused source writes nothing.
    """
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    if as_ not in FORMATS:
        raise InputError(f"--as {as_!r}: expected one of {', '.join(FORMATS)}")
    ex = exportable(source, task, parameters, reading)  # every check before the folder is touched
    with graceful_stop(), OutputFolder(out, "export") as folder:  # SIGINT / SIGTERM: nothing half-written
        stage = folder.stage
        written = _export_into(ex, as_, stage, seed)
        folder.commit()
    return [out / p.relative_to(stage) for p in written]


def _controller_fmu(ex: Exportable, stage: Path) -> Path:
    """``stage/AirJetController.fmu`` (FMI 2.0), staged in a work folder removed afterwards."""
    work = stage / ".fmu-work"
    try:
        return _build_fmu(ex, stage / "AirJetController.fmu", work)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _closed_loop(ex: Exportable, stage: Path, fmu: Path, seed: int) -> tuple[Path, Path, float]:
    """The SSP of the loop and AirJet's own trajectory of it (``native_trajectory.npz``); and its duration, s."""
    ep, params = native_closed_loop(ex, seed)
    ssp = _write_ssp(ex, stage / "AirJetClosedLoop.ssp", fmu, ep.duration, params)
    np.savez(stage / "native_trajectory.npz", t=ep.t, state=ep.state, valves=ep.valves)
    return ssp, stage / "native_trajectory.npz", ep.duration


def _export_into(ex: Exportable, as_: str, stage: Path, seed: int) -> list[Path]:
    if as_ == "c":
        return _write_c(ex, stage / "c")
    fmu = _controller_fmu(ex, stage)
    if as_ == "fmu":
        return [fmu, *_build_fmus3(ex, stage)]
    ssp, trajectory, _ = _closed_loop(ex, stage, fmu, seed)
    return [fmu, ssp, trajectory]


def _step_size(md, where) -> float:
    """The sample period of an FMU, s: :func:`co_sim.core.fmu_files.checked_period` of its model description ``md``
    (one reader, one set of checks), refused as an :class:`ExportError`."""
    from co_sim.core.plant import checked_period

    try:
        return checked_period(md.defaultExperiment, where)
    except FMUFileError as exc:
        raise ExportError(str(exc)) from None


def _ssp_plant_period(ssp: Path) -> float:
    """The sample period of the plant FMU an SSP carries (its component ``plant``), s."""
    import xml.etree.ElementTree as ET

    from fmpy import read_model_description

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    with zipfile.ZipFile(ssp) as z:
        plant = ET.fromstring(z.read("SystemStructure.ssd")).find(".//ssd:Component[@name='plant']", ns)
        name = plant.get("source")
        md = read_model_description(io.BytesIO(z.read(name)), validate=False)
    return _step_size(md, f"{ssp}: {name}")


def run_ssp_fmpy(ssp: Path, n_steps: int) -> dict:
    """The closed loop in fmpy's SSP runner: the plant's (x, y, theta, vx, vy, omega) after each step (SI), stepped
    every period of the plant FMU it carries."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    params = _ssp_parameters(ssp)
    period = _ssp_plant_period(ssp)
    pset = ParameterSet(name="start", parameters=[Parameter(name=f"plant.{k}", value=v) for k, v in params.items()])
    result = simulate_ssp(str(ssp), stop_time=(n_steps - 0.5) * period, step_size=period, parameter_set=pset)
    names = ("x", "y", "theta", "vx", "vy", "omega")
    state = np.column_stack([result[f"plant.{n}"] for n in names])[:n_steps]
    valves = np.column_stack([result[k] for k in result.dtype.names if k.startswith("controller.valve[")])
    return {"state": state, "valves": valves[:n_steps].astype(np.int8)}


def _ssp_parameters(ssp: Path) -> dict:
    import xml.etree.ElementTree as ET

    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
          "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    out = {}
    for p in root.iterfind(".//ssd:Component[@name='plant']//ssv:Parameter", ns):
        typed = next(iter(p))
        kind, value = typed.tag.split("}")[1], typed.get("value")
        out[p.get("name")] = {"Real": float, "Integer": int}.get(kind, lambda v: v == "true")(value)
    return out


def run_ssp_libcosim(ssp: Path, n_steps: int) -> dict:
    """The closed loop in libcosim (``CosimExecution.from_ssp_file``): plant outputs and valve commands per step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_ssp_file(str(ssp))  # libcosim reads the .ssp archive itself
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    plant = ex.slave_index_from_instance_name("plant")
    ctrl = ex.slave_index_from_instance_name("controller")
    pv = {v.name.decode(): v.reference for v in ex.slave_variables(plant)}
    cv = {v.name.decode(): v.reference for v in ex.slave_variables(ctrl)}
    out_vr = [pv[n] for n in ("x", "y", "theta", "vx", "vy", "omega")]
    valve_vr = [cv[f"valve[{i + 1}]"] for i in range(sum(1 for n in cv if n.startswith("valve[")))]
    states, valves = [], []
    for _ in range(n_steps):
        if not ex.step():
            raise ExportError("libcosim: a step of the closed loop failed")
        states.append(observer.last_real_values(plant, out_vr))
        valves.append(observer.last_integer_values(ctrl, valve_vr))
    del ex
    return {"state": np.array(states), "valves": np.array(valves, dtype=np.int8)}


#: the other builds of the plant a bundle carries when they are built (``make fmus``, ``make release``)
PLANT_VARIANTS = {
    "fmi3": "the plant, FMI 3.0 co-simulation (valve and sensor as arrays)",
    "fmi3-scalar": "the plant, FMI 3.0 co-simulation with scalar valve_1 ... and sensor_1 ... (tools without arrays)",
    "release": "the plant, FMI 2.0 co-simulation with linux64 and win64 binaries (make release)",
}

def run_fmi3_closed_loop(plant_fmu: Path, controller_fmu: Path, parameters: dict, n_steps: int) -> dict:
    """A plant FMU and a controller FMU, both FMI 3.0 (array or scalar variables), in a Jacobi loop of fmpy's
    FMU3Slave: every period (the plant FMU's DefaultExperiment stepSize) each gets the other's outputs of the previous
    step, then both step.

    Returns the plant's (x, y, theta, vx, vy, omega) after each step (SI) and the commands it applied."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    folders = []

    def slave(path, name):
        md = read_model_description(str(path))
        folders.append(extract(str(path), unzipdir=scratch.folder("fmu3")))
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=folders[-1],
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)
        return fmu, {v.name: v for v in md.modelVariables}, md

    plant, pv, plant_md = slave(plant_fmu, "plant")
    ctrl, cv, _ = slave(controller_fmu, "controller")
    period = _step_size(plant_md, plant_fmu)
    setter = {"Float64": plant.setFloat64, "Int32": plant.setInt32, "Boolean": plant.setBoolean}
    for name, value in parameters.items():
        v = pv[name]
        setter[v.type]([v.valueReference], [bool(value) if v.type == "Boolean" else value])
    plant.exitInitializationMode()
    ctrl.exitInitializationMode()

    def sizes(vars_, prefix):
        names = [n for n in vars_ if n == prefix or n.startswith(prefix + "_")]
        refs = [vars_[n].valueReference for n in sorted(names, key=lambda n: int(n.split("_")[1]) if "_" in n else 0)]
        count = sum(int(vars_[n].dimensions[0].start) if vars_[n].dimensions else 1 for n in names)
        return refs, count

    valve_in, m = sizes(pv, "valve")
    valve_out, _ = sizes(cv, "valve")
    reads_state = "x" in cv
    state_vr = [pv[n].valueReference for n in ("x", "y", "theta", "vx", "vy", "omega")]
    sensor_out, d = sizes(pv, "sensor")
    sensor_in, _ = sizes(cv, "sensor") if not reads_state else ([], 0)
    states, applied = [], []
    for k in range(n_steps):
        t = k * period
        command = ctrl.getInt8(valve_out, nValues=m)
        if reads_state:
            ctrl.setFloat64([cv[n].valueReference for n in ("x", "y", "theta", "vx", "vy", "omega")],
                            plant.getFloat64(state_vr))
        elif sensor_in:
            ctrl.setBoolean(sensor_in, plant.getBoolean(sensor_out, nValues=d))
        plant.setInt8(valve_in, list(command))
        plant.doStep(t, (k + 1) * period - t)
        ctrl.doStep(t, (k + 1) * period - t)
        states.append(plant.getFloat64(state_vr))
        applied.append(command)
    for fmu in (plant, ctrl):
        fmu.terminate()
        fmu.freeInstance()
    for folder in folders:
        scratch.release(folder)
    return {"state": np.array(states), "valves": np.array(applied, dtype=np.int8)}


BUNDLE_README = """# AirJet partner bundle: {task}

What each file is:

| file | what it is |
|---|---|
{rows}

## The controller
{provenance}

## Units
The plant FMUs work in SI (m, m/s, rad, rad/s, kg, N); their `valve[i]` inputs take -1 (blow
towards -axis), 0 (closed), +1 (towards +axis); `sensor[j]` outputs are true when the part
covers detector j.  Nozzle and detector positions are in each FMU's `resources/layout.json`.
The controller FMU's inputs are named after the plant outputs it reads and its outputs are
`valve[1]` ... `valve[{n_nozzles}]`.  The C works in mm, rad, mm/s, rad/s (`c/airjet_controller.h`).

## Timing
Every {period:g} s (the plant FMU's step).  In a master that exchanges values between steps
(fmpy's SSP runner, libcosim) the plant applies over period k the command computed from the
sample at t_(k-1) (one period of computation delay); the controller FMU ignores its first
step's inputs, so the valves stay closed over the first two periods.  `native_trajectory.npz`
is AirJet's own master under that timing: `t` (s), `state` (x, y in mm, theta in rad, vx, vy
in mm/s, omega in rad/s, one row per instant) and `valves` (one row per period).

## Run the closed loop
libcosim (`pip install libcosimpy`; it reads the parameter set and the {period:g} s step from the SSP):

    from libcosimpy.CosimExecution import CosimExecution
    ex = CosimExecution.from_ssp_file("AirJetClosedLoop.ssp")
    ex.simulate_until(int({stop_time} * 1e9))                # ns

fmpy (`pip install fmpy`):

    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet
    # the plant's start parameters are in SystemStructure.ssd (ParameterBindings); fmpy needs them passed:
    result = simulate_ssp("AirJetClosedLoop.ssp", stop_time={stop_time}, step_size={step_size},
                          parameter_set=ParameterSet(parameters=[Parameter(name="plant.x0", value=...), ...]))

## Compile the C
See `c/README.md`: `gcc -std=c99 -O2 -Wall -Wextra -Werror -ffp-contract=off -c c/*.c`
(`replay.c` is a host tool); a cell of a smart surface needs only `airjet_cell.c` and its own
`c/cells/cell_NNN.c` (32 bytes of table).
"""


def _guid(fmu: Path) -> str:
    from fmpy import read_model_description

    return read_model_description(str(fmu), validate=False).guid


def bundle(policy: str, out: Path, *, task: str | None = None, parameters: dict | None = None,
           reading: str | None = None, seed: int = 1) -> list[Path]:
    """``airjet bundle``: plant FMUs, controller FMU, SSP, C sources and a README for a partner, into ``out``."""
    from co_sim.core.plant import fmu_home
    from co_sim.runs.lifecycle import OutputFolder, graceful_stop

    ex = exportable(policy, task, parameters, reading)
    with graceful_stop(), OutputFolder(out, "bundle") as folder:  # SIGINT / SIGTERM: nothing half-written
        stage = folder.stage
        files = _write_c(ex, stage / "c")
        fmu = _controller_fmu(ex, stage)
        fmus3 = _build_fmus3(ex, stage)
        ssp, trajectory, duration = _closed_loop(ex, stage, fmu, seed)
        plants = [stage / ex.plant_fmu.name]
        shutil.copy2(ex.plant_fmu, plants[0])
        what = {ex.plant_fmu.name: "the plant, FMI 2.0 co-simulation (the binary of the SSP and of the trajectory)"}
        for sub, text in PLANT_VARIANTS.items():
            variant = fmu_home()[0] / sub / ex.plant_fmu.name
            if variant.is_file() and (sub != "release" or _guid(variant) == _guid(ex.plant_fmu)):  # not a stale one
                (stage / sub).mkdir(exist_ok=True)
                shutil.copy2(variant, stage / sub / variant.name)
                plants.append(stage / sub / variant.name)
                what[f"{sub}/{variant.name}"] = text
        rows = [(f"`{p.relative_to(stage)}`", what[str(p.relative_to(stage))]) for p in plants]
        rows += [("`AirJetController.fmu`", "the controller, FMI 2.0 co-simulation (linux64 binary and its C sources)"),
                 ("`fmi3/AirJetController.fmu`", "the controller, FMI 3.0 co-simulation (sensor and valve as arrays)"),
                 ("`fmi3-scalar/AirJetController.fmu`", "the controller, FMI 3.0 co-simulation with scalar sensor_1 "
                  "... and valve_1 ... (connects to fmi3-scalar/ plant, for tools without arrays)"),
                 ("`AirJetClosedLoop.ssp`", f"the closed loop, SSP 1.0: both FMUs, their connections, the "
                  f"{ex.period:g} s step, the plant's start (one episode of {duration:g} s)"),
                 ("`native_trajectory.npz`", "AirJet's own master on the same loop (the trajectory to expect)"),
                 ("`c/`", "the controller as freestanding C99 (`c/README.md`)")]
        text = BUNDLE_README.format(task=ex.task.name, rows="\n".join(f"| {a} | {b} |" for a, b in rows),
                                    provenance="\n".join(f"- {k}: {v}" for k, v in ex.provenance.items()),
                                    n_nozzles=ex.controller.n_nozzles, stop_time=f"{duration:g}", period=ex.period,
                                    step_size=repr(ex.period))
        (stage / "README.md").write_text(text)
        written = [*files, fmu, *fmus3, ssp, *plants, trajectory, stage / "README.md"]
        folder.commit()
    return [out / p.relative_to(stage) for p in written]
