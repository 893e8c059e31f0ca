"""Where the FMUs are and what their files say, before any is instantiated: the first floor of the core.

:func:`find_fmu` and :func:`fmu_home` find a built FMU (``$AIRJET_FMU_DIR``, the checkout's ``build/``,
or the installed package's); :func:`fmu_period` (through :func:`checked_period`, the one reader of a
model description's stepSize), :func:`parameter_range`, :func:`fmu_layout` and :func:`check_duration`
read what a model description and its archive declare; :func:`_extract` unpacks an FMU into the
process's scratch root (:mod:`airjet_ctrl.scratch`), checking the archive first.  No FMI call here:
:mod:`co_sim.core.plant` instantiates.
"""

from __future__ import annotations

import math
import os
import tempfile
import zipfile
import zlib
from pathlib import Path

from fmpy import extract, read_model_description

from airjet_ctrl import scratch
from airjet_ctrl.layout import Layout

from .errors import FMUFileError, InputError

__all__ = ["ARCHIVE_ERRORS", "CHECKOUT", "MAX_FMU_BYTES", "MAX_PERIOD", "check_duration", "checked_period",
           "find_fmu", "fmu_home", "fmu_layout", "fmu_parameters", "fmu_period", "is_checkout", "package_data",
           "parameter_range"]


#: the package folder and the folder above it (the repository root when running from a checkout)
_PACKAGE = Path(__file__).resolve().parents[1]
CHECKOUT = _PACKAGE.parent


def is_checkout() -> bool:
    """True when co_sim runs from a source checkout (its fmu_build/ beside the package), not from a wheel.

    ``site-packages/build/`` alone is no sign of a checkout: it is the pypa ``build`` package.
    """
    return (CHECKOUT / "fmu_build" / "build.py").is_file()


def package_data(*parts: str) -> Path:
    """A path inside the installed package's data, ``co_sim/_data/<parts>`` (the wheel's FMUs, layouts, Modelica)."""
    from importlib import resources

    root = resources.files("co_sim").joinpath("_data", *parts)
    return root if isinstance(root, Path) else Path(str(root))


def fmu_home() -> tuple[Path, str]:
    """The folder of the FMUs in use and the rule that chose it.

    In order: ``$AIRJET_FMU_DIR`` if set (rule ``"AIRJET_FMU_DIR"``); the checkout's
    ``build/`` when co_sim runs from a source checkout whose ``build/`` exists (``"checkout"``);
    the installed package's data, ``co_sim/_data/fmus`` (``"package"``).  A checkout without
    ``build/`` and without package data (an editable install before ``make fmus``) gives its
    ``build/`` (``"checkout (not built)"``), so the error names the folder ``make fmus`` writes.
    The folder holds ``AirJetSurface.fmu``, ``AirJetStrip.fmu``, ``fmi3/`` and
    ``libairjet_step.so``.
    """
    env = os.environ.get("AIRJET_FMU_DIR")
    if env:
        return Path(env), "AIRJET_FMU_DIR"
    checkout = is_checkout()
    if checkout and (CHECKOUT / "build").is_dir():
        return CHECKOUT / "build", "checkout"
    data = package_data("fmus")
    if data.is_dir() or not checkout:
        return data, "package"
    return CHECKOUT / "build", "checkout (not built)"


def find_fmu(name: str) -> Path:
    """Path of a built AirJet FMU, ``"surface"`` or ``"strip"`` (or a path to an FMU).

    Looks in :func:`fmu_home`: ``$AIRJET_FMU_DIR`` if set, else the checkout's ``build/``
    when running from a checkout, else the FMUs installed with the package.
    """
    candidate = Path(name)
    if candidate.suffix == ".fmu":
        if not candidate.is_file():
            raise FMUFileError(f"FMU file {candidate} does not exist")
        return candidate
    if name not in ("surface", "strip"):
        raise FMUFileError(f"unknown plant {name!r}: expected 'surface', 'strip' or a path to an .fmu file")
    folder, rule = fmu_home()
    path = folder / f"AirJet{name.capitalize()}.fmu"
    if not path.is_file():
        hint = {"AIRJET_FMU_DIR": "AIRJET_FMU_DIR names a folder without it",
                "package": "the installed package carries no FMUs: reinstall airjet from its wheel or sdist"}
        raise FMUFileError(f"{path} does not exist: " + hint.get(rule, "build the FMUs with `make fmus` "
                           "(or set AIRJET_FMU_DIR to the folder that holds them)"))
    return path


_PARAMETERS: dict[Path, dict] = {}


def fmu_period(fmu: str | Path) -> float:
    """An FMU's sample period, s: its DefaultExperiment stepSize (``fmu``: a path or ``"surface"`` / ``"strip"``)."""
    path = find_fmu(fmu) if str(fmu) in ("surface", "strip") else Path(fmu)
    if path not in _PERIODS:
        md = read_model_description(str(path), validate=False)
        _PERIODS[path] = checked_period(md.defaultExperiment, path)
    return _PERIODS[path]


_PERIODS: dict[Path, float] = {}


#: the longest sample period an FMU may declare, s: the part crosses the paper's surface in tenths of a second, and
#: a loop sampled more slowly than once a second controls nothing (the paper's period: 0.01 s)
MAX_PERIOD = 1.0


def checked_period(experiment, path) -> float:
    """The sample period a model description's DefaultExperiment declares (its stepSize, s), refused as an
    :class:`FMUFileError` unless it is a number in ]0, :data:`MAX_PERIOD`]."""
    given = getattr(experiment, "stepSize", None)
    try:
        step = float(given)
    except (TypeError, ValueError):
        step = float("nan")
    if not 0 < step <= MAX_PERIOD:  # NaN too
        raise FMUFileError(f"{path}: the model description gives no DefaultExperiment stepSize in ]0, "
                           f"{MAX_PERIOD:g}] s (got {given!r}); it is the sample period (AirJet's: 0.01 s; a loop "
                           "sampled more slowly than once a second controls nothing here)")
    return step


def fmu_parameters(fmu: str | Path) -> dict:
    """{name: fmpy's variable} of every parameter of the FMU (its model description read once per FMU)."""
    path = find_fmu(str(fmu))
    if path not in _PARAMETERS:
        md = read_model_description(str(path), validate=False)
        _PARAMETERS[path] = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    return _PARAMETERS[path]


def parameter_range(fmu: str | Path, name: str) -> tuple[float, float]:
    """The declared [min, max] of a Real parameter of the FMU, SI (-inf / inf where none is declared)."""
    var = fmu_parameters(fmu)[name]
    return (float(var.min) if var.min is not None else -math.inf, float(var.max) if var.max is not None else math.inf)


def check_duration(duration: float, fmu: str | Path, option: str = "--duration") -> None:
    """Refuse a run shorter than one sample period of the FMU (InputError naming ``option`` and the period)."""
    period = fmu_period(fmu)
    if not duration >= period:
        raise InputError(f"{option} {duration:g}: expected at least one sample period of the plant, {period:g} s")


def fmu_layout(fmu: str | Path) -> Layout:
    """The layout an FMU carries (``resources/layout.json``), read from the archive without extracting it.

    ``fmu``: a path or ``"surface"`` / ``"strip"`` (:func:`find_fmu`).
    """
    import json

    path = find_fmu(fmu) if str(fmu) in ("surface", "strip") else Path(fmu)
    from airjet_ctrl.readers import MAX_TEXT_BYTES

    if not path.is_file():  # a folder, a FIFO (which would block), a device (/dev/zero: endless)
        raise FMUFileError(f"{path}: not a regular file; expected an FMU (.fmu)" if path.exists() else
                           f"FMU {path} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            if z.getinfo("resources/layout.json").file_size > MAX_TEXT_BYTES:
                raise ValueError(f"more than {MAX_TEXT_BYTES} bytes")
            data = json.loads(z.read("resources/layout.json"))
    except (OSError, KeyError, ValueError, RecursionError, *ARCHIVE_ERRORS) as exc:
        raise FMUFileError(f"{path}: no readable resources/layout.json ({exc.__class__.__name__}: "
                           f"{str(exc)[:200]})") from None
    return Layout.from_dict(data, source=f"{path}:resources/layout.json")


#: what zipfile raises for a damaged archive (besides OSError): a bad header or CRC, a broken deflate stream, a
#: truncated member, an encrypted member (RuntimeError), an unknown compression method
ARCHIVE_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, RuntimeError, NotImplementedError)
#: the most an FMU's files may claim extracted, bytes: a larger claim (a zip bomb) is refused before extraction
MAX_FMU_BYTES = 2**30



def _release(folder: str | None) -> None:
    """Remove an extracted FMU's folder at once (a folder already gone is no error); an unclosed object's goes
    with the process's scratch root at exit (:mod:`airjet_ctrl.scratch`)."""
    scratch.release(folder)


def _extract(path: Path, kind: str = "fmu") -> str:
    """``path`` extracted into a new folder ``<kind>-*`` of the process's scratch root, removed again if anything
    fails; the machine's refusals (a full disk, a file-size limit, an unwritable TMPDIR) as one
    :class:`MachineError`, an archive that claims more than :data:`MAX_FMU_BYTES` or is damaged as an
    :class:`FMUFileError`."""

    from airjet_ctrl.errors import MACHINE_ERRNOS, MachineError

    try:
        with zipfile.ZipFile(path) as z:
            claimed = sum(m.file_size for m in z.infolist())
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise FMUFileError(f"{path}: not an FMU (a zip archive): {exc}") from None
    if claimed > MAX_FMU_BYTES:
        raise FMUFileError(f"{path}: its files claim {claimed} bytes extracted; an FMU AirJet extracts holds at most "
                           f"{MAX_FMU_BYTES} (AirJet's own hold about 1 MB)")
    folder, done = None, False
    try:
        folder = scratch.folder(kind)
        extract(str(path), folder)
        done = True
        return folder
    except ARCHIVE_ERRORS as exc:  # a damaged member: a bad CRC, header or stream; encrypted; an unknown method
        raise FMUFileError(f"{path}: a damaged FMU archive ({exc.__class__.__name__}: {exc})") from None
    except OSError as exc:
        if exc.errno not in MACHINE_ERRNOS and not isinstance(exc, FileNotFoundError):
            raise
        where = os.path.dirname(folder) if folder else tempfile.gettempdir()
        raise MachineError(f"{path}: cannot be extracted into {where}: {exc.strerror or exc} (a full "
                           "disk, a file-size limit or an unwritable temporary folder; TMPDIR names another)") from None
    finally:
        if folder is not None and not done:  # a half-extracted folder (or an interrupted one) is not left behind
            _release(folder)


