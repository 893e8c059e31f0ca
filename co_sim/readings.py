"""The paper's ambiguous readings as named presets, and ``--param NAME=VALUE``.

Where the paper is silent or ambiguous, the choice is a named *reading*, recorded with every
result and switchable by the user (``--reading NAME``), never a hidden default.  A reading
here is a set of FMU parameter values (SI), each with the sentence of the paper it reads.
``--param NAME=VALUE`` sets any FMU parameter on top of the reading (repeatable).

=================  =================================================================
reading            values
=================  =================================================================
weak-damping       K = 2.75e-3 m: appendix A's "2.75" read in mm (the default)
strong-damping     K = 2.75 m: the same number read in m
=================  =================================================================

Appendix A gives "K viscosity coefficient 2.75" with no unit; eq. (6), F_V = -K eta v, needs
K to be a length.  Read in mm, the damping time m / (K eta) is about 133 s and the static
field oscillates for seconds ("very oscillatory and non-harmonic", figure 6); read in m it is
about 0.13 s and the static field settles within 0.5 s, which contradicts figure 6 and the
introduction ("the damping of the motion is very weak").  Issue 17 measures the claims of the
paper under each reading; the other open choices (layouts, tilings, perturbation size, the
SOaN variant) are not yet fields of a reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from airjet_ctrl.errors import InputError

__all__ = ["Reading", "READINGS", "DEFAULT_READING", "parse_params", "resolve", "check_against_fmus", "record",
           "record_or_default"]


@dataclass(frozen=True)
class Reading:
    """A named set of FMU parameter values (SI) for the paper's open choices.

    Attributes
    ----------
    name : str
        As ``--reading`` spells it.
    summary : str
        One line for reports.
    parameters : dict
        FMU parameters, SI units.
    sources : dict
        For each parameter, the sentence of the paper it reads and how.
    """

    name: str
    summary: str
    parameters: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"name": self.name, "summary": self.summary, "parameters": dict(self.parameters),
                "sources": dict(self.sources)}


_K_SOURCE = ("appendix A: 'K viscosity coefficient 2.75', no unit; eq. (6) F_V = -K eta v needs K to be a "
             "length")
READINGS: dict[str, Reading] = {r.name: r for r in (
    Reading("weak-damping", "K = 2.75 mm (damping time m/(K eta) about 133 s: the weakly damped plant of "
                            "figure 6 and the introduction)",
            {"K": 2.75e-3}, {"K": _K_SOURCE + "; read in mm"}),
    Reading("strong-damping", "K = 2.75 m (damping time about 0.13 s: the static field settles, against "
                              "figure 6)",
            {"K": 2.75}, {"K": _K_SOURCE + "; read in m"}),
)}
DEFAULT_READING = "weak-damping"


def _value(text: str, item: str):
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        v = int(low)
        return v
    except ValueError:
        pass
    try:
        v = float(low)
    except ValueError:
        raise InputError(f"--param {item}: value {text!r} is not a number (or true/false)") from None
    if not math.isfinite(v):
        raise InputError(f"--param {item}: value {text!r}: expected a finite number")
    return v


def parse_params(items: list[str] | None) -> dict:
    """``["K=2.75", "m=1e-5"]`` as a dict of FMU parameter values; a malformed item raises InputError."""
    out: dict = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name or not text.strip():
            raise InputError(f"--param {item!r}: expected NAME=VALUE (an FMU parameter and its value in SI "
                             "units, e.g. --param K=2.75)")
        if name in out:
            raise InputError(f"--param {name}: given twice")
        out[name] = _value(text, item)
    return out


def resolve(reading: str | None, params: list[str] | None = None) -> tuple[Reading, dict]:
    """The reading of that name (default :data:`DEFAULT_READING`) and the FMU parameters in force: the
    reading's values with ``--param`` items on top."""
    name = DEFAULT_READING if reading is None else reading
    if name not in READINGS:
        raise InputError(f"--reading {name!r}: expected one of {', '.join(READINGS)}")
    r = READINGS[name]
    return r, {**r.parameters, **parse_params(params)}


def check_against_fmus(parameters: dict, fmus: list[str]) -> None:
    """Refuse, before anything runs, a parameter one of ``fmus`` lacks or a value outside its range.

    The message names the parameter and the range the FMU declares (from :class:`co_sim.plant.Plant`).
    """
    from .plant import check_parameters

    for fmu in fmus:
        check_parameters(fmu, parameters)


def record(reading: Reading, parameters: dict) -> dict:
    """What every output records of the reading in force: its name, its values, and the parameters used."""
    return {"reading": reading.name, "reading_values": dict(reading.parameters),
            "fmu_parameters": dict(parameters),
            "overrides": {k: v for k, v in parameters.items() if reading.parameters.get(k, object()) != v}}


def record_or_default(rec: dict | None, parameters: dict | None) -> dict:
    """``rec`` as it is, or (a caller of the Python API that named no reading) the default reading's record with
    ``parameters`` on top: what every summary.json stores."""
    if rec is not None:
        return rec
    r = READINGS[DEFAULT_READING]
    return record(r, {**r.parameters, **(parameters or {})})
