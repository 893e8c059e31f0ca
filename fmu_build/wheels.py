"""The wheels a package index accepts: the sdist and manylinux wheels for x86_64 and aarch64.

Usage::

    python fmu_build/wheels.py [--outdir dist] [--src .] [--no-sdist] [--no-cross]
    python fmu_build/wheels.py --audit WHEEL

``make wheel`` runs the first form.  It builds (``python -m build``) the sdist and the wheel of
the machine's compiler, then, for each cross compiler found (``aarch64-linux-gnu-gcc``, which
``make system-deps`` installs), the wheel of that target (``CC=<it>``: setup.py compiles the
FMUs and the step shim with ``$CC`` and tags the wheel ``linux_<its target>``).  Each wheel is
then repaired by auditwheel to the manylinux tag of the glibc its binaries need.

auditwheel judges the ELF files of a wheel, and the plant's binaries are inside the FMUs (zip
archives), where it does not look: the tag comes from ``auditwheel show --json`` on a copy of
the wheel that holds every FMU's binaries beside it (:func:`audit`, also ``--audit WHEEL``),
and ``auditwheel repair --plat <that tag> --only-plat`` gives it to the wheel.  The binaries
may need glibc and libm only (anything else stops the build with its name).  The FMUs' libm
calls (``exp``, ``pow``, ``log`` of glibc 2.29) make the tag ``manylinux_2_31`` on both
architectures: the first manylinux policy auditwheel knows at or above glibc 2.29.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: the cross compilers of the extra wheels: compiler -> its target's wheel architecture
CROSS = {"aarch64-linux-gnu-gcc": "aarch64"}
#: the shared libraries the binaries may use: what every manylinux system has
SYSTEM_LIBS = {"libc.so.6", "libm.so.6"}
#: ELF e_machine -> architecture
ELF_MACHINES = {62: "x86_64", 183: "aarch64"}
# auditwheel's command line offers only the --plat tags of the machine it runs on (pypa/auditwheel#244), while
# it reads the architecture it checks and tags from the wheel: for a cross-built wheel, list the wheel's
_REPAIR_FOREIGN = """
import sys
from auditwheel.architecture import Architecture
arch = Architecture(sys.argv.pop(1))
Architecture.detect = staticmethod(lambda *, bits=None: arch)
from auditwheel.main import main
sys.exit(main())
"""


def _env() -> dict:
    """The environment of the tools: this interpreter's scripts first on PATH (patchelf, that auditwheel runs)."""
    return {**os.environ, "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])}


def _run(cmd: list, **kw) -> subprocess.CompletedProcess:
    result = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    if result.returncode != 0:
        sys.exit(f"fmu_build/wheels.py: {' '.join(map(str, cmd))} failed ({result.returncode}):\n"
                 f"{result.stdout[-3000:]}\n{result.stderr[-3000:]}")
    return result


def elf_machine(data: bytes) -> str | None:
    """The architecture of an ELF file's bytes (``x86_64``, ``aarch64``), None when they are not ELF."""
    if data[:4] != b"\x7fELF":
        return None
    machine = int.from_bytes(data[18:20], "little" if data[5] == 1 else "big")
    return ELF_MACHINES.get(machine, f"e_machine {machine}")


def audit(wheel: Path) -> dict:
    """auditwheel's report (``show --json``) on the wheel with the binaries inside its FMUs beside them.

    Adds ``binaries``: {path in the wheel (``<fmu>/binaries/...`` inside an FMU): architecture}.
    """
    binaries, record, added = {}, None, []
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp) / wheel.name  # the same name: auditwheel reads the architecture from it
        with zipfile.ZipFile(wheel) as zin, zipfile.ZipFile(scratch, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = zin.read(item)
                if item.filename.endswith(".dist-info/RECORD"):
                    record = item, data.decode()  # written last, with the added binaries: auditwheel reads RECORD
                    continue
                zout.writestr(item, data)
                if elf_machine(data):
                    binaries[item.filename] = elf_machine(data)
                if not item.filename.endswith(".fmu"):
                    continue
                with zipfile.ZipFile(io.BytesIO(data)) as fmu:
                    for name in fmu.namelist():
                        inner = fmu.read(name)
                        if name.startswith("binaries/") and elf_machine(inner):
                            path = f"{item.filename}/{name}"
                            binaries[path] = elf_machine(inner)
                            added.append(path.replace(".fmu/", ".fmu.d/"))
                            zout.writestr(added[-1], inner)
            if record is None:
                sys.exit(f"fmu_build/wheels.py: {wheel.name} has no RECORD")
            zout.writestr(record[0], record[1].rstrip("\n") + "\n" + "".join(f"{p},,\n" for p in added))
        report = json.loads(_run([sys.executable, "-m", "auditwheel", "show", "--json", scratch], cwd=tmp,
                                 env=_env()).stdout)
    report["binaries"] = binaries
    return report


def manylinux_tag(wheel: Path) -> str:
    """The manylinux tag the wheel's binaries (the FMUs' included) need; exits when they need more than glibc."""
    report = audit(wheel)
    arch = _arch(wheel)
    foreign = {p: a for p, a in report["binaries"].items() if a != arch}
    libs = set(report["versioned_symbols"]) - SYSTEM_LIBS
    if foreign or report["external_libs"] or libs or not report["binaries"]:
        sys.exit(f"fmu_build/wheels.py: {wheel.name}: binaries of another architecture {foreign or '-'}, external "
                 f"libraries {sorted(report['external_libs']) or '-'}, versioned symbols of {sorted(libs) or '-'} "
                 f"(only {', '.join(sorted(SYSTEM_LIBS))} may be used; {len(report['binaries'])} binaries)")
    return report["overall_tag"]


def _arch(wheel: Path) -> str:
    """The architecture of a ``linux_<arch>`` (or ``manylinux_2_N_<arch>``) wheel, from its name."""
    platform_tag = wheel.name[: -len(".whl")].split("-")[-1].split(".")[0]
    for arch in ELF_MACHINES.values():
        if platform_tag.endswith(f"_{arch}"):
            return arch
    sys.exit(f"fmu_build/wheels.py: {wheel.name}: not a wheel of {', '.join(ELF_MACHINES.values())}")


def repair(wheel: Path, outdir: Path) -> Path:
    """The wheel repaired by auditwheel to its :func:`manylinux_tag`, in ``outdir``."""
    tag = manylinux_tag(wheel)
    arch = _arch(wheel)
    args = ["repair", "--plat", tag, "--only-plat", "--wheel-dir", outdir, wheel]
    host = {"amd64": "x86_64", "arm64": "aarch64"}.get(platform.machine().lower(), platform.machine().lower())
    cmd = [sys.executable, "-m", "auditwheel", *args] if arch == host else [sys.executable, "-c", _REPAIR_FOREIGN,
                                                                             arch, *args]
    _run(cmd, cwd=outdir, env=_env())
    out = outdir / wheel.name.replace(wheel.name[: -len(".whl")].split("-")[-1], tag)
    if not out.is_file():
        sys.exit(f"fmu_build/wheels.py: auditwheel wrote no {out.name}")
    return out


def build(src: Path, outdir: Path, sdist: bool = True, cross: bool = True) -> list[Path]:
    """The sdist (``sdist``) and the repaired wheels of ``src`` in ``outdir``: the host's, then each cross target's."""
    outdir.mkdir(parents=True, exist_ok=True)
    for old in outdir.glob("airjet-*"):
        old.unlink()
    with tempfile.TemporaryDirectory() as tmp:  # run outside the checkout: its build/ is no `build` package
        raw = Path(tmp) / "raw"
        _run([sys.executable, "-m", "build", *(["--sdist"] if sdist else []), "--wheel", "--outdir", raw, src],
             cwd=tmp)
        for cc, arch in CROSS.items():
            if not cross:
                break
            if shutil.which(cc) is None:
                print(f"note: {cc} is missing (make system-deps installs it): no {arch} wheel")
                continue
            _run([sys.executable, "-m", "build", "--wheel", "--outdir", raw, src], cwd=tmp,
                 env={**os.environ, "CC": cc})
        made = [Path(shutil.move(p, outdir / p.name)) for p in raw.glob("*.tar.gz")]
        made += [repair(wheel, outdir) for wheel in sorted(raw.glob("*.whl"))]
    for path in made:
        seen = f" (auditwheel show, the step shim alone: {audit_plain(path)})" if path.suffix == ".whl" else ""
        print(f"{path}{seen}")
    return made


def audit_plain(wheel: Path) -> str:
    """``auditwheel show``'s own tag for the wheel (what it sees of it: the step shim, not the FMUs)."""
    with tempfile.TemporaryDirectory() as tmp:
        return json.loads(_run([sys.executable, "-m", "auditwheel", "show", "--json", wheel], cwd=tmp,
                               env=_env()).stdout)["overall_tag"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--outdir", type=Path, default=HERE.parent / "dist", help="output folder (default: dist/)")
    parser.add_argument("--src", type=Path, default=HERE.parent, help="the project (default: this checkout)")
    parser.add_argument("--no-sdist", action="store_true", help="the wheels only")
    parser.add_argument("--no-cross", action="store_true", help="the machine's wheel only (no aarch64 wheel)")
    parser.add_argument("--audit", type=Path, metavar="WHEEL",
                        help="print auditwheel's report on WHEEL with its FMUs' binaries (JSON) and exit")
    args = parser.parse_args()
    if args.audit:
        print(json.dumps(audit(args.audit.resolve()), indent=2, sort_keys=True))
        return
    build(args.src.resolve(), args.outdir.resolve(), sdist=not args.no_sdist, cross=not args.no_cross)


if __name__ == "__main__":
    main()
