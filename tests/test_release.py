"""Release binaries for partner platforms: exports of every binary, and the aarch64 library under qemu.

Runs when the cross compilers are present (``make test`` installs them on Debian as root;
``make release`` builds the FMUs); skipped otherwise.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description

from co_sim import REAL_OUTPUTS
from conftest import BUILD, ROOT, fmu_path
from test_fmu_conformance import FMI2_CS_FUNCTIONS

TOOLS = ("x86_64-w64-mingw32-gcc", "aarch64-linux-gnu-gcc", "qemu-aarch64")
pytestmark = pytest.mark.skipif(any(shutil.which(t) is None for t in TOOLS),
                                reason="cross compilers or qemu-user missing (apt-get install gcc-mingw-w64-x86-64 "
                                       "gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user)")
RELEASE = BUILD / "release"


@pytest.fixture(scope="module", autouse=True)
def release_build():
    """``make release``'s build, into build/release."""
    import importlib.util
    import sys

    sys.path.insert(0, str(ROOT / "fmu_build"))
    spec = importlib.util.spec_from_file_location("airjet_build", ROOT / "fmu_build" / "build.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.release(BUILD)


def exports_elf(path: Path) -> set[str]:
    out = subprocess.run(["nm", "-D", "--defined-only", str(path)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if " T " in line}


def exports_dll(path: Path) -> set[str]:
    out = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(path)], capture_output=True, text=True, check=True)
    text = out.stdout.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    return {line.split()[-1] for line in text.strip().splitlines()}


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_every_release_binary_exports_the_fmi_functions(tmp_path, layout):
    ident = f"AirJet{layout.capitalize()}"
    with zipfile.ZipFile(RELEASE / f"{ident}.fmu") as z:
        z.extractall(tmp_path)
    linux = tmp_path / "binaries" / "linux64" / f"{ident}.so"
    win = tmp_path / "binaries" / "win64" / f"{ident}.dll"
    arm = RELEASE / "aarch64-linux" / f"{ident}.so"
    assert exports_elf(linux) == FMI2_CS_FUNCTIONS
    assert exports_dll(win) == FMI2_CS_FUNCTIONS
    assert exports_elf(arm) == FMI2_CS_FUNCTIONS  # nm reads aarch64 ELF too


def _harness(cc: str, out: Path) -> Path:
    import fmpy

    include = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([cc, "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", f"-I{include}",
                    str(ROOT / "benchmarks" / "fmi_harness.c"), "-o", str(out), "-ldl"], check=True)
    return out


def test_aarch64_library_under_qemu_gives_the_x86_64_trajectory(tmp_path):
    md = read_model_description(str(fmu_path("surface")))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    groups = [["x0", "y0"], [f"valve[{i + 1}]" for i in range(96)], list(REAL_OUTPUTS),
              [f"sensor[{j + 1}]" for j in range(100)]]
    (tmp_path / "vr.txt").write_text("\n".join(f"{len(g)} " + " ".join(str(vr[n]) for n in g) for g in groups))
    np.random.default_rng(2024).integers(-1, 2, (200, 96)).astype(np.int32).tofile(tmp_path / "patterns.bin")
    args = [md.guid, str(tmp_path / "vr.txt"), str(tmp_path / "patterns.bin"), "300", "100", "0.0075", "0.0075"]
    x86 = _harness("gcc", tmp_path / "harness_x86")
    arm = _harness("aarch64-linux-gnu-gcc", tmp_path / "harness_arm")
    with zipfile.ZipFile(RELEASE / "AirJetSurface.fmu") as z:
        z.extract("binaries/linux64/AirJetSurface.so", tmp_path)
    a = subprocess.run([str(x86), str(tmp_path / "binaries/linux64/AirJetSurface.so"), *args],
                       capture_output=True, text=True, check=True).stdout.split()
    b = subprocess.run(["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu", str(arm),
                        str(RELEASE / "aarch64-linux" / "AirJetSurface.so"), *args],
                       capture_output=True, text=True, check=True, timeout=600).stdout.split()
    xa, xb = np.array(a[1:], float), np.array(b[1:], float)
    print(f"\nx86_64 final (x, y) = {xa}, aarch64 under qemu = {xb}, "
          f"{'bit-identical' if np.array_equal(xa, xb) else f'max relative difference {np.abs(xa - xb).max() / np.abs(xa).max():.1e}'}")
    assert np.abs(xa - 0.0075).max() > 1e-4  # the part moved
    assert np.allclose(xa, xb, rtol=1e-12, atol=0)
