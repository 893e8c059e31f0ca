"""The plant FMUs in the FMI Cross-Check layout: what FMU providers show tool vendors.

``python -m co_sim.interop.cross_check --out DIR`` (``make cross-check``) writes, for each plant FMU (strip,
surface), FMI version (2.0, 3.0) and the platform built::

    DIR/fmus/<2.0|3.0>/cs/<platform>/AirJet/<version>/<Model>/
        <Model>.fmu  <Model>_in.csv  <Model>_ref.csv  <Model>_ref.opt  ReadMe.md  LICENSE.txt

The scenario (``_in.csv``) drives the valves through switches: every y-jet blowing north, then south, then the
task's static field (every x-jet east), with the FMU's parameters as shipped (failures on: 5 % of the faces'
forces fail per 10 ms cell).  The reference (``_ref.csv``: x, y, theta every period) is AirJet's own run
(:class:`co_sim.core.plant.Plant`, one step per period).  ``_ref.opt`` states the step, the times and the relative
tolerance a tool's result is judged with.  :func:`validate` runs fmpy's own validator of a vendor tree.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

__all__ = ["write_cross_check", "validate", "scenario", "MODELS"]

#: the plant FMUs of the tree: layout -> model name
MODELS = {"strip": "AirJetStrip", "surface": "AirJetSurface"}
#: the scenario's phases, s: north, south, the static field
PHASES = (0.5, 1.0, 2.0)
#: the relative tolerance a tool's result is judged with (_ref.opt): far above the plant's own accuracy (1 um)
REL_TOL = 1e-4
OUTPUTS = ("x", "y", "theta")


def scenario(layout, period: float) -> tuple[np.ndarray, np.ndarray]:
    """(times, valves): the valves of each period, ``valves[k]`` over [t_k, t_k+1), for a plant's layout and period."""
    n = round(PHASES[-1] / period)
    t = np.arange(n) * period
    axis_y = layout.nozzle_axis == 1
    field = np.where(axis_y, np.sign(9.5 - layout.nozzle_xy[:, 1]), 1).astype(np.int32)
    valves = np.empty((n, layout.n_nozzles), dtype=np.int32)
    for k, tk in enumerate(t):
        if tk < PHASES[0] - 1e-12:
            valves[k] = np.where(axis_y, 1, 0)
        elif tk < PHASES[1] - 1e-12:
            valves[k] = np.where(axis_y, -1, 0)
        else:
            valves[k] = field
    return t, valves


def _reference(fmu: Path, valves: np.ndarray) -> np.ndarray:
    """AirJet's own run: x, y, theta at t_0 .. t_n (one step per period)."""
    from co_sim.core.plant import Plant

    rows = []
    with Plant(str(fmu)) as plant:
        plant.reset()
        rows.append(plant.outputs[:3].copy())
        for v in valves:
            plant.step(v)
            rows.append(plant.outputs[:3].copy())
    return np.array(rows)


def _csv(path: Path, header: list[str], rows) -> None:
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(repr(float(v)) if isinstance(v, float) else str(v) for v in r) + "\n")


def write_cross_check(out: Path, build: Path | None = None) -> list[Path]:
    """The tree under ``out`` (its ``fmus/`` part) for the FMUs in ``build`` (default: the FMUs in use); the model
    folders written."""
    import airjet_ctrl
    from co_sim.core.plant import fmu_home, fmu_layout, fmu_period

    build = Path(build) if build is not None else fmu_home()[0]
    version = airjet_ctrl.__version__
    written = []
    for layout_name, model in MODELS.items():
        fmu2 = build / f"{model}.fmu"
        layout = fmu_layout(str(fmu2))
        period = fmu_period(str(fmu2))
        t, valves = scenario(layout, period)
        ref = _reference(fmu2, valves)
        times = np.append(t, t[-1] + period)
        # FMI 3.0: the scalar build (valve_1 ...), whose names a CSV column can carry
        for fmi, folder, fmu in (("2.0", "linux64", fmu2),
                                 ("3.0", "x86_64-linux", build / "fmi3-scalar" / f"{model}.fmu")):
            if not fmu.is_file():
                continue
            d = Path(out) / "fmus" / fmi / "cs" / folder / "AirJet" / version / model
            d.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(fmu, d / f"{model}.fmu")
            names = [f"valve[{i + 1}]" if fmi == "2.0" else f"valve_{i + 1}" for i in range(layout.n_nozzles)]
            # the last row repeats the last valves: the table covers the stop time
            _csv(d / f"{model}_in.csv", ["time", *names],
                 [[repr(float(tk)), *map(int, v)] for tk, v in zip(times, np.vstack([valves, valves[-1:]]))])
            _csv(d / f"{model}_ref.csv", ["time", *OUTPUTS], [[repr(float(tk)), *map(float, r)]
                                                              for tk, r in zip(times, ref)])
            (d / f"{model}_ref.opt").write_text(f"StepSize,{period!r}\nStartTime,0.0\nStopTime,{float(times[-1])!r}\n"
                                                f"RelTol,{REL_TOL!r}\n")
            (d / "ReadMe.md").write_text(_readme(model, layout_name, fmi, period))
            (d / "LICENSE.txt").write_text(_LICENSE)
            written.append(d)
    return written


def _readme(model: str, layout: str, fmi: str, period: float) -> str:
    return f"""# {model} (FMI {fmi}, co-simulation), AirJet

The distributed-air-jet micromanipulator of Matignon et al. (section 2.2, appendix A), layout `{layout}`:
valves (Integer -1/0/+1) in, the part's x, y, theta out.

- `{model}_in.csv`: the valves every {period:g} s: every y-jet north (0-{PHASES[0]:g} s), south
  ({PHASES[0]:g}-{PHASES[1]:g} s), then the static field (y-jets towards y = 9.5 mm, x-jets east); parameters as
  shipped (failures on).
- `{model}_ref.csv`: AirJet's own run, one step per period (`co_sim.core.plant.Plant`).
- `{model}_ref.opt`: step {period:g} s; a result is judged with a relative tolerance of {REL_TOL:g}.

The FMU's trajectory is its own: whatever tolerance the importer passes (an importer's tolerance may only tighten
the FMU's accuracy), the same inputs give the same trajectory, within 1 um of the model's exact solution.
Written by `python -m co_sim.interop.cross_check` (`make cross-check`).
"""


_LICENSE = """AirJet plant FMU: part of the AirJet project. Distributed with the AirJet sources under the license of the
project (see the project's LICENSE or pyproject.toml); the model follows Matignon, Laurent, Le Fort-Piat and Chapuis.
"""


def validate(out: Path) -> tuple[int, list[str]]:
    """fmpy's validator of a vendor tree (``fmpy.cross_check.validate_vendor_repo.validate_repo``): the FMUs it
    validated (it knows FMI 1.0 and 2.0) and its problems."""
    from fmpy.cross_check.validate_vendor_repo import validate_repo

    n_fmus, _, problems = validate_repo(str(out))
    return n_fmus, list(problems)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, required=True, help="the tree's root (its fmus/ folder is written)")
    p.add_argument("--build", type=Path, default=None, help="the FMUs' folder (default: the FMUs in use)")
    args = p.parse_args(argv)
    written = write_cross_check(args.out, args.build)
    n_fmus, problems = validate(args.out)
    for d in written:
        print(d)
    print(f"{len(written)} models ({n_fmus} model folders seen by fmpy's validator, which checks FMI 1.0 and 2.0): "
          f"{len(problems)} problems")
    for problem in problems:
        print("  " + problem)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
