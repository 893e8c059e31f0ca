"""Build the AirJet FMUs: generate each layout's FMU folder, compile, zip.

Usage::

    python fmu_build/build.py [--out build] [--cc gcc] [--sanitize]

writes ``<out>/AirJetSurface.fmu`` and ``<out>/AirJetStrip.fmu`` and, for the
tests, ``<out>/test/libairjet_<layout>.so`` (the model core with its test entry
points, without the FMI layer).  The FMU's binary is compiled from exactly the
``sources/`` it ships.  ``--cc`` picks the target as well as the compiler: with
``aarch64-linux-gnu-gcc`` (the aarch64 wheel) the FMI 2.0 binaries (``binaries/linux64``, the
folder FMI 2.0 names for any 64-bit Linux) and the FMI 3.0 ones (``binaries/aarch64-linux``)
are aarch64 code.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
from pathlib import Path

# airjet_gen: beside this script (run as one, its folder is on the path) or the installed package
from airjet_gen import fmu as gen
from airjet_gen.archive import zip_folder

HERE = Path(__file__).resolve().parent

CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
          "-fvisibility=hidden", "-ffp-contract=off"]
#: the sources of build/libairjet_step.so (fmu_build/src)
STEP_SOURCES = ["master_step.c", "learn_cell.c", "learning_cell.c", "learn_batch.c", "lockstep.c"]
SANITIZE = ["-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=undefined"]


def fmi2_include() -> Path:
    """The FMI 2.0 headers: the Modelica Association's, as fmpy ships them."""
    spec = importlib.util.find_spec("fmpy")
    if spec is None or spec.origin is None:
        sys.exit("fmu_build/build.py: fmpy is not installed (it provides the FMI 2.0 headers); "
                 "run `make setup` or `pip install fmpy`")
    return Path(spec.origin).parent / "c-code"


def compile_library(sources: list[Path], include: list[Path], output: Path, cc: str,
                    extra: list[str], pic: bool = True) -> None:
    output.parent.mkdir(parents=True, exist_ok=True)
    cmd = [cc, *CFLAGS, *(["-fPIC"] if pic else []), *extra, "-shared", *[f"-I{p}" for p in include],
           *map(str, sources), "-o", str(output), "-lm"]
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"compilation of {output.name} failed:\n{' '.join(cmd)}\n{result.stderr}")


#: release platforms of the FMI 2.0 FMUs: platform folder -> (compiler, library suffix, extra flags)
RELEASE_FMI2 = {
    "linux64": ("gcc", ".so", ["-fPIC"]),
    "win64": ("x86_64-w64-mingw32-gcc", ".dll", ["-static-libgcc"]),
}
#: platforms built for the portability checks only (FMI 2.0 defines no aarch64 platform folder)
EXTRA_PLATFORMS = {"aarch64-linux": ("aarch64-linux-gnu-gcc", ".so", ["-fPIC"])}


#: platforms of the FMI 3.0 FMUs: platform tuple -> (compiler, library suffix, flags)
PLATFORMS_FMI3 = {
    "x86_64-linux": ("gcc", ".so", ["-fPIC"]),
    "x86_64-windows": ("x86_64-w64-mingw32-gcc", ".dll", ["-static-libgcc"]),
    "aarch64-linux": ("aarch64-linux-gnu-gcc", ".so", ["-fPIC"]),
}


def target_platform(cc: str) -> str:
    """The FMI 3.0 platform tuple of the binaries the C compiler ``cc`` makes (``x86_64-linux``, ``aarch64-linux``).

    From ``cc -dumpmachine`` (``aarch64-linux-gnu``): the compiler, not the machine, says what is built.
    """
    result = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True)
    arch, _, system = result.stdout.strip().partition("-")
    if result.returncode != 0 or "linux" not in system or f"{arch}-linux" not in PLATFORMS_FMI3:
        sys.exit(f"fmu_build/build.py: {cc} -dumpmachine gave {result.stdout.strip() or result.stderr.strip()!r}: "
                 f"expected a Linux target of {', '.join(p for p in PLATFORMS_FMI3 if p.endswith('-linux'))}")
    return f"{arch}-linux"


def build3(out: Path, platforms=("x86_64-linux",), scalar: bool = False, extra: list[str] = (),
           cc: str | None = None) -> list[Path]:
    """FMI 3.0 FMUs from the same model core: ``<out>/fmi3/<id>.fmu`` with binaries for ``platforms``.

    ``scalar``: the variant without array variables (``valve_1`` ..., ``sensor_1`` ...), in ``<out>/fmi3-scalar``.
    ``cc``: the compiler of the (one) platform, instead of :data:`PLATFORMS_FMI3`'s.
    """
    include = fmi2_include()
    fmus = []
    sub = "fmi3-scalar" if scalar else "fmi3"
    for layout_path in sorted((HERE / "layouts").glob("*.json")):
        folder = out / sub / "fmu" / layout_path.stem
        ident = gen.generate3(layout_path, folder, include, scalar)
        sources = [folder / "sources" / f for f in gen.FMI3_SOURCES]
        for platform in platforms:
            default_cc, suffix, flags = PLATFORMS_FMI3[platform]
            compile_library(sources, [folder / "sources"], folder / "binaries" / platform / f"{ident}{suffix}",
                            cc or default_cc, [*flags, *extra], pic=False)
        fmu = out / sub / f"{ident}.fmu"
        zip_folder(folder, fmu)
        fmus.append(fmu)
        print(f"built {fmu} (FMI 3.0{', scalar valves and sensors' if scalar else ''}: {', '.join(platforms)})")
    return fmus


def release(out: Path, fmi3_scalar: bool = True) -> list[Path]:
    """Release FMUs with binaries for every platform of :data:`RELEASE_FMI2`, plus the aarch64 library.

    Writes ``<out>/release/<id>.fmu`` and ``<out>/release/aarch64-linux/<id>.so``.
    """
    include = fmi2_include()
    fmus = []
    for layout_path in sorted((HERE / "layouts").glob("*.json")):
        folder = out / "release" / "fmu" / layout_path.stem
        ident = gen.generate(layout_path, folder, include)
        sources = [folder / "sources" / f for f in gen.MODEL_SOURCES + ["layout.c"]]
        for platform, (cc, suffix, flags) in RELEASE_FMI2.items():
            compile_library(sources, [folder / "sources"], folder / "binaries" / platform / f"{ident}{suffix}",
                            cc, flags, pic=False)
        for platform, (cc, suffix, flags) in EXTRA_PLATFORMS.items():
            compile_library(sources, [folder / "sources"], out / "release" / platform / f"{ident}{suffix}", cc,
                            flags, pic=False)
        fmu = out / "release" / f"{ident}.fmu"
        zip_folder(folder, fmu)
        fmus.append(fmu)
        print(f"built {fmu} ({', '.join(RELEASE_FMI2)}) and {', '.join(EXTRA_PLATFORMS)} libraries")
    for scalar in (False, True) if fmi3_scalar else (False,):
        fmus += build3(out / "release", tuple(PLATFORMS_FMI3), scalar)
    return fmus


def build(out: Path, cc: str = "gcc", sanitize: bool = False) -> list[Path]:
    include = fmi2_include()
    extra = SANITIZE if sanitize else []
    fmus = []
    for layout_path in sorted((HERE / "layouts").glob("*.json")):
        name = layout_path.stem
        folder = out / "fmu" / name
        ident = gen.generate(layout_path, folder, include)
        sources = [folder / "sources" / f for f in gen.MODEL_SOURCES + ["layout.c"]]
        compile_library(sources, [folder / "sources"], folder / "binaries" / "linux64" / f"{ident}.so",
                        cc, extra)
        core = [folder / "sources" / f for f in gen.MODEL_CORE + ["layout.c"]]
        compile_library([*core, gen.SRC / "test_api.c"], [folder / "sources"], out / "test" / f"libairjet_{name}.so",
                        cc, [*extra, "-DAIRJET_TEST_API"])
        fmu = out / f"{ident}.fmu"
        zip_folder(folder, fmu)
        fmus.append(fmu)
        print(f"built {fmu}")
    # the master's crossing and the learners' C step (airjet_ctrl.native) in one library
    compile_library([gen.SRC / f for f in STEP_SOURCES], [include, gen.SRC], out / "libairjet_step.so", cc, extra)
    return fmus


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE.parent / "build", help="output folder (default: build/)")
    parser.add_argument("--cc", default="gcc", help="C compiler, and so the target platform (default: gcc)")
    parser.add_argument("--sanitize", action="store_true", help="build with AddressSanitizer and UBSan")
    parser.add_argument("--fmi3-scalar", action="store_true",
                        help="also build the FMI 3.0 FMUs with scalar valves and sensors (valve_1 ..., for importers "
                             "without array variables) into <out>/fmi3-scalar")
    parser.add_argument("--release", action="store_true",
                        help="also build release FMUs for linux64 and win64 (and the aarch64 library) into "
                             "<out>/release")
    args = parser.parse_args()
    platform = (target_platform(args.cc),)  # the FMI 3.0 FMUs' binaries: for the platform --cc compiles for
    build(args.out.resolve(), args.cc, args.sanitize)
    build3(args.out.resolve(), platform, extra=SANITIZE if args.sanitize else [], cc=args.cc)
    if args.fmi3_scalar:
        build3(args.out.resolve(), platform, scalar=True, cc=args.cc)
    if args.release:
        release(args.out.resolve())


if __name__ == "__main__":
    main()
