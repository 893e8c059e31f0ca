"""The FMUs in other FMI tools: libcosim (Open Simulation Platform) and FMU Manipulation Toolbox's checker."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import fmu_path
from fmpy import read_model_description

from co_sim import Plant

START = {"x0": 0.006, "y0": 0.007, "theta0": 0.2, "vx0": 0.01, "seed": 5, "failure_probability": 0.05}
N_STEPS = 80


def schedule(n_nozzles: int) -> np.ndarray:
    return np.random.default_rng(4).integers(-1, 2, (N_STEPS, n_nozzles))


def run_fmpy(layout: str) -> np.ndarray:
    with Plant(layout, START) as p:
        p.reset()
        rows = []
        for v in schedule(p.layout.n_nozzles):
            p.step(v)
            rows.append(p.outputs[:6].copy())
    return np.array(rows)


def run_libcosim(layout: str) -> np.ndarray:
    libcosim = pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    del libcosim
    log_output_level(CosimLogLevel.WARNING)
    path = str(fmu_path(layout))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=10_000_000)  # ns: 0.01 s
    slave = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name="plant"))
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    override = CosimManipulator.create_override()
    ex.add_manipulator(override)
    for name, value in START.items():
        if types[name] == "Integer":
            ex.integer_initial_value(slave, vr[name], int(value))
        else:
            ex.real_initial_value(slave, vr[name], float(value))
    n = sum(1 for v in md.modelVariables if v.name.startswith("valve["))
    valves = [vr[f"valve[{i + 1}]"] for i in range(n)]
    out_vr = [vr[k] for k in ("x", "y", "theta", "vx", "vy", "omega")]
    rows = []
    for v in schedule(n):
        override.slave_integer_values(slave, valves, v.tolist())
        assert ex.step()
        rows.append(observer.last_real_values(slave, out_vr))
    return np.array(rows)


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_libcosim_gives_the_fmpy_trajectory(layout):
    a, b = run_fmpy(layout), run_libcosim(layout)
    assert np.abs(a[-1, :2] - a[0, :2]).max() > 1e-4  # the part moves
    rel = np.abs(a - b) / np.maximum(np.abs(a), 1e-12)
    print(f"\n{layout}: max relative difference libcosim vs fmpy {rel.max():.2e} "
          f"({'bit-identical' if np.array_equal(a, b) else 'not bit-identical'})")
    assert rel.max() <= 1e-12


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_fmu_manipulation_toolbox_reports_the_fmu_compliant(layout):
    fmutool = Path(sys.executable).parent / "fmutool"
    if not fmutool.exists():
        pytest.skip("fmu-manipulation-toolbox is not installed")
    r = subprocess.run([str(fmutool), "-input", str(fmu_path(layout)), "-check"], capture_output=True, text=True,
                       timeout=300)
    text = r.stdout + r.stderr
    assert "This FMU seems to be compliant with FMI-2.0" in text, text
    assert "No semantic error against the FMI-2 standard" in text, text
    assert "ERROR" not in text.upper().replace("NO SEMANTIC ERROR", "")
