"""Which path a learning controller's period runs on: the C step (default where it is built) or Python.

The C step (:mod:`airjet_ctrl.native`) lives in ``libairjet_step.so`` beside the FMUs
(:func:`~co_sim.core.plant.fmu_home`).  :func:`put_on_path` is the one switch every command
goes through: ``"c"`` (the default, :data:`DEFAULT`), ``"python"`` (the reference), or
``"auto"`` (C where the controller and the library allow it, else Python).  The environment
variable ``AIRJET_LEARNER_PATH`` sets the default for a whole process tree (``python`` to run
every study on the reference).  Results record the path that ran (``learner_path``); a
command on the Python path says so in its progress line.
"""

from __future__ import annotations

import os
from functools import lru_cache

from airjet_ctrl.native import PATHS, NativeError, NativeLibrary, attach, detach, supported

from .errors import InputError
from .plant import fmu_home

__all__ = ["DEFAULT", "CHOICES", "library", "put_on_path", "on_path", "default_path", "progress_note", "check_path"]

#: what the user may ask for
CHOICES = (*PATHS, "auto")
#: the path a command takes unless told
DEFAULT = "auto"


@lru_cache(maxsize=None)
def _library(path: str) -> NativeLibrary | str:
    try:
        return NativeLibrary(path)
    except NativeError as exc:
        return str(exc)


def library() -> NativeLibrary:
    """The C learner step of the FMUs in use (or ``$AIRJET_LEARN_LIBRARY``: another build of it, a port or a
    mutant); :class:`~airjet_ctrl.native.NativeError` when there is none."""
    found = _library(os.environ.get("AIRJET_LEARN_LIBRARY") or str(fmu_home()[0] / "libairjet_step.so"))
    if isinstance(found, str):
        raise NativeError(found)
    return found


def default_path() -> str:
    """``$AIRJET_LEARNER_PATH`` if set (checked), else :data:`DEFAULT`."""
    value = os.environ.get("AIRJET_LEARNER_PATH", DEFAULT)
    if value not in CHOICES:
        raise InputError(f"AIRJET_LEARNER_PATH = {value!r}: expected one of {', '.join(CHOICES)}")
    return value


def put_on_path(controller, path: str | None = None) -> str:
    """Put a learning controller on ``path`` (default :func:`default_path`); returns the path it is on.

    ``"c"`` refuses (:class:`~airjet_ctrl.native.NativeError`) a controller or a build that has
    no C step; ``"auto"`` then takes the Python path.  Controllers that do not learn with
    tables (vector fields, per-run wrappers) are on the Python path whatever is asked.
    """
    path = default_path() if path is None else path
    if path not in CHOICES:
        raise InputError(f"learner path {path!r}: expected one of {', '.join(CHOICES)}")
    if not hasattr(controller, "learners"):
        return "python"
    if path == "python":
        detach(controller)
        return "python"
    try:
        lib = library()
        why = supported(controller, lib)
        if why is not None:
            raise NativeError(f"no C path: {why}")
        attach(controller, lib)
    except NativeError:
        if path == "c":
            raise
        detach(controller)
    return controller.path


def progress_note(*paths: str) -> str:
    """What a progress line adds for the paths its controllers run on: ``" (python path)"`` when one is the
    Python path (a command never runs silently slow), else nothing."""
    return " (python path)" if "python" in paths else ""


def on_path(controller, path: str | None = None):
    """``controller`` put on ``path`` (:func:`put_on_path`), for a loaded policy: returned, so a load reads
    ``on_path(OptionsController.load(...))``."""
    put_on_path(controller, path)
    return controller


def check_path() -> str:
    """The path in force (:func:`default_path`), checked before a command starts: an unknown value, or ``c``
    without a C learner step, raises (:class:`InputError`, :class:`~airjet_ctrl.native.NativeError`)."""
    path = default_path()
    if path == "c":
        library()
    return path
