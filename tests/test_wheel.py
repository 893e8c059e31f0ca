"""The package a Python user installs: sdist and wheels, installed into a fresh venv.

``fmu_build/wheels.py`` (what ``make wheel`` runs) from the checkout: the sdist, the x86_64
wheel and, with Debian's cross compiler, the aarch64 one (the wheel's build step compiles the
FMUs and the step shim with ``$CC``, setup.py), each repaired by auditwheel to the manylinux
tag of the glibc its binaries need, the FMUs' included.  The x86_64 wheel installed into a
fresh virtual environment outside the checkout (no system site packages, no PYTHONPATH, no
AIRJET_FMU_DIR, no extra: no Gymnasium), and from another folder: ``airjet simulate`` on both
tasks, ``airjet fmu-info --where``, ``airjet fmu-info`` on an installed FMU, ``airjet export``,
a few periods through ``co_sim.Plant``.  The installed FMUs are the ones ``make fmus`` builds
in the checkout (same GUID, same bytes), and the wheel built from the sdist holds the same
files.  The aarch64 wheel's FMU binaries run under qemu-user and give the x86_64 trajectory.
Slow (about 3 minutes: four builds, one install); ``-m 'not wheel'`` leaves it out.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tarfile
import time
import venv
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import BUILD, ROOT, compile_harness

pytestmark = pytest.mark.wheel
WHEELS = ROOT / "fmu_build" / "wheels.py"
HOST = {"amd64": "x86_64", "arm64": "aarch64"}.get(platform.machine().lower(), platform.machine().lower())
CROSS = ("aarch64-linux-gnu-gcc", "qemu-aarch64")
need_cross = pytest.mark.skipif(any(shutil.which(t) is None for t in CROSS) or HOST != "x86_64",
                                reason="no aarch64 wheel here: aarch64-linux-gnu-gcc or qemu-aarch64 missing "
                                       "(make system-deps installs gcc-aarch64-linux-gnu and qemu-user), or not an "
                                       "x86_64 machine")

FMUS = ("AirJetSurface.fmu", "AirJetStrip.fmu", "fmi3/AirJetSurface.fmu", "fmi3/AirJetStrip.fmu")
DATA = "co_sim/_data/"
#: the environment of every command run in the installed venv: nothing that points at the checkout
CLEAN_ENV = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AIRJET_FMU_DIR", "VIRTUAL_ENV",
                                                              "PYTHONHOME")}


def _run(cmd, cwd, timeout=600, check=True, env=None) -> subprocess.CompletedProcess:
    r = subprocess.run([str(c) for c in cmd], check=False, cwd=cwd, env=env or CLEAN_ENV, capture_output=True,
                       text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, cmd))} failed ({r.returncode}):\n"
                             f"{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return r


class Dist:
    """The sdist, the wheels (this machine's, the aarch64 one when it can be built), the wheel built from the sdist,
    and the venv the wheel is installed into."""

    def __init__(self, tmp: Path):
        self.tmp = tmp
        t0 = time.perf_counter()
        _run([sys.executable, WHEELS, "--outdir", tmp / "dist"], tmp)  # what `make wheel` runs
        self.build_seconds = time.perf_counter() - t0
        (self.sdist,) = (tmp / "dist").glob("airjet-*.tar.gz")
        (self.wheel,) = (tmp / "dist").glob(f"airjet-*_{HOST}.whl")
        self.wheels = {HOST: self.wheel, **{"aarch64": p for p in (tmp / "dist").glob("airjet-*_aarch64.whl")}}
        with tarfile.open(self.sdist) as tar:
            tar.extractall(tmp / "unpacked", filter="data")
        (src,) = (tmp / "unpacked").iterdir()
        _run([sys.executable, WHEELS, "--src", src, "--outdir", tmp / "dist_from_sdist", "--no-sdist", "--no-cross"],
             tmp)
        (self.wheel_from_sdist,) = (tmp / "dist_from_sdist").glob("airjet-*.whl")
        self.venv = tmp / "venv"
        venv.create(self.venv, with_pip=True)  # fresh: no system site packages
        self.python, self.airjet = self.venv / "bin" / "python", self.venv / "bin" / "airjet"
        _run([self.python, "-m", "pip", "install", "--quiet", self.wheel], tmp)
        self.work = tmp / "elsewhere"  # outside the checkout and outside the venv
        self.work.mkdir()
        where = "import co_sim, pathlib; print(pathlib.Path(co_sim.__file__).parent)"
        self.site = Path(_run([self.python, "-c", where], self.work).stdout.strip())


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Dist:
    return Dist(tmp_path_factory.mktemp("wheel"))


def _members(wheel: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(wheel) as z:
        return {n: z.read(n) for n in z.namelist() if n.startswith(DATA)}


def _guid(fmu_bytes_or_path) -> str:
    import io

    src = io.BytesIO(fmu_bytes_or_path) if isinstance(fmu_bytes_or_path, bytes) else fmu_bytes_or_path
    with zipfile.ZipFile(src) as z:
        xml = z.read("modelDescription.xml").decode()
    return re.search(r'(?:guid|instantiationToken)="([^"]+)"', xml)[1]


def test_the_wheel_is_a_binary_wheel_carrying_fmus_shim_layouts_and_modelica(dist):
    assert not dist.wheel.name.endswith("-none-any.whl")
    tag = re.fullmatch(rf"airjet-[\d.]+-py3-none-(manylinux_2_\d+_{HOST})\.whl", dist.wheel.name)
    assert tag, dist.wheel.name
    with zipfile.ZipFile(dist.wheel) as z:
        names = set(z.namelist())
        wheel_meta = next(z.read(n).decode() for n in names if n.endswith(".dist-info/WHEEL"))
        metadata = next(z.read(n).decode() for n in names if n.endswith(".dist-info/METADATA"))
    assert "Root-Is-Purelib: false" in wheel_meta and f"Tag: py3-none-{tag[1]}" in wheel_meta.splitlines()
    for name in [*FMUS, "libairjet_step.so"]:
        assert DATA + "fmus/" + name in names
    assert {DATA + "layouts/surface.json", DATA + "layouts/strip.json"} <= names
    assert DATA + "modelica/AirJet/package.mo" in names and DATA + "modelica/AirJet/Examples/SingleJet.mo" in names
    assert DATA + "fmus/fmi3-scalar/AirJetSurface.fmu" in names
    # the controller exporter: the package airjet_gen, its C as package data, the plant's registry it compiles
    assert {"airjet_gen/__init__.py", "airjet_gen/controllers.py", "airjet_gen/archive.py",
            "airjet_gen/controller_src/airjet_controller.c", "airjet_gen/controller_src/fmi2_controller.c",
            "airjet_gen/controller_src/fmi3_controller.c", "airjet_gen/plant_src/registry.c",
            "airjet_gen/plant_src/registry.h"} <= names
    assert not any(n.startswith(("build/", "fmu_build/", DATA + "test/", DATA + "controllers/", DATA + "airjet_gen/",
                                 DATA + "src/")) for n in names)
    # the core stays lean: rumoca, dask, Gymnasium and PettingZoo only through their extras
    core = [line for line in metadata.splitlines() if line.startswith("Requires-Dist:") and "extra ==" not in line]
    assert core and not any(re.search(r"rumoca|dask|gymnasium|pettingzoo", line) for line in core), core
    assert any("rumoca" in line and 'extra == "modelica"' in line for line in metadata.splitlines())
    for name in ("gymnasium", "pettingzoo"):
        assert any(name in line and 'extra == "envs"' in line for line in metadata.splitlines()), name
    assert dist.wheel.stat().st_size < 5_000_000
    print(f"\nwheel {dist.wheel.name}: {dist.wheel.stat().st_size / 1e3:.0f} kB, sdist + {len(dist.wheels)} wheels "
          f"built and repaired in {dist.build_seconds:.1f} s")


def _audit(wheel: Path) -> dict:
    """fmu_build/wheels.py's report: auditwheel on the wheel with its FMUs' binaries beside them."""
    return json.loads(_run([sys.executable, WHEELS, "--audit", wheel], wheel.parent).stdout)


def _version(symbol_version: str) -> tuple[int, ...]:
    """``GLIBC_2.2.5`` -> (2, 2, 5)."""
    return tuple(int(part) for part in symbol_version.split("_", 1)[1].split("."))


def _glibc(tag: str) -> tuple[int, int]:
    major, minor = re.match(r"manylinux_(\d+)_(\d+)_", tag).groups()
    return int(major), int(minor)


@pytest.mark.parametrize("arch", ["x86_64", pytest.param("aarch64", marks=need_cross)])
def test_each_wheel_carries_the_manylinux_tag_its_binaries_need(dist, arch):
    """auditwheel on all the binaries (the step shim and those inside the FMUs): glibc and libm only, all of the
    wheel's architecture, and the wheel's tag is auditwheel's verdict on them; pip takes it for that platform."""
    wheel = dist.wheels[arch]
    tag = re.fullmatch(rf"airjet-[\d.]+-py3-none-(manylinux_2_\d+_{arch})\.whl", wheel.name)[1]
    report = _audit(wheel)
    fmu_binaries = [p for p in report["binaries"] if ".fmu/binaries/" in p]
    assert len(fmu_binaries) == 6 and DATA + "fmus/libairjet_step.so" in report["binaries"], report["binaries"]
    assert set(report["binaries"].values()) == {arch}, report["binaries"]
    assert report["external_libs"] == {} and set(report["versioned_symbols"]) <= {"libc.so.6", "libm.so.6"}, report
    assert report["overall_tag"] == tag
    plain = json.loads(_run([sys.executable, "-m", "auditwheel", "show", "--json", wheel], wheel.parent).stdout)
    assert plain["external_libs"] == {} and _glibc(plain["overall_tag"]) <= _glibc(tag)  # it sees the shim only
    pip = [sys.executable, "-m", "pip", "install", "--dry-run", "--no-deps", "--ignore-installed",
           "--only-binary=:all:"]
    assert "Would install airjet" in _run([*pip, "--platform", tag, wheel], dist.tmp).stdout
    older = f"manylinux_2_{_glibc(tag)[1] - 1}_{arch}"  # a glibc one release older: refused
    assert _run([*pip, "--platform", older, wheel], dist.tmp, check=False).returncode != 0
    print(f"\n{wheel.name}: auditwheel on its {len(report['binaries'])} binaries: {report['overall_tag']} "
          f"({', '.join(f'{k} {max(v, key=_version)}' for k, v in sorted(report['versioned_symbols'].items()))}); "
          f"auditwheel show on the wheel alone: {plain['overall_tag']}")


def test_the_installed_fmus_are_those_make_fmus_builds(dist):
    members = _members(dist.wheel)
    for name in FMUS:
        installed = dist.site / "_data" / "fmus" / name
        assert installed.read_bytes() == members[DATA + "fmus/" + name]
        assert _guid(installed) == _guid(BUILD / name)
        assert hashlib.sha256(installed.read_bytes()).digest() == hashlib.sha256((BUILD / name).read_bytes()).digest()
    assert (dist.site / "_data" / "fmus" / "libairjet_step.so").read_bytes() == \
        (BUILD / "libairjet_step.so").read_bytes()
    assert (dist.site / "_data" / "layouts" / "surface.json").read_bytes() == \
        (ROOT / "fmu_build" / "layouts" / "surface.json").read_bytes()


def test_the_sdist_carries_the_sources_and_builds_the_same_wheel(dist):
    with tarfile.open(dist.sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for name in ("setup.py", "pyproject.toml", "MANIFEST.in", "fmu_build/build.py", "fmu_build/generate.py",
                 "fmu_build/src/master_step.c", "fmu_build/layouts/surface.json", "fmu_build/layouts/strip.json",
                 "modelica/AirJet/package.mo", "co_sim/core/plant.py", "airjet_ctrl/layout.py"):
        assert name in names, name
    assert not any(n.endswith((".fmu", ".so")) or n.startswith(("build/", "co_sim/_data")) for n in names)
    assert dist.wheel_from_sdist.name == dist.wheel.name
    a, b = _members(dist.wheel), _members(dist.wheel_from_sdist)
    assert sorted(a) == sorted(b) and len(a) > 20
    assert [n for n in a if a[n] != b[n]] == []


def test_fmu_info_where_names_the_installed_package_and_the_override(dist):
    r = _run([dist.airjet, "fmu-info", "--where"], dist.work)
    lines = r.stdout.splitlines()
    assert lines[0] == f"fmus: {dist.site / '_data' / 'fmus'}"
    assert lines[1].startswith("rule: package ")
    assert "missing" not in r.stdout and r.stdout.count(str(dist.site)) == 6
    r = _run([dist.airjet, "fmu-info", "--where"], dist.work, env={**CLEAN_ENV, "AIRJET_FMU_DIR": str(BUILD)})
    rule = "rule: AIRJET_FMU_DIR (the AIRJET_FMU_DIR environment variable)"
    assert r.stdout.splitlines()[:2] == [f"fmus: {BUILD}", rule]
    r = _run([dist.airjet, "fmu-info"], dist.work, check=False)
    assert r.returncode == 2 and "--where" in r.stderr


def test_fmu_info_on_an_installed_fmu(dist):
    for name, version in (("AirJetSurface.fmu", "2.0"), ("fmi3/AirJetStrip.fmu", "3.0")):
        r = _run([dist.airjet, "fmu-info", dist.site / "_data" / "fmus" / name], dist.work)
        assert f"(FMI {version}," in r.stdout.splitlines()[0]
        assert _guid(BUILD / name) in r.stdout
    r = _run([dist.airjet, "fmu-info", "strip"], dist.work)
    assert r.stdout.startswith("AirJetStrip (FMI 2.0") and _guid(BUILD / "AirJetStrip.fmu") in r.stdout


@pytest.mark.parametrize("task,options,fmu", [("conveying", ["--vx0", "-20"], "AirJetSurface.fmu"),
                                              ("stabilization", ["--y0", "5"], "AirJetStrip.fmu")])
def test_airjet_simulate_from_another_folder(dist, task, options, fmu):
    out = dist.work / f"sim_{task}"
    r = _run([dist.airjet, "simulate", "--task", task, "--controller", "pvf", *options, "--duration", "0.5",
              "--out", out.name], dist.work)
    assert f"wrote {out.name}/trajectory.csv" in r.stdout
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) >= 2 and float(rows[0]["t_s"]) == 0 and 0 < float(rows[-1]["t_s"]) <= 0.5 + 1e-9
    assert all(np.isfinite(float(r["x_mm"])) and np.isfinite(float(r["y_mm"])) for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["task"] == task and summary["fmu_guid"] == _guid(BUILD / fmu)
    (run,) = summary["runs"].values()
    assert 0 < run["metrics"]["duration"] <= 0.5
    assert (out / f"{task}_pvf.png").stat().st_size > 1000


PERIODS = """
import json, sys
import numpy as np
import co_sim
from co_sim.core.plant import Plant, fmu_home
from co_sim.interop.modelica_check import MODELICA_ROOT
p = Plant("strip")
p.reset(x0=0.0)
rows = []
for k in range(5):
    p.step(np.ones(p.layout.n_nozzles, dtype=np.int32) * (1 if k % 2 else -1))
    rows.append(p.outputs.tolist())
folder, rule = fmu_home()
print(json.dumps({"time": p.time, "rows": rows, "fast": p._fast is not None, "folder": str(folder), "rule": rule,
                  "co_sim": co_sim.__file__, "modelica": str(MODELICA_ROOT), "guid": p.model_description.guid}))
p.close()
"""


def test_plant_periods_in_the_installed_package_match_the_checkout(dist):
    r = _run([dist.python, "-c", PERIODS], dist.work)
    got = json.loads(r.stdout)
    assert got["co_sim"].startswith(str(dist.site)) and got["rule"] == "package"
    assert got["folder"] == str(dist.site / "_data" / "fmus")
    assert got["fast"], "the installed step shim (libairjet_step.so) was not loaded"
    assert Path(got["modelica"]) == dist.site / "_data" / "modelica" and (Path(got["modelica"]) / "AirJet").is_dir()
    assert got["time"] == pytest.approx(0.05, abs=1e-12)
    assert got["guid"] == _guid(BUILD / "AirJetStrip.fmu")
    from co_sim.core.plant import Plant

    with Plant(BUILD / "AirJetStrip.fmu") as p:  # the checkout's build, the same five periods
        p.reset(x0=0.0)
        rows = []
        for k in range(5):
            p.step(np.ones(p.layout.n_nozzles, dtype=np.int32) * (1 if k % 2 else -1))
            rows.append(p.outputs.tolist())
    assert got["rows"] == rows  # bit for bit


def test_airjet_export_runs_from_the_installed_package(dist):
    """The exporter is the installed package airjet_gen (nothing of the checkout): `airjet export` of a built-in
    controller as C (compiled) and as FMUs, from another folder, at the installed plant's period."""
    where = "import airjet_gen.controllers as g; print(g.__file__); print(g.SRC); print(g.PLANT_SRC)"
    paths = [Path(line) for line in _run([dist.python, "-c", where], dist.work).stdout.split()]
    assert all(p.exists() and p.is_relative_to(dist.site.parent) for p in paths), paths
    for as_ in ("c", "fmu"):
        _run([dist.airjet, "export", "pvf", "--task", "stabilization", "--as", as_, "--out", f"export_{as_}"],
             dist.work)
    period = float(_run([dist.python, "-c", "from co_sim import Plant; print(repr(Plant('strip').period))"],
                        dist.work).stdout)
    assert f"T = {period:g} s" in (dist.work / "export_c" / "c" / "airjet_policy.h").read_text()
    for name in ("AirJetController.fmu", "fmi3/AirJetController.fmu", "fmi3-scalar/AirJetController.fmu"):
        with zipfile.ZipFile(dist.work / "export_fmu" / name) as z:
            assert f'stepSize="{period!r}"' in z.read("modelDescription.xml").decode(), name


def test_the_core_install_leaves_out_the_extras(dist):
    extras = ("rumoca", "dask", "distributed", "gymnasium", "pettingzoo")
    probe = f"import importlib.util as u; print([m for m in {extras!r} if u.find_spec(m)])"
    r = _run([dist.python, "-c", probe], dist.work)
    assert r.stdout.strip() == "[]"
    # co_sim's face and the command line without Gymnasium / PettingZoo: co_sim.interop.envs is imported when asked for
    loaded = "import co_sim, sys; print(sorted(m for m in sys.modules if m.startswith(('co_sim.interop.envs', 'gym'))))"
    assert _run([dist.python, "-c", loaded], dist.work).stdout.strip() == "[]"
    assert _run([dist.airjet, "--help"], dist.work).stdout.startswith("usage: airjet")
    r = _run([dist.python, "-c", "import co_sim; co_sim.AirJetEnv"], dist.work, check=False)
    assert r.returncode != 0 and "gymnasium" in r.stderr.splitlines()[-1], r.stderr[-500:]
    r = _run([dist.airjet, "modelica-check"], dist.work, check=False)
    assert r.returncode == 2 and "airjet[modelica]" in r.stderr and r.stderr.strip().count("\n") == 0


def _fmu_binary(wheel: Path, fmu: str, binary: str, folder: Path) -> tuple[Path, Path]:
    """(the FMU ``fmu`` of the wheel, its ``binary`` extracted into ``folder``)."""
    folder.mkdir(parents=True)
    path = folder / Path(fmu).name
    path.write_bytes(_members(wheel)[DATA + "fmus/" + fmu])
    with zipfile.ZipFile(path) as z:
        z.extract(binary, folder)
    return path, folder / binary


QEMU = ["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu"]


@need_cross
def test_the_aarch64_wheels_fmus_run_under_qemu_and_give_the_x86_64_trajectory(dist, tmp_path):
    """The aarch64 wheel's plant binaries (FMI 2.0 and 3.0), loaded and stepped by the FMI harnesses of
    tests/fmu/test_release.py under qemu-user: 300 periods of random valve patterns end where the x86_64 wheel's do."""
    from fmpy import read_model_description

    from co_sim import REAL_OUTPUTS

    ends = {}
    for arch, runner, cc in (("x86_64", [], "gcc"), ("aarch64", QEMU, "aarch64-linux-gnu-gcc")):
        fmu, lib = _fmu_binary(dist.wheels[arch], "AirJetSurface.fmu", "binaries/linux64/AirJetSurface.so",
                               tmp_path / arch / "fmi2")
        md = read_model_description(str(fmu))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        valves = [n for n in vr if n.startswith("valve[")]
        groups = [["x0", "y0"], valves, list(REAL_OUTPUTS), [n for n in vr if n.startswith("sensor[")]]
        (tmp_path / "vr.txt").write_text("\n".join(f"{len(g)} " + " ".join(str(vr[n]) for n in g) for g in groups))
        np.random.default_rng(2024).integers(-1, 2, (200, len(valves))).astype(np.int32).tofile(tmp_path / "p.bin")
        exe = compile_harness("fmi_harness.c", tmp_path / arch / "fmi2_harness", cc)
        out = subprocess.run([*runner, str(exe), str(lib), md.guid, str(tmp_path / "vr.txt"), str(tmp_path / "p.bin"),
                              "300", "100", "0.0075", "0.0075"], capture_output=True, text=True, check=True,
                             timeout=600).stdout.split()
        ends[arch, "FMI 2.0"] = np.array(out[1:], float)
        fmu3, lib3 = _fmu_binary(dist.wheels[arch], "fmi3/AirJetSurface.fmu",
                                 f"binaries/{arch}-linux/AirJetSurface.so", tmp_path / arch / "fmi3")
        md3 = read_model_description(str(fmu3))
        vr3 = {v.name: v.valueReference for v in md3.modelVariables}
        exe3 = compile_harness("fmi3_harness.c", tmp_path / arch / "fmi3_harness", cc)
        out = subprocess.run([*runner, str(exe3), str(lib3), md3.guid, *(str(vr3[k]) for k in ("x0", "y0", "valve", "x",
                              "y")), str(len(valves)), "300", "0.0075", "0.0075"], capture_output=True, text=True,
                             check=True, timeout=600).stdout.split()
        ends[arch, "FMI 3.0"] = np.array(out, float)
    for fmi in ("FMI 2.0", "FMI 3.0"):
        xa, xb = ends["x86_64", fmi], ends["aarch64", fmi]
        print(f"\n{fmi}: x86_64 wheel final (x, y) = {xa}, aarch64 wheel under qemu = {xb}"
              f"{' (bit-identical)' if np.array_equal(xa, xb) else ''}")
        assert len(xa) == 2 and np.abs(xa - 0.0075).max() > 1e-4  # the part moved
        assert np.allclose(xa, xb, rtol=1e-12, atol=0), fmi


def test_the_checkout_uses_its_own_build(monkeypatch):
    from co_sim.core.plant import fmu_home

    monkeypatch.delenv("AIRJET_FMU_DIR", raising=False)
    folder, rule = fmu_home()
    assert folder == ROOT / "build" and rule.startswith("checkout")
    monkeypatch.setenv("AIRJET_FMU_DIR", str(BUILD))
    assert fmu_home() == (BUILD, "AIRJET_FMU_DIR")
