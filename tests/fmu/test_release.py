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
from conftest import BUILD, ROOT, compile_harness, fmu_path
from fmpy import read_model_description
from test_fmu_conformance import FMI2_CS_FUNCTIONS

from co_sim import REAL_OUTPUTS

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
    mod.release(BUILD, fmi3_scalar=False)  # the scalar variant's binaries are not what these tests read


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
    return compile_harness("fmi_harness.c", out, cc)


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
          + ("bit-identical" if np.array_equal(xa, xb)
             else f"max relative difference {np.abs(xa - xb).max() / np.abs(xa).max():.1e}"))
    assert np.abs(xa - 0.0075).max() > 1e-4  # the part moved
    assert np.allclose(xa, xb, rtol=1e-12, atol=0)


def fmi3_functions() -> set[str]:
    import re

    import fmpy

    header = (Path(fmpy.__file__).parent / "c-code" / "fmi3Functions.h").read_text()
    return set(re.findall(r"FMI3_Export\s+\w+TYPE\s+(fmi3\w+);", header))


@pytest.mark.parametrize("layout", ["surface", "strip"])
def test_fmi3_release_binaries_export_every_fmi3_function(tmp_path, layout):
    ident = f"AirJet{layout.capitalize()}"
    with zipfile.ZipFile(RELEASE / "fmi3" / f"{ident}.fmu") as z:
        z.extractall(tmp_path)
    want = fmi3_functions()
    assert len(want) == 75
    assert exports_elf(tmp_path / "binaries" / "x86_64-linux" / f"{ident}.so") == want
    assert exports_elf(tmp_path / "binaries" / "aarch64-linux" / f"{ident}.so") == want
    assert exports_dll(tmp_path / "binaries" / "x86_64-windows" / f"{ident}.dll") == want


def test_fmi3_aarch64_binary_under_qemu_gives_the_x86_64_trajectory(tmp_path):
    for cc, exe in (("gcc", "h_x86"), ("aarch64-linux-gnu-gcc", "h_arm")):
        compile_harness("fmi3_harness.c", tmp_path / exe, cc)
    with zipfile.ZipFile(RELEASE / "fmi3" / "AirJetSurface.fmu") as z:
        z.extractall(tmp_path / "fmu")
    md = read_model_description(str(RELEASE / "fmi3" / "AirJetSurface.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    args = [md.guid, *(str(vr[k]) for k in ("x0", "y0", "valve", "x", "y")), "96", "300", "0.0075", "0.0075"]
    a = subprocess.run([str(tmp_path / "h_x86"), str(tmp_path / "fmu/binaries/x86_64-linux/AirJetSurface.so"), *args],
                       capture_output=True, text=True, check=True).stdout.split()
    b = subprocess.run(["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu", str(tmp_path / "h_arm"),
                        str(tmp_path / "fmu/binaries/aarch64-linux/AirJetSurface.so"), *args],
                       capture_output=True, text=True, check=True, timeout=600).stdout.split()
    xa, xb = np.array(a, float), np.array(b, float)
    print(f"\nFMI 3.0 x86_64 final (x, y) = {xa}, aarch64 under qemu = {xb}: "
          f"{'bit-identical' if np.array_equal(xa, xb) else 'differ'}")
    assert np.abs(xa - 0.0075).max() > 1e-4
    assert np.allclose(xa, xb, rtol=1e-12, atol=0)


def _state_harness(cc: str, out: Path) -> Path:
    return compile_harness("state_harness.c", out, cc)


@pytest.mark.parametrize("saver, loader", [("x86_64", "aarch64"), ("aarch64", "x86_64")])
def test_a_state_serialized_on_one_machine_continues_on_the_other(tmp_path, saver, loader):
    """A state serialized by the x86_64 build, restored by the aarch64 build under qemu (and the reverse), continues on
    the saving machine's trajectory."""
    md = read_model_description(str(fmu_path("surface")))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    groups = [["x0", "y0"], [f"valve[{i + 1}]" for i in range(96)], list(REAL_OUTPUTS),
              [f"sensor[{j + 1}]" for j in range(100)]]
    (tmp_path / "vr.txt").write_text("\n".join(f"{len(g)} " + " ".join(str(vr[n]) for n in g) for g in groups))
    with zipfile.ZipFile(RELEASE / "AirJetSurface.fmu") as z:
        z.extract("binaries/linux64/AirJetSurface.so", tmp_path)
    run = {
        "x86_64": [str(_state_harness("gcc", tmp_path / "h_x86")), str(tmp_path / "binaries/linux64/AirJetSurface.so")],
        "aarch64": ["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu",
                    str(_state_harness("aarch64-linux-gnu-gcc", tmp_path / "h_arm")),
                    str(RELEASE / "aarch64-linux" / "AirJetSurface.so")],
    }
    state = tmp_path / "state.bin"
    n = "60"  # periods before and after the move (qemu is slow)
    whole = subprocess.run([*run[saver], md.guid, str(tmp_path / "vr.txt"), "save", str(state), n],
                           capture_output=True, text=True, check=True, timeout=600).stdout.split()
    moved = subprocess.run([*run[loader], md.guid, str(tmp_path / "vr.txt"), "load", str(state), n],
                           capture_output=True, text=True, timeout=600)
    assert moved.returncode == 0, moved.stderr
    a, b = np.array(whole, float), np.array(moved.stdout.split(), float)
    print(f"\nsaved on {saver}, continued on {loader}: "
          + ("bit-identical" if np.array_equal(a, b)
             else f"max relative difference {np.abs(a - b).max() / np.abs(a).max():.1e}")
          + f" ({state.stat().st_size} bytes)")
    assert np.abs(a[:2] - 0.0075).max() > 1e-4  # the part moved
    assert np.allclose(a, b, rtol=1e-12, atol=0)
