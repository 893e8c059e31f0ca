"""The FMUs in other FMI tools: libcosim (Open Simulation Platform) and FMU Manipulation Toolbox's checker."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import fmu_path, run_libcosim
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


def run_libcosim_schedule(layout: str) -> np.ndarray:
    n = sum(1 for v in read_model_description(str(fmu_path(layout))).modelVariables if v.name.startswith("valve["))
    return run_libcosim(fmu_path(layout), START, schedule(n))


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_libcosim_gives_the_fmpy_trajectory(layout):
    a, b = run_fmpy(layout), run_libcosim_schedule(layout)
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
