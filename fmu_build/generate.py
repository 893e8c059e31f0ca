"""Generate, from one layout file, everything that must agree with it.

For a layout (``layouts/<name>.json``) the package ``airjet_gen`` writes into an FMU folder
the model description (FMI 2.0 or 3.0), the C tables (``sources/config.h``,
``sources/layout.c``, the FMI 3.0 variable table and stubs), ``resources/layout.json`` and
``documentation/``; and, for the Modelica package, the generated layouts.  The variable
table (``airjet_gen/variables.py``) is the single source of the FMU's interface.  Only the
standard library is used, so a partner can run it anywhere.

Usage::

    python fmu_build/generate.py [--modelica modelica/AirJet]

writes the generated Modelica files; ``fmu_build/build.py`` writes the FMU folders.
"""

from __future__ import annotations

import argparse
from pathlib import Path

# airjet_gen: beside this script (run as one, its folder is on the path) or the installed package
from airjet_gen.fmu import FMI3_SOURCES, MODEL_SOURCES, SRC, generate, generate3
from airjet_gen.fmu import fingerprint as _fingerprint
from airjet_gen.modelica import modelica_files, write_modelica
from airjet_gen.variables import VERSION, variables, variables3

HERE = Path(__file__).resolve().parent

__all__ = [
    "FMI3_SOURCES",
    "MODEL_SOURCES",
    "SRC",
    "VERSION",
    "_fingerprint",
    "generate",
    "generate3",
    "main",
    "modelica_files",
    "variables",
    "variables3",
    "write_modelica",
]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Generate the Modelica layout files from fmu_build/layouts/.")
    parser.add_argument("--modelica", type=Path, default=HERE.parent / "modelica" / "AirJet",
                        help="the AirJet Modelica package folder (default: modelica/AirJet)")
    for path in write_modelica(parser.parse_args(argv).modelica):
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
