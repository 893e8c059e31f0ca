"""The plant wrapper: one AirJet FMU instance driven period by period through fmpy.

FMI names and fmpy stay here.  Above this module everything is plain Python: the
master, the identification and the environments use :class:`Plant`'s methods (step,
set the valves, read the thrust, save/restore/free a state, read a parameter in
force) and never an FMI function or a value reference.  Value references are
resolved by name once, all valves are written with one call and all outputs read
with one call (per type) each period, and every FMI error status becomes one
:class:`~co_sim.core.errors.FMIError` carrying the function name, the status the FMU
returned and the FMU's log.  The sample period is the FMU's default experiment
step (``DefaultExperiment/@stepSize``), read here and nowhere else.
"""

from __future__ import annotations

import ctypes
import itertools
import math
import os
import sys
import threading
import weakref
from collections import deque
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2LastSuccessfulTime

from airjet_ctrl.layout import Layout

from .errors import STATUS_NAMES, FMIError, FMUFileError, InputError, PlantClosedError
from .fmu_files import (
    _check_variables,
    _convert,
    _extract,
    _number,
    _release,
    _start_value,
    check_duration,
    check_parameters,
    checked_period,
    find_fmu,
    fmu_home,
    fmu_layout,
    fmu_period,
    parameter_range,
    show_value,
)

__all__ = ["Plant", "REAL_OUTPUTS", "Snapshot", "find_fmu", "fmu_layout", "fmu_period", "check_duration",
           "check_parameters", "parameter_range"]

#: The real outputs read every period, in this order.
REAL_OUTPUTS = ("x", "y", "theta", "vx", "vy", "omega", "F_Tx", "F_Ty", "M_T")

try:  # fmpy's C shim formats the FMU's printf-style log messages
    from fmpy.logging import addLoggerProxy
except ImportError:  # pragma: no cover - every fmpy release of the last years has it
    addLoggerProxy = None

# fmpy's logger proxy keeps one Python logger for the whole process, so every
# instance shares one dispatcher that routes each message by its component
# environment (a key per Plant) to that Plant's log.
_LOGS: dict[int, deque] = {}
_next_key = itertools.count(1)


def _dispatch(env, instance, status, category, message) -> None:
    log = _LOGS.get(env or 0)
    if log is not None:
        text = message.decode("utf-8", "replace") if message else ""
        log.append(f"[{STATUS_NAMES[status][4:] if status in STATUS_NAMES else status}] {text}")


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


_STEP_LIB = None
_PERIOD_VERSION = 1  # AIRJET_PERIOD_VERSION of fmu_build/src/master_step.c


class PeriodCall(ctypes.Structure):
    """build/libairjet_step.so's AirJetPeriod (fmu_build/src/master_step.c): one plant's fixed arguments."""

    _fields_ = [("set_integer", ctypes.c_void_p), ("do_step", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("c", ctypes.c_void_p), ("vr_valve", ctypes.c_void_p), ("n_valve", ctypes.c_size_t),
                ("valves", ctypes.c_void_p), ("vr_real", ctypes.c_void_p), ("n_real", ctypes.c_size_t),
                ("reals", ctypes.c_void_p), ("failed", ctypes.c_int), ("cmd_int32", ctypes.c_void_p),
                ("cmd_int64", ctypes.c_void_p), ("cmd_double", ctypes.c_void_p), ("cmd_int8", ctypes.c_void_p)]


def _master_step_args(plant: "Plant"):
    """(function, its fixed arguments, staging buffers by dtype) of build/libairjet_step.so's one-call period, or None.

    The caller's valve array is copied into the staging buffer of its own dtype (a copy
    without conversion: nothing is truncated or wrapped), then checked and converted in C.
    """
    global _STEP_LIB
    if _STEP_LIB is None:
        path = fmu_home()[0] / "libairjet_step.so"
        try:
            lib = ctypes.CDLL(str(path))
            fn = lib.airjet_master_period
            lib.airjet_master_period_version.restype = ctypes.c_int
            if lib.airjet_master_period_version() != _PERIOD_VERSION:
                raise AttributeError
        except (OSError, AttributeError):  # no library, or one of another build: the per-call path
            _STEP_LIB = False
            return None
        fn.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double]
        fn.restype = ctypes.c_int
        _STEP_LIB = fn
    if _STEP_LIB is False:
        return None
    addr = lambda f: ctypes.cast(f, ctypes.c_void_p).value  # noqa: E731
    m = len(plant._valve_vr)
    types = (np.int32, np.int64, np.float64, np.int8)  # in the order of the structure's cmd_* fields
    stages = {np.dtype(t): np.zeros(m, t) for t in types}
    kinds = {np.dtype(np.int32): 4, np.dtype(np.int64): 8, np.dtype(np.float64): -8, np.dtype(np.int8): 1}
    period = PeriodCall(addr(plant._set_valves), addr(plant._do_step), addr(plant._get_reals), plant._comp,
                     plant._valve_vr.ctypes.data, m, plant._valve_buf.ctypes.data, plant._real_vr.ctypes.data,
                     len(plant._real_vr), plant.outputs.ctypes.data, -1,
                     *(stages[np.dtype(t)].ctypes.data for t in types))
    # keyed by dtype: (staging buffer, kind); the structure is passed as one ready c_void_p
    heads = {dtype: (stage, kinds[dtype]) for dtype, stage in stages.items()}
    return _STEP_LIB, heads, (period, ctypes.c_void_p(ctypes.addressof(period)))


#: airjet_master_period's return value for a valve command other than -1, 0, +1
_BAD_COMMAND = 100
_INT32_DTYPE = np.dtype(np.int32)


def probe_parameters(fmu: str | Path, parameters: Mapping[str, float]) -> None:
    """Let the FMU itself judge ``parameters``: instantiate it, set them, initialize, free (about 20 ms).

    The model description cannot say every rule (``m`` must be > 0; FMI's ``min`` is inclusive),
    so a value :func:`check_parameters` accepts may still be refused by the FMU; this finds out
    before any output is made.  Raises InputError with the FMU's own message.
    """
    check_parameters(fmu, parameters)
    try:
        with Plant(str(fmu), dict(parameters)) as plant:
            plant.reset()
    except FMIError as exc:
        said = (exc.log or [str(exc)])[-1]
        values = ", ".join(f"{k} = {show_value(v)}" for k, v in parameters.items())
        raise InputError(f"{find_fmu(str(fmu)).name} refuses {values}: {said}") from None


#: held while fmpy loads an FMU's library: fmpy changes the process's working directory into the library's folder
#: and back, so a thread that read the working directory meanwhile would restore another plant's folder (which its
#: close then removes: every later os.getcwd() of the process fails)
_LOAD_LOCK = threading.Lock()
#: the most a serialized state file may hold, bytes: a surface state is about 2 kB
MAX_STATE_BYTES = 2**20
#: a serialized state's header: "AirJetState" (16 bytes), version, FMI version (u32 each), model identifier
_STATE_HEADER = 16 + 4 + 4 + 32


def read_state_file(path: str | Path, fmu: str | None = None) -> bytes:
    """The bytes of a file of :meth:`Plant.serialize_state`, checked whole by the FMU that reads it: its size
    (stat'ed first, at most :data:`MAX_STATE_BYTES`), then deserialized into a plant of ``fmu`` (default: the FMU
    its header names, ``AirJetStrip`` or ``AirJetSurface``), whose C refuses another FMU's, a truncated or corrupted
    state, or one whose values fail the parameter checks.  Returns the bytes.

    Raises
    ------
    FMUFileError
        The file is missing, too large, or not a state the FMU accepts; the message says why.
    """
    path = Path(path)
    try:
        if not path.is_file():
            raise FMUFileError(f"{path}: {'not a regular file' if path.exists() else 'no such file'}; expected a "
                               "serialized FMU state (Plant.serialize_state's bytes)")
        size = path.stat().st_size
        if size > MAX_STATE_BYTES:
            raise FMUFileError(f"{path}: {size} bytes; a serialized FMU state holds at most {MAX_STATE_BYTES}")
        data = path.read_bytes()
    except OSError as exc:
        raise FMUFileError(f"{path}: cannot be read ({exc.strerror}); expected a serialized FMU state") from None
    if fmu is None:
        named = data[24:_STATE_HEADER].split(b"\0")[0] if data[:11] == b"AirJetState" else b""
        fmu = {b"AirJetStrip": "strip", b"AirJetSurface": "surface"}.get(named)
        if fmu is None:
            raise FMUFileError(f"{path}: not a serialized state of an AirJet plant (its header names "
                               f"{named.decode('ascii', 'replace') or 'no model'}); give the FMU it belongs to")
    with Plant(fmu) as plant:
        try:
            plant.free_state(plant.deserialize_state(data))
        except FMIError as exc:
            raise FMUFileError(f"{path}: refused by {Path(plant.path).name}: {exc}") from None
    return data


class Snapshot:
    """A saved state of one :class:`Plant` (an FMU state), opaque.

    Made only by :meth:`Plant.save_state` and :meth:`Plant.deserialize_state`, and accepted
    only by the plant that made it, until :meth:`Plant.free_state` frees it.  To move a state
    to another plant, pass ``serialize_state``'s bytes to that plant's ``deserialize_state``.
    """

    __slots__ = ("_handle", "_owner", "_label", "time")

    def __init__(self, handle, owner: "Plant", time: float | None) -> None:
        self._handle = handle
        self._owner = weakref.ref(owner)
        self._label = owner._label
        self.time = time

    def __repr__(self) -> str:
        where = ("freed" if self._handle is None else "deserialized" if self.time is None
                 else f"t = {self.time:g} s")
        return f"<Snapshot of {self._label} ({where})>"

    def __reduce__(self):
        raise TypeError("a Snapshot holds an FMU state of one process: use Plant.serialize_state for bytes")


class Plant:
    """One instance of an AirJet FMU, stepped every sample period.

    Parameters
    ----------
    fmu : str or Path
        ``"surface"``, ``"strip"`` or the path of an AirJet FMU.
    parameters : mapping, optional
        FMU parameters by name, in SI units (``{"lock_x": True, "y0": 3e-3}``),
        applied at every :meth:`reset` unless overridden there.
    tolerance : float, optional
        Relative tolerance passed to ``fmi2SetupExperiment``; by default the
        FMU's own (``rtol`` parameter, 1e-3).
    log_size : int
        How many of the FMU's latest log messages to keep for error reports.

    Attributes
    ----------
    layout : airjet_ctrl.Layout
        The layout read from the FMU's ``resources/layout.json``.
    outputs : ndarray, shape (9,)
        The latest real outputs, in the order of :data:`REAL_OUTPUTS` (SI).
    sensors : ndarray of bool, shape (D,)
        The latest detector readings (read from the FMU on first access after a step).
    time : float
        The plant's time, s.
    period : float
        The sample period T, s: the FMU's default experiment step size.  :meth:`step`
        advances one period; the plant's time is kept on the period grid t = k T.

    Examples
    --------
    >>> plant = Plant("strip", parameters={"lock_x": True, "lock_theta": True})
    >>> plant.reset(y0=5e-3)
    >>> valves = np.zeros(plant.layout.n_nozzles, dtype=np.int32)
    >>> plant.step(valves)
    >>> round(plant.time, 6)
    0.01
    >>> plant.close()
    """

    def __init__(self, fmu: str | Path, parameters: Mapping[str, float] | None = None, *,
                 tolerance: float | None = None, instance_name: str = "plant",
                 log_size: int = 50, extracted: str | None = None) -> None:
        self.path = find_fmu(str(fmu))
        try:
            self.model_description = read_model_description(str(self.path), validate=False)
        except Exception as exc:  # fmpy raises plain exceptions for bad archives
            raise FMUFileError(f"{self.path}: not a readable FMU ({exc})") from exc
        # ``extracted``: a folder where this FMU is already extracted (co_sim.core.batch shares one among
        # its instances, so they share one loaded library); it is then not removed at close
        self._owns_dir = extracted is None
        self._fmu = None
        if self.model_description.coSimulation is None:
            raise FMUFileError(f"{self.path}: not a co-simulation FMU (its model description has no <CoSimulation>)")
        if extracted is None:
            self._dir = _extract(self.path)
        else:
            self._dir = str(extracted)
        try:  # whatever refuses the FMU from here on, its extraction goes with it
            self._open(parameters, tolerance, instance_name, log_size)
        except BaseException:
            self.close()
            raise

    def _open(self, parameters, tolerance, instance_name: str, log_size: int) -> None:
        """The rest of the construction: the layout against the model description, the buffers, the instance."""
        self.layout = Layout.from_json(Path(self._dir) / "resources" / "layout.json")
        self._vars = {v.name: v for v in self.model_description.modelVariables}
        _check_variables(self.path, self.model_description.modelVariables, self.layout)
        self._vr = {name: v.valueReference for name, v in self._vars.items()}
        self.default_parameters = dict(parameters or {})
        self._check_parameter_names(self.default_parameters)
        self._convert_parameters(self.default_parameters)  # refused here, not at the first reset
        self.tolerance = tolerance
        self.log: deque[str] = deque(maxlen=log_size)
        self.period = self._default_step()
        self.time = self._t_base = 0.0
        self._k = 0

        m, d = self.layout.n_nozzles, self.layout.n_detectors
        self._valve_vr = self._vr_array([f"valve[{i + 1}]" for i in range(m)])
        self._real_vr = self._vr_array(list(REAL_OUTPUTS))
        self._sensor_vr = self._vr_array([f"sensor[{j + 1}]" for j in range(d)])
        self._valve_buf = np.zeros(m, dtype=np.int32)
        self.outputs = np.zeros(len(REAL_OUTPUTS))
        self._sensor_buf = np.zeros(d, dtype=np.int32)
        self._sensors = np.zeros(d, dtype=bool)
        self._sensors_fresh = False

        self._log_key = next(_next_key)
        self._label = f"{self.model_description.coSimulation.modelIdentifier} plant #{self._log_key}"
        self._vshape = (m,)
        _LOGS[self._log_key] = self.log
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _DISPATCH
        self._callbacks.componentEnvironment = self._log_key
        if addLoggerProxy is not None:
            addLoggerProxy(ctypes.byref(self._callbacks))
        ident = self.model_description.coSimulation.modelIdentifier
        with _LOAD_LOCK:  # the working directory is the process's: two threads loading at once must not interleave
            cwd = os.getcwd()
            try:  # fmpy raises plain exceptions: no binary for this platform, a library that does not load, ...
                fmu = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self._dir,
                                modelIdentifier=ident, instanceName=instance_name)
            except Exception as exc:
                raise FMUFileError(f"{self.path}: its binary for this platform cannot be loaded ({exc})") from None
            finally:  # fmpy works in the library's folder while it loads it: a stop must not leave the process there
                os.chdir(cwd)
        try:
            fmu.instantiate(callbacks=self._callbacks, loggingOn=False)
        except Exception as exc:  # fmi2Instantiate returned NULL: another GUID, a resources folder it refuses
            fmu.freeLibrary()
            raise FMUFileError(f"{self.path}: fmi2Instantiate refused it ({exc}; "
                               f"{' '.join(list(self.log)[-1:]) or 'no message'})") from None
        self._fmu = fmu
        # the library's own functions (fmpy's public ``dll``, whose argument types fmpy set):
        # called directly in the hot path, without fmpy's per-call Python wrapper
        dll = self._fmu.dll
        self._set_valves, self._do_step = dll.fmi2SetInteger, dll.fmi2DoStep
        self._get_reals, self._get_booleans = dll.fmi2GetReal, dll.fmi2GetBoolean
        self._comp = self._fmu.component
        self._fast = _master_step_args(self)
        self._initialized = False
        # ctypes views of the fixed buffers, made once: nothing is allocated per step
        uint_p, int_p = ctypes.POINTER(ctypes.c_uint), ctypes.POINTER(ctypes.c_int)
        self._args_set_valves = (self._comp, self._valve_vr.ctypes.data_as(uint_p), m,
                                 self._valve_buf.ctypes.data_as(int_p))
        self._args_get_reals = (self._comp, self._real_vr.ctypes.data_as(uint_p), len(self._real_vr),
                                self.outputs.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
        self._args_get_sensors = (self._comp, self._sensor_vr.ctypes.data_as(uint_p), d,
                                  self._sensor_buf.ctypes.data_as(int_p))

    # -- helpers ---------------------------------------------------------------
    def _default_step(self) -> float:
        return checked_period(self.model_description.defaultExperiment, self.path)

    def _vr_array(self, names: list[str]) -> np.ndarray:
        missing = [n for n in names if n not in self._vr]
        if missing:
            raise FMUFileError(f"{self.path}: the FMU has no variable {missing[0]!r}")
        return np.array([self._vr[n] for n in names], dtype=np.uint32)

    def _check_parameter_names(self, params: Mapping[str, float]) -> None:
        for name in params:
            var = self._vars.get(name)
            if var is None or var.causality != "parameter":
                known = sorted(n for n, v in self._vars.items() if v.causality == "parameter")
                raise InputError(f"unknown parameter {name!r} of {self.path.name}; known: {', '.join(known)}")

    def _check(self, function: str, status: int) -> None:
        if status > 1:  # fmi2Discard, fmi2Error, fmi2Fatal
            raise FMIError(function, status, list(self.log))

    def _alive(self, what: str) -> None:
        if self._fmu is None:  # the library is unloaded: a call would jump into nothing
            raise PlantClosedError(f"{what}: {self.path.name}: the plant was closed")

    def call(self, function: str, *args):
        """Call an fmpy ``FMU2Slave`` method by name; a failure becomes :class:`FMIError`.

        A low-level escape hatch for FMU conformance tests and tools; the master, the
        identification and the environments use the methods of this class instead.
        """
        self._alive(function)
        fmi_name = "fmi2" + function[:1].upper() + function[1:]
        try:
            return getattr(self._fmu, function)(*args)
        except FMICallException as exc:  # the FMU's own status
            raise FMIError(fmi_name, exc.status, list(self.log)) from exc
        except (ctypes.ArgumentError, TypeError, OSError) as exc:  # the call never reached the FMU
            raise FMIError(fmi_name, None, [*self.log, f"[Error] {exc}"]) from exc

    def vr(self, name: str) -> int:
        """Value reference of a variable (resolved once, here, by name)."""
        try:
            return self._vr[name]
        except KeyError:
            raise InputError(f"{self.path.name} has no variable {name!r}") from None

    def parameter(self, name: str) -> float | int | bool:
        """The value in force of a parameter (SI): read from the FMU once it is initialized.

        Before the first :meth:`reset`, the value the next reset will set (the plant's
        default parameters, else the FMU's start value).
        """
        var = self._vars.get(name)
        if var is None or var.causality != "parameter":
            self._check_parameter_names({name: None})
        if not self._initialized:
            if name in self.default_parameters:
                return _convert(name, var, self.default_parameters[name])
            return _start_value(var)
        return self.call(f"get{var.type}", [var.valueReference])[0]

    # -- life cycle ------------------------------------------------------------
    def reset(self, **parameters: float) -> None:
        """Start a new run at t = 0 with the default parameters updated by ``parameters``."""
        params = {**self.default_parameters, **parameters}
        self._check_parameter_names(params)
        values = self._convert_parameters(params)  # every value checked before any FMI call
        if self._initialized:
            self.call("reset")
        self._set_parameters(values)
        self.call("setupExperiment", self.tolerance, 0.0)
        self.call("enterInitializationMode")
        self.call("exitInitializationMode")
        self._initialized = True
        self.time = self._t_base = 0.0
        self._k = 0
        self._read_outputs()

    def _convert_parameters(self, params: Mapping[str, float]) -> dict:
        """The parameters as their FMI types, each checked against its declared range (InputError)."""
        return {name: _convert(name, self._vars[name], value) for name, value in params.items()}

    def _set_parameters(self, params: Mapping[str, float]) -> None:
        by_type: dict[str, tuple[list[int], list]] = {"Real": ([], []), "Integer": ([], []), "Boolean": ([], [])}
        for name, value in params.items():
            type_ = self._vars[name].type
            by_type[type_][0].append(self._vr[name])
            by_type[type_][1].append(value)
        for type_, (vrs, values) in by_type.items():
            if vrs:
                self.call(f"set{type_}", vrs, values)

    def set_disturbance(self, fx: float, fy: float) -> None:
        """External disturbance force (N) applied from now on."""
        self.call("setReal", [self._vr["disturbance_fx"], self._vr["disturbance_fy"]], [fx, fy])

    def step(self, valves: np.ndarray, h: float | None = None) -> None:
        """Write all valves, advance one period (or ``h`` seconds), read all real outputs.

        ``valves`` holds one command in {-1, 0, 1} per nozzle (layout order): an array (or a
        sequence) of integers, or of integer-valued floats, of shape (M,); anything else (0.7,
        2**32 + 1, NaN, a scalar, another shape) raises :class:`InputError` before any FMI call.
        ``h``, if given, is a finite number of seconds > 0.  The detectors are read on first
        access to :attr:`sensors` after the step.  Without ``h`` the plant counts periods: its
        time after k steps is exactly ``k * period``.
        """
        if self._fmu is None:
            self._alive("step")
        if h is None:
            # periods counted, not summed: t = t_base + k T (as masters that keep integer time do)
            t_next = self._t_base + (self._k + 1) * self.period
        elif _number(h) and 0 < h < math.inf:
            t_next = self.time + h
        else:
            raise InputError(f"step: h = {show_value(h)}: expected a finite number of seconds > 0 "
                             "(or None: one period)")
        if self._fast is not None:  # the same three FMI calls, made from C in one crossing
            fn, heads, (period, period_p) = self._fast
            try:  # an array of a dtype the C side checks, of the right shape: copied as it is
                stage, kind = heads[valves.dtype]
                if valves.shape != self._vshape:
                    raise KeyError
                stage[:] = valves
            except (AttributeError, KeyError, TypeError):  # anything else: checked here, as int32
                stage, kind = heads[_INT32_DTYPE]
                stage[:] = self._checked_valves(valves, "step")
            status = fn(period_p, kind, self.time, t_next - self.time)
            if status > 1:
                if status == _BAD_COMMAND:
                    self._checked_valves(stage, "step")  # raises, naming the index and the value
                    raise InputError(f"step: valves = {show_value(valves)}: refused")  # pragma: no cover
                self._check(("fmi2SetInteger", "fmi2DoStep", "fmi2GetReal")[period.failed], status)
        else:
            self._valve_buf[:] = self._checked_valves(valves, "step")
            status = self._set_valves(*self._args_set_valves)
            if status > 1:
                self._check("fmi2SetInteger", status)
            status = self._do_step(self._comp, self.time, t_next - self.time, 1)
            if status > 1:
                self._check("fmi2DoStep", status)
            status = self._get_reals(*self._args_get_reals)
            if status > 1:
                self._check("fmi2GetReal", status)
        if h is None:
            self._k += 1
        else:
            self._t_base, self._k = t_next, 0
        self.time = t_next
        self._sensors_fresh = False

    def _checked_valves(self, valves, what: str) -> np.ndarray:
        """``valves`` as an array of exact commands in {-1, 0, 1} of shape (M,), or InputError."""
        m = len(self._valve_buf)
        expected = f"expected integers in {{-1, 0, 1}}, one per nozzle (an array of shape ({m},))"
        if valves is None or isinstance(valves, (str, bytes)):
            raise InputError(f"{what}: valves = {show_value(valves)}: {expected}")
        try:
            arr = np.asarray(valves)
        except Exception:  # ragged sequences and the like
            raise InputError(f"{what}: valves = {show_value(valves)}: {expected}") from None
        if arr.ndim == 0:
            raise InputError(f"{what}: valves = {show_value(valves)}: {expected} (a scalar is not broadcast)")
        if arr.shape != (m,):
            raise InputError(f"{what}: valves of shape {arr.shape}: {expected} (no broadcasting)")
        kind = arr.dtype.kind
        if kind == "b":
            return arr.astype(np.int32)
        if kind in "iu":
            bad = (arr < -1) | (arr > 1)
        elif kind == "f":
            bad = ~((arr == -1) | (arr == 0) | (arr == 1))
        else:
            raise InputError(f"{what}: valves of dtype {arr.dtype}: {expected}")
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"{what}: valves[{i}] = {show_value(arr[i])}: {expected}")
        return arr.astype(np.int32)

    def _read_outputs(self) -> None:
        self._check("fmi2GetReal", self._get_reals(*self._args_get_reals))
        self._sensors_fresh = False

    def set_valves(self, valves: np.ndarray) -> None:
        """Write all valves (one command in {-1, 0, 1} per nozzle) without stepping.

        The outputs are read again, so :attr:`outputs` (and :meth:`thrust`) show the thrust
        the new commands give in the current state.
        """
        self._alive("set_valves")
        self._valve_buf[:] = self._checked_valves(valves, "set_valves")
        self._check("fmi2SetInteger", self._set_valves(*self._args_set_valves))
        self._read_outputs()

    def thrust(self) -> np.ndarray:
        """The thrust (F_Tx, F_Ty in N; M_T in N m) of the current state and valves (a copy)."""
        return self.outputs[6:9].copy()

    @property
    def sensors(self) -> np.ndarray:
        """The detector readings at the current time (bool array of shape (D,), read in one call)."""
        if not self._sensors_fresh:
            self._alive("sensors")
            self._check("fmi2GetBoolean", self._get_booleans(*self._args_get_sensors))
            np.not_equal(self._sensor_buf, 0, out=self._sensors)
            self._sensors_fresh = True
        return self._sensors

    # -- FMU states ------------------------------------------------------------
    def _own(self, snapshot, what: str):
        """The FMU-state handle of a live snapshot of this plant, or InputError naming the argument."""
        self._alive(what)
        if type(snapshot) is not Snapshot:
            raise InputError(f"{what}: {show_value(snapshot)} is not a snapshot of this plant (expected a value "
                             "returned by save_state or deserialize_state)")
        if snapshot._owner() is not self:
            raise InputError(f"{what}: {snapshot!r} is a snapshot of another plant ({snapshot._label}), not of "
                             f"{self._label}; move a state with serialize_state on its plant and "
                             "deserialize_state on this one")
        if snapshot._handle is None:
            raise InputError(f"{what}: {snapshot!r}: the snapshot was freed by free_state; take a new one "
                             "with save_state")
        return snapshot._handle

    def save_state(self) -> Snapshot:
        """An opaque snapshot of the plant (an FMU state), accepted by this plant only."""
        return Snapshot(self.call("getFMUstate"), self, self.time)

    def restore_state(self, snapshot: Snapshot) -> None:
        """Go back to a snapshot taken by :meth:`save_state` or :meth:`deserialize_state` of this plant."""
        self.call("setFMUstate", self._own(snapshot, "restore_state"))
        self.time = self.call("getRealStatus", fmi2LastSuccessfulTime)
        k = round(self.time / self.period)
        if k * self.period == self.time:  # a time on the period grid: keep counting from 0
            self._t_base, self._k = 0.0, k
        else:
            self._t_base, self._k = self.time, 0
        self._read_outputs()

    def free_state(self, snapshot: Snapshot) -> None:
        """Free a snapshot of this plant (it is refused afterwards)."""
        handle = self._own(snapshot, "free_state")
        self.call("freeFMUstate", handle)
        snapshot._handle = None

    def serialize_state(self, snapshot: Snapshot) -> bytes:
        """The bytes of a snapshot of this plant (to store it, or restore it in another instance)."""
        return bytes(self.call("serializeFMUstate", self._own(snapshot, "serialize_state")))

    def deserialize_state(self, data: bytes) -> Snapshot:
        """A snapshot of this plant from bytes written by :meth:`serialize_state` (of any plant of the same FMU)."""
        self._alive("deserialize_state")
        if not isinstance(data, (bytes, bytearray, memoryview)):
            raise InputError(f"deserialize_state: data = {show_value(data)}: expected the bytes of serialize_state")
        handle = self.call("deSerializeFMUstate", bytes(data))
        return Snapshot(handle, self, None)

    def close(self) -> None:
        """Free the instance and remove the extracted FMU (also of a plant whose construction failed)."""
        if getattr(self, "_fmu", None) is not None:
            try:
                self._fmu.freeInstance()
            finally:
                self._fmu = None
        _LOGS.pop(getattr(self, "_log_key", None), None)
        if getattr(self, "_owns_dir", False) and getattr(self, "_dir", None):
            _release(self._dir)
            self._dir = None

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self, _finalizing=sys.is_finalizing) -> None:  # pragma: no cover - best effort
        # no import here: at the interpreter's teardown an import fails ("import of sys halted") and prints
        if _finalizing():  # Python is exiting: the FMU's logger callback could no longer enter it (a fatal
            return  # error, "PyThreadState_Get"); the process's end frees the instance, _remove_live_folders its folder
        try:
            self.close()
        except Exception:
            pass
