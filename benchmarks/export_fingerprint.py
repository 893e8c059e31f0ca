"""Fingerprints of what AirJet exports and studies, bit for bit: run it on two checkouts and diff the outputs.

Usage::

    python benchmarks/export_fingerprint.py OUT > after.txt      # in one checkout; OUT: a scratch folder
    diff before.txt after.txt

Bundles three built-in controllers (pvf on conveying and on conveying-local, dvf on stabilization), then prints
the SHA-256 (16 hex digits) of AirJet's own trajectory of each closed loop (``native_trajectory.npz``) and of
the closed loop run in other masters from the bundle's FMUs: fmpy's SSP runner (FMI 2.0), fmpy's FMI 3.0 slaves
(array and scalar builds) and libcosim where it is installed.  Then a small ``table1`` (2 runs of 10 episodes)
and ``compare --quick``: their CSV and Markdown tables.  Wall times and figures are not fingerprinted.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np

from co_sim.interop import export as ex

BUNDLES = [("pvf", "conveying"), ("dvf", "stabilization"), ("pvf", "conveying-local")]
N_STEPS = 300


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _arrays(run: dict) -> str:
    return " ".join(f"{k}={_sha(np.ascontiguousarray(run[k]).tobytes())}" for k in ("state", "valves"))


def _airjet(*args: str) -> None:
    subprocess.run([sys.executable, "-c", "from co_sim.cli import program; program()", *args], check=True,
                   stdout=subprocess.DEVNULL)


def bundles(out: Path) -> None:
    for policy, task in BUNDLES:
        d = out / f"{policy}-{task}"
        _airjet("bundle", "--policy", policy, "--task", task, "--out", str(d), "--force")
        ssp = d / "AirJetClosedLoop.ssp"
        print(d.name, "native", _sha((d / "native_trajectory.npz").read_bytes()))
        print(d.name, "fmpy-ssp", _arrays(ex.run_ssp_fmpy(ssp, N_STEPS)))
        parameters = ex._ssp_parameters(ssp)
        for build in ("fmi3", "fmi3-scalar"):
            plant = next(p for p in (d / build).glob("*.fmu") if p.name != "AirJetController.fmu")
            run = ex.run_fmi3_closed_loop(plant, d / build / "AirJetController.fmu", parameters, N_STEPS)
            print(d.name, f"fmpy-{build}", _arrays(run))
        try:
            print(d.name, "libcosim", _arrays(ex.run_ssp_libcosim(ssp, N_STEPS)))
        except ImportError as e:
            print(d.name, "libcosim", f"not run ({e})")


def studies(out: Path) -> None:
    _airjet("table1", "--runs", "2", "--episodes", "10", "--eval-episodes", "3", "--out", str(out / "table1"),
            "--force")
    _airjet("compare", "--quick", "--out", str(out / "compare"), "--force")
    for name in ("table1/table1.csv", "table1/table1.md", "compare/tables.md",
                 "compare/policies/conveying/history.csv", "compare/policies/stabilization/history.csv"):
        print(name, _sha((out / name).read_bytes()))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python benchmarks/export_fingerprint.py OUT")
    out = Path(sys.argv[1])
    bundles(out)
    studies(out)
