"""The C harnesses of benchmarks/ (fmi_harness.c, fmi3_harness.c, state_harness.c, memcheck_harness.c), compiled
one way: here.

Each harness steps an FMU every sample period; the period is not typed in the C: it is the plant FMU's
DefaultExperiment stepSize, read by :func:`co_sim.core.fmu_files.fmu_period` and given to the compiler as
``-DAIRJET_SAMPLE_PERIOD`` (the harnesses refuse to compile without it).  Used by benchmarks and tests alike
(tests put this folder on ``sys.path``).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent


def compile_harness(source: str, out: Path, cc: str = "gcc", *, debug: bool = False) -> Path:
    """``benchmarks/<source>`` compiled by ``cc`` into ``out`` against fmpy's FMI headers, with the plant's sample
    period; ``debug``: -O1 -g (for valgrind) instead of -O2.  Returns ``out``."""
    import fmpy

    from co_sim.core.plant import fmu_period

    include = Path(fmpy.__file__).parent / "c-code"
    flags = ["-O1", "-g"] if debug else ["-O2"]
    subprocess.run([cc, *flags, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Werror", f"-I{include}",
                    f"-DAIRJET_SAMPLE_PERIOD={fmu_period('surface')!r}", str(HERE / source), "-o", str(out), "-ldl"],
                   check=True)
    return out
