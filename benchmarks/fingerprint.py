"""Fingerprints of the built FMUs: their model descriptions and trajectories, bit for bit.

Usage::

    python benchmarks/fingerprint.py [--build build] > before.txt
    # ... refactor, rebuild ...
    python benchmarks/fingerprint.py [--build build] > after.txt && diff before.txt after.txt

Prints one line per item: the SHA-256 of each FMU's ``modelDescription.xml`` and of the
raw bytes of trajectories simulated with fmpy (both FMI versions, two valve patterns,
failures on).  Any change of a bit shows as a diff.

``--numerics NAME`` runs the trajectories under that numerics (the FMU parameter ``numerics``;
default: the FMU's own).  Issue 39 made switch-located the default, which changed every
trajectory on purpose: ``--numerics paper-ode45`` on a build after it gives the trajectories the
default gave before it, bit for bit (a build without the parameter runs its only numerics, so the
same command serves both sides of the diff).

``--mask-identity`` hashes each model description with its identity masked: the GUID /
instantiation token (a hash of the C sources, so any change of a source changes it) and
the list of source files (``SourceFiles``).  What is left is the interface: variables,
units, categories, capabilities and the default experiment.
"""

from __future__ import annotations

import argparse
import hashlib
import re
import zipfile
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def masked(xml: bytes) -> bytes:
    """A model description with its GUID / instantiation token and its source-file list masked."""
    text = xml.decode("utf-8")
    text = re.sub(r'(guid|instantiationToken)="[^"]*"', r'\1="*"', text)
    text = re.sub(r"<SourceFiles>.*?</SourceFiles>", "<SourceFiles/>", text, flags=re.S)
    return text.encode("utf-8")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=Path, default=Path("build"))
    parser.add_argument("--mask-identity", action="store_true",
                        help="hash the model descriptions with the GUID/token and the source list masked")
    parser.add_argument("--numerics", choices=("switch-located", "paper-ode45"),
                        help="the numerics of the trajectories (default: the FMU's own)")
    args = parser.parse_args()
    fmus = sorted(args.build.glob("*.fmu")) + sorted((args.build / "fmi3").glob("*.fmu"))
    has_numerics = {}
    for fmu in fmus:
        with zipfile.ZipFile(fmu) as z:
            xml = z.read("modelDescription.xml")
            has_numerics[fmu] = b'name="numerics"' in xml
            print(f"{fmu.relative_to(args.build)} modelDescription.xml "
                  f"{_sha(masked(xml) if args.mask_identity else xml)}")
    cases = {
        "strip": ({"y0": 0.004, "failure_probability": 0.05, "seed": 7}, "valve", 38),
        "surface": ({"x0": 0.0075, "y0": 0.0015, "vx0": -0.03, "seed": 3}, "valve", 96),
    }
    for fmu in fmus:
        key = "strip" if "Strip" in fmu.name else "surface"
        start, _, n = cases[key]
        fmi3 = "fmi3" in fmu.parts
        for pattern in ("east", "alternate"):
            valves = np.ones(n, dtype=int) if pattern == "east" else np.array([(-1) ** i for i in range(n)])
            values = dict(start)
            if args.numerics and has_numerics[fmu]:
                values["numerics"] = ("switch-located", "paper-ode45").index(args.numerics)
            if fmi3:
                values["valve"] = [int(v) for v in valves]
            else:
                values.update({f"valve[{i + 1}]": int(v) for i, v in enumerate(valves)})
            res = simulate_fmu(str(fmu), stop_time=2.0, output_interval=0.01, start_values=values,
                               output=["x", "y", "theta", "vx", "vy", "omega", "F_Tx", "F_Ty", "M_T"])
            arr = np.stack([res[name] for name in res.dtype.names[1:]])
            print(f"{fmu.relative_to(args.build)} trajectory/{pattern} {_sha(arr.tobytes())} "
                  f"y(2 s) = {arr[1, -1]!r}")


if __name__ == "__main__":
    main()
