"""The wheel's build step: compile the FMUs and the step shim into the package.

``python -m build`` (or ``pip install .``) runs ``fmu_build/build.py`` -- the same generator,
sources and compiler flags as ``make fmus`` -- with the system C compiler (``$CC``, default
gcc) and copies into ``co_sim/_data/``:

- ``fmus/AirJetSurface.fmu``, ``fmus/AirJetStrip.fmu`` (FMI 2.0), ``fmus/fmi3/*.fmu`` (FMI 3.0),
  ``fmus/fmi3-scalar/*.fmu`` (FMI 3.0 without array variables) and ``fmus/libairjet_step.so``
  (the one-call period of ``fmu_build/src/master_step.c``);
- ``layouts/*.json`` (``fmu_build/layouts``) and ``modelica/AirJet`` (the Modelica package);

and into ``airjet_gen/plant_src/`` the plant's C (``fmu_build/src``), whose registry of live
handles the exported controller FMUs compile.  The package ``airjet_gen`` itself (the
generator, and ``airjet_gen.controllers``, the exporter of ``airjet export`` with its C in
``controller_src/``) is an ordinary package of the wheel (pyproject.toml's ``package-data``).

The wheel carries compiled code, so it is tagged for its platform (``py3-none-<platform>``:
the binaries do not use the Python ABI), the platform ``$CC`` compiles for
(``CC=aarch64-linux-gnu-gcc``: ``linux_aarch64``).  ``make wheel`` (``fmu_build/wheels.py``)
then repairs each wheel with auditwheel to the manylinux tag of the glibc its binaries need,
those inside the FMUs included.  An editable install (``make setup``) compiles
nothing: a checkout uses its own ``build/`` (see :func:`co_sim.core.plant.fmu_home`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

try:
    from setuptools.command.bdist_wheel import bdist_wheel
except ImportError:  # setuptools < 70.1 (pyproject.toml asks for >= 77)
    from wheel.bdist_wheel import bdist_wheel

HERE = Path(__file__).resolve().parent


class BuildPyWithFMUs(build_py):
    """build_py, then the FMUs, the step shim, the layouts and the Modelica package as package data."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        stage = Path(self.get_finalized_command("build").build_temp).resolve() / "airjet_fmus"
        shutil.rmtree(stage, ignore_errors=True)
        cmd = [sys.executable, str(HERE / "fmu_build" / "build.py"), "--out", str(stage),
               "--cc", os.environ.get("CC", "gcc"), "--fmi3-scalar"]
        self.announce(f"building the FMUs: {' '.join(cmd)}", level=2)
        # the generator is the source tree's airjet_gen (its C and layouts stand beside it in fmu_build/)
        path = os.pathsep.join(p for p in (str(HERE), os.environ.get("PYTHONPATH", "")) if p)
        subprocess.run(cmd, check=True, env={**os.environ, "PYTHONPATH": path})
        data = Path(self.build_lib) / "co_sim" / "_data"
        shutil.rmtree(data, ignore_errors=True)
        fmus = data / "fmus"
        (fmus / "fmi3").mkdir(parents=True)
        for name in ("AirJetSurface.fmu", "AirJetStrip.fmu", "libairjet_step.so"):
            shutil.copy2(stage / name, fmus / name)
        for fmu in sorted((stage / "fmi3").glob("*.fmu")):
            shutil.copy2(fmu, fmus / "fmi3" / fmu.name)
        (data / "layouts").mkdir()
        for layout in sorted((HERE / "fmu_build" / "layouts").glob("*.json")):
            shutil.copy2(layout, data / "layouts" / layout.name)
        shutil.copytree(HERE / "modelica" / "AirJet", data / "modelica" / "AirJet",
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        for fmu in sorted((stage / "fmi3-scalar").glob("*.fmu")):
            (fmus / "fmi3-scalar").mkdir(exist_ok=True)
            shutil.copy2(fmu, fmus / "fmi3-scalar" / fmu.name)
        # the plant's C beside the controller exporter (airjet_gen.controllers.PLANT_SRC): its registry of handles
        plant_src = Path(self.build_lib) / "airjet_gen" / "plant_src"
        shutil.rmtree(plant_src, ignore_errors=True)
        plant_src.mkdir(parents=True)
        for source in sorted((HERE / "fmu_build" / "src").glob("*.[ch]")):
            shutil.copy2(source, plant_src / source.name)


class BinaryDistribution(Distribution):
    """A distribution with compiled code (the FMU binaries, the step shim): installed as platform code."""

    def has_ext_modules(self) -> bool:
        return True


def _target_platform(cc: str) -> str | None:
    """The wheel platform of the code ``cc`` compiles (``linux_aarch64`` for aarch64-linux-gnu-gcc), None if unknown."""
    try:
        machine = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    arch, _, system = machine.partition("-")
    return f"linux_{arch}" if arch and "linux" in system else None


class PlatformWheel(bdist_wheel):
    """A binary wheel: ``py3-none-<platform>`` (compiled FMUs inside, no Python extension), the platform of ``$CC``."""

    def get_tag(self) -> tuple[str, str, str]:
        platform = super().get_tag()[2]
        if not self.plat_name_supplied:
            platform = _target_platform(os.environ.get("CC", "gcc")) or platform
        return "py3", "none", platform


# setuptools' own work folder inside the (git-ignored) build/, away from the FMUs make fmus writes there
setup(distclass=BinaryDistribution, cmdclass={"build_py": BuildPyWithFMUs, "bdist_wheel": PlatformWheel},
      options={"build": {"build_base": "build/setuptools"}})
