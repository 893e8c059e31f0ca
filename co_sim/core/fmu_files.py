"""Where the FMUs are and what their files say, before any is instantiated: the first floor of the core.

:func:`find_fmu` and :func:`fmu_home` find a built FMU (``$AIRJET_FMU_DIR``, the checkout's ``build/``,
or the installed package's); :func:`fmu_period` (through :func:`checked_period`, the one reader of a
model description's stepSize), :func:`parameter_range`, :func:`fmu_layout` and :func:`check_duration`
read what a model description and its archive declare; :func:`check_parameters` checks parameter values
against the declared types and ranges (the checks :class:`~co_sim.core.plant.Plant` applies before any FMI
call, with :func:`show_value` to name a value); :func:`_extract` unpacks an FMU into the
process's scratch root (:mod:`airjet_ctrl.scratch`), checking the archive first.  No FMI call here:
:mod:`co_sim.core.plant` instantiates.
"""

from __future__ import annotations

import math
import numbers
import os
import tempfile
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description

from airjet_ctrl import scratch
from airjet_ctrl.layout import Layout
from airjet_ctrl.readers import finite_number

from .errors import FMUFileError, InputError

__all__ = ["ARCHIVE_ERRORS", "CHECKOUT", "MAX_FMU_BYTES", "MAX_PERIOD", "check_duration", "checked_period",
           "check_parameters", "find_fmu", "fmu_home", "fmu_layout", "fmu_parameters", "fmu_period", "is_checkout",
           "package_data", "parameter_range", "show_value"]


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


#: the 32-bit range of an FMI Integer
_INT32 = (-2**31, 2**31 - 1)


def check_parameters(fmu: str | Path, parameters: Mapping[str, float]) -> None:
    """Refuse a name that is not a parameter of the FMU, or a value outside its declared range (InputError).

    The same checks as :class:`Plant`'s, from the model description alone (read once per FMU).
    """
    path = find_fmu(str(fmu))
    known = fmu_parameters(path)
    for name, value in parameters.items():
        if name not in known:
            raise InputError(f"unknown parameter {name!r} of {path.name}; known: {', '.join(sorted(known))}")
        _convert(name, known[name], value)


def show_value(value) -> str:
    """A value as a message shows it: numpy scalars as Python numbers, long reprs cut."""
    if isinstance(value, np.generic):
        value = value.item()
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _number(x) -> bool:
    """A real number that is not a bool (nor a string, a complex, ...)."""
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _start_value(var):
    """A variable's start value from the model description, as its type."""
    if var.type == "Boolean":
        return str(var.start).strip().lower() in ("true", "1")
    if var.type == "Integer":
        return int(var.start)
    return float(var.start)


def _range_text(lo: float, hi: float) -> str:
    if lo > -math.inf and hi < math.inf:
        return f" in [{lo:g}, {hi:g}]"
    if lo > -math.inf:
        return f" >= {lo:g}"
    if hi < math.inf:
        return f" <= {hi:g}"
    return ""


def _convert(name: str, var, value):
    """A parameter value as the FMI type wants it, or an :class:`InputError` naming the parameter.

    Exact types and the variable's declared range (from the model description): an Integer
    is an integer (or an integer-valued float) inside [min, max] and inside 32 bits (no
    wrap-around), a Real a finite number inside [min, max], a Boolean True, False, 0 or 1.
    """
    type_ = var.type
    if type_ == "Boolean":
        if isinstance(value, (bool, np.bool_)) or (isinstance(value, numbers.Integral) and value in (0, 1)):
            return bool(value)
        raise InputError(f"parameter {name} = {show_value(value)}: expected a Boolean (True, False, 0 or 1)")
    if type_ == "Integer":
        lo = max(int(var.min), _INT32[0]) if var.min is not None else _INT32[0]
        hi = min(int(var.max), _INT32[1]) if var.max is not None else _INT32[1]
        ok = finite_number(value) and value == int(value) and lo <= int(value) <= hi
        if not ok:
            raise InputError(f"parameter {name} = {show_value(value)}: expected an Integer in [{lo}, {hi}]")
        return int(value)
    if type_ == "Real":
        lo = float(var.min) if var.min is not None else -math.inf
        hi = float(var.max) if var.max is not None else math.inf
        if not (finite_number(value) and lo <= value <= hi):
            why = f" ({var.description})" if finite_number(value) and var.description else ""
            raise InputError(f"parameter {name} = {show_value(value)}: expected a finite Real{_range_text(lo, hi)}"
                             f"{why}")
        return float(value)
    raise InputError(f"parameter {name}: variables of type {type_} cannot be set")  # pragma: no cover


def _check_variables(path: Path, model_variables: list, layout: Layout) -> None:
    """The model description against AirJet's interface and the layout it carries: unique names; one ``valve[i]``
    (an Integer input) per nozzle and one ``sensor[j]`` (a Boolean output) per detector of the layout, no more, no
    fewer; value references of 32 bits; every parameter's declared start, min and max numbers. FMUFileError naming
    the first that is not."""
    variables = {v.name: v for v in model_variables}
    if len(variables) != len(model_variables):
        seen: set[str] = set()
        twice = next(v.name for v in model_variables if v.name in seen or seen.add(v.name))
        raise FMUFileError(f"{path}: variable {twice!r} is declared twice")
    for what, count, type_, causality in (("valve", layout.n_nozzles, "Integer", "input"),
                                          ("sensor", layout.n_detectors, "Boolean", "output")):
        names = [n for n in variables if n.startswith(f"{what}[")]
        if len(names) != count or set(names) != {f"{what}[{i + 1}]" for i in range(count)}:
            raise FMUFileError(f"{path}: {len(names)} {what} variables, but its layout ({layout.name}) has {count} "
                               f"{'nozzles' if what == 'valve' else 'detectors'}")
        odd = next((n for n in names if (variables[n].type, variables[n].causality) != (type_, causality)), None)
        if odd is not None:
            raise FMUFileError(f"{path}: {odd} is a {variables[odd].type} {variables[odd].causality}; AirJet's "
                               f"{what}s are {type_} {causality}s")
    for name, var in variables.items():
        vr = var.valueReference
        if isinstance(vr, bool) or not isinstance(vr, int) or not 0 <= vr < 2**32:
            raise FMUFileError(f"{path}: variable {name}: valueReference {show_value(vr)}: expected 0 .. 2^32 - 1")
        if var.causality == "parameter" and var.type in ("Real", "Integer"):
            for attr in ("start", "min", "max"):
                value = getattr(var, attr, None)
                try:
                    ok = value is None or math.isfinite(float(value)) or attr != "start"
                except (TypeError, ValueError, OverflowError):
                    ok = False
                if not ok:
                    raise FMUFileError(f"{path}: parameter {name}: {attr} = {show_value(value)}: expected a number")
