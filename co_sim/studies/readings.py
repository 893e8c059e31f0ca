"""The paper's ambiguous readings as named presets, ``--param NAME=VALUE`` and ``--choice NAME=VALUE``.

Where the paper is silent or ambiguous, the choice is a named *reading*, recorded with every
result and switchable by the user (``--reading NAME``), never a hidden default.  A reading
holds two kinds of fields, each with the sentence of the paper it reads:

* ``parameters``: FMU parameters (SI), applied to every plant of a command; ``--param
  NAME=VALUE`` sets any FMU parameter on top (repeatable);
* ``choices``: the open choices outside the plant's equations (:data:`CHOICES`: the tilings'
  ranges, the size of the evaluation's pushes, the SOaN variant, the layouts and their
  detectors); ``--choice NAME=VALUE`` sets one on top.

=======================  ==========================================================================
reading                  values
=======================  ==========================================================================
weak-damping             K = 2.75e-3 m: appendix A's "2.75" read in mm (the default)
strong-damping           K = 2.75 m: the same number read in m
weak-damping-wide        weak-damping, the stabilization tiling's displacement axis +/- 1 mm
strong-damping-wide      strong-damping, the same wider displacement axis
weak-damping-2mm-v20     weak-damping, displacement axis +/- 2 mm, training starts moving (+/- 20 mm/s)
strong-damping-2mm-v20   strong-damping, the same
=======================  ==========================================================================

Appendix A gives "K viscosity coefficient 2.75" with no unit; eq. (6), F_V = -K eta v, needs
K to be a length.  Read in mm, the damping time m / (K eta) is about 133 s and the static
field oscillates for seconds ("very oscillatory and non-harmonic", figure 6); read in m it is
about 0.13 s and the static field settles within 0.5 s, which contradicts figure 6 and the
introduction ("the damping of the motion is very weak").  ``airjet readings``
(:mod:`co_sim.studies.study`) measures every claim of the paper under each reading and over a grid of K.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from airjet_ctrl.errors import InputError
from airjet_ctrl.learners import SOAN_PARTS, SOaNRule
from airjet_ctrl.local import DECISION_RULES, DEFAULT_DECISION_RULE
from airjet_ctrl.readers import finite_number
from co_sim.core.master import COMMAND_DELAYS as BATCH_DELAYS

__all__ = ["Reading", "Choice", "CHOICES", "NUMERICS", "numerics_of", "READINGS", "DEFAULT_READING", "parse_params",
           "parse_choices", "resolve", "check_against_fmus", "record", "choices_of", "SIDE_BY_SIDE", "default_reading"]


@dataclass(frozen=True)
class Choice:
    """An open choice outside the plant's equations: its default, its admissible values and the paper's sentence.

    Attributes
    ----------
    name : str
        As ``--choice`` and the records spell it.
    default : float or str
        This project's reading when no preset or ``--choice`` says otherwise.
    unit : str
        Unit of a number ("" for a name).
    low, high : float or None
        Admissible range of a number (inclusive).
    options : tuple of str
        Admissible values of a name.
    integer : bool
        A number that must be whole (its value is then an int).
    source : str
        The sentence of the paper the choice reads, and why it is open.
    """

    name: str
    default: float | str
    unit: str
    source: str
    low: float | None = None
    high: float | None = None
    options: tuple[str, ...] = ()
    integer: bool = False

    def check(self, value, where: str):
        """``value`` as the choice's type, or an InputError naming ``where``, the choice and what it takes."""
        if self.options:
            if value not in self.options:
                raise InputError(f"{where} {self.name}={value!r}: expected one of {', '.join(self.options)}")
            return value
        if not finite_number(value):
            raise InputError(f"{where} {self.name}={value!r}: expected a number in [{self.low:g}, {self.high:g}] "
                             f"{self.unit}")
        if not self.low <= value <= self.high:
            raise InputError(f"{where} {self.name}={value:g}: outside [{self.low:g}, {self.high:g}] {self.unit}")
        if self.integer:
            if value != int(value):
                raise InputError(f"{where} {self.name}={value:g}: expected a whole number in [{self.low:g}, "
                                 f"{self.high:g}] {self.unit}")
            return int(value)
        return float(value)


#: the plant's numerics, in the order of the FMU parameter ``numerics``'s values (0, 1)
NUMERICS = ("switch-located", "paper-ode45")
#: SOaN's default parts (one home: the learner's own defaults)
_SOAN = SOaNRule()
#: every open choice outside the FMU's parameters, with this project's default reading
CHOICES: dict[str, Choice] = {c.name: c for c in (
    Choice("stabilization_dy_mm", 0.6, "mm", "section 4.5: 'a 41 x 41 spatial tile-coding' of (y_k, y_{k-1}), "
           "ranges not given; coded as y_k over the strip and y_k - y_{k-1} over +/- this value (a displacement "
           "per 0.01 s period: 0.6 mm is 60 mm/s)", low=0.05, high=5.0),
    Choice("stabilization_vy0_mm_s", 0.0, "mm/s", "section 4.5: 'each trial starts with the object in a random "
           "initial state (y_0 in [3, 15] mm)': the speed is not named; a training start's y-speed is drawn "
           "uniform in +/- this value (0: at rest)", low=0.0, high=200.0),
    Choice("conveying_step_mm", 0.6, "mm", "section 4.6: a '13 x 13 x 9 x 9' tile-coding of (x_k, y_k, x_{k-1}, "
           "y_{k-1}), ranges not given; the displacement axes over +/- this value", low=0.05, high=5.0),
    Choice("kick_mm_s", 20.0, "mm/s", "figures 6 and 11: 'short perturbations' at 0, 5, 10 s (0, 2, 4 s), size not "
           "given; a speed kick over two periods", low=0.0, high=200.0),
    Choice("soan_alpha_f", _SOAN.alpha_f, "", "section 5.3 and refs. [19, 22]: the rate of SOaN's frequency, not given",
           low=1e-4, high=1.0),
    Choice("soan_frequency", _SOAN.frequency, "", "section 5.3: SOaN's 'farsighted frequency', its rule not given; "
           "'myopic': a hit (a target reaching Qmax) moves F towards 1; 'farsighted': towards F(s', a*) of the "
           "greedy action a* of the next observation (1 at a terminal transition), so F counts what follows the "
           "step too (SOaNRule.frequency)", options=SOAN_PARTS["frequency"]),
    Choice("soan_bootstrap", _SOAN.target, "", "section 5.3: SOaN 'sways from optimistic to neutral evaluation'; the "
           "optimistic estimate bootstraps from the swung values E ('swung') or from the optimistic ones Qmax "
           "('optimistic', distributed Q-learning's target)", options=SOAN_PARTS["target"]),
    Choice("soan_new_max", _SOAN.new_max, "", "refs. [19, 22]: what a target above Qmax does to F: counts as one "
           "more hit ('hit') or sets F to 1 ('restart', as recursive FMQ)", options=SOAN_PARTS["new_max"]),
    Choice("soan_evaluation", _SOAN.evaluation, "", "section 5.3: the 'heuristic evaluation of the action values': "
           "E = F Qmax + (1 - F) Q ('interpolate') or Qmax while F >= soan_swing_threshold and Q below it "
           "('swing', the name's swing between optimistic or neutral)", options=SOAN_PARTS["evaluation"]),
    Choice("soan_swing_threshold", _SOAN.swing_threshold, "", "the frequency at which the 'swing' evaluation "
           "passes from neutral to optimistic, not given", low=0.0, high=1.0),
    Choice("soan_option", _SOAN.option, "", "sections 5.2-5.3: how an option's transition (eq. 17) counts for SOaN: as "
           "any transition ('count'), leaving F as it is ('skip-frequency'), or leaving F and Qmax as they are "
           "('neutral', only Q learns)", options=SOAN_PARTS["option"]),
    Choice("soan_f0", _SOAN.f0, "", "refs. [19, 22]: the initial frequency, not given (1: an untried action is "
           "evaluated optimistically)", low=0.0, high=1.0),
    Choice("soan_qmax_init", _SOAN.qmax_init, "", "refs. [19, 22]: the initial optimistic estimate, not given: an "
           "unvisited pair takes its first target ('first-target') or starts at the initial Q ('q0')",
           options=SOAN_PARTS["qmax_init"]),
    Choice("soan_tol", _SOAN.tol, "", "the tolerance within which a target reaches Qmax and values tie, not given",
           low=0.0, high=1.0),
    Choice("decision_rule", DEFAULT_DECISION_RULE, "", "section 5.2, eqs. (14)-(17): a controlled agent updates and "
           "decides every period ('every-period', as printed), or only when its five detector bits change, "
           "holding its action meanwhile and learning the held decision with the return and discount of the "
           "periods it lasted ('on-change', a semi-Markov reading); for every fully decentralized learner",
           options=DECISION_RULES),
    Choice("command_delay", 0, "periods", "not in the paper: when the command computed from the sample at t_k "
           "acts: over period k (0, AirJet's loop) or over period k + 1 (1: a Jacobi FMI master such as fmpy's "
           "SSP runner or libcosim, and a real cell's computation time; the first sample is not taken, so the "
           "valves stay closed over the first two periods); for every learning and evaluation run",
           low=min(BATCH_DELAYS), high=max(BATCH_DELAYS), integer=True),
    Choice("numerics", NUMERICS[0], "", "section 2.2: 'between step the integration method is ODE45', with no "
           "tolerance: switch-located (the FMU's own trajectory within 1 um of the model's exact solution over 1 s, "
           "the thrust's switches located) or paper-ode45 (MATLAB ode45's method and defaults rtol 1e-3, atol 1e-6, "
           "the switches stepped over: tens of um; AirJet's default before issue 39); the FMU parameter numerics "
           "(fmu_build/MODEL.md, 'Integration between communication points')", options=NUMERICS),
    Choice("surface_layout", "surface", "", "figure 3 (not in the text): pitch, size, which nozzles blow along "
           "which axis, the corners; a layout file of fmu_build/layouts (the FMU must be built from it)",
           options=("surface",)),
    Choice("strip_layout", "strip", "", "section 3.3: the strip of the stabilization task, its layout file",
           options=("strip",)),
    Choice("detectors", "cell-centre", "", "figure 13 (not in the text): one detector per cell at its centre, "
           "each nozzle seeing the five along its jet axis (fmu_build/MODEL.md, 'Layouts and detectors')",
           options=("cell-centre",)),
)}


@dataclass(frozen=True)
class Reading:
    """A named set of values for the paper's open choices.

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
    choices : dict
        The values of :data:`CHOICES` this reading sets (the others keep their default); in force, with
        ``--choice`` on top (and a study's learner settings beside them).
    fmu_parameters : dict or None
        The FMU parameters in force: the reading's with ``--param`` on top (:meth:`applied`); None: the
        reading's own.

    A reading in force is the one value every layer passes on: the FMU parameters the plants get
    (:attr:`parameters_in_force`), every open choice (:meth:`all_choices`, :meth:`choice`) and what
    every output records of it (:meth:`record`).
    """

    name: str
    summary: str
    parameters: dict = field(default_factory=dict)
    sources: dict = field(default_factory=dict)
    choices: dict = field(default_factory=dict)
    fmu_parameters: dict | None = None

    def all_choices(self) -> dict:
        """Every choice of :data:`CHOICES` with this reading's values on the defaults."""
        return {name: self.choices.get(name, c.default) for name, c in CHOICES.items()}

    def choice(self, name: str):
        """One open choice's value (:data:`CHOICES`, its default when the reading does not set it)."""
        return self.choices[name] if name in self.choices else CHOICES[name].default

    @property
    def parameters_in_force(self) -> dict:
        """The FMU parameters the plants get (SI), the ``numerics`` choice's among them."""
        own = self.parameters if self.fmu_parameters is None else self.fmu_parameters
        return {**own, "numerics": NUMERICS.index(self.choice("numerics"))}

    def applied(self, parameters: dict | None = None, choices: dict | None = None) -> Reading:
        """This reading with FMU ``parameters`` and open ``choices`` set on top.

        The FMU parameter ``numerics`` (0 or 1) is the choice ``numerics`` by its index in :data:`NUMERICS`:
        given as a parameter it sets the choice; given both ways, the two must agree."""
        parameters, choices = dict(parameters or {}), dict(choices or {})
        if "numerics" in parameters:
            value = parameters.pop("numerics")
            if isinstance(value, bool) or value not in range(len(NUMERICS)):
                raise InputError(f"--param numerics={value!r}: expected 0 ({NUMERICS[0]}) or 1 ({NUMERICS[1]}), "
                                 "or --choice numerics=NAME")
            if choices.get("numerics", NUMERICS[value]) != NUMERICS[value]:
                raise InputError(f"--param numerics={value} ({NUMERICS[value]}) and --choice numerics="
                                 f"{choices['numerics']} disagree: give one of them")
            choices["numerics"] = NUMERICS[value]
        own = {k: v for k, v in (self.parameters if self.fmu_parameters is None else self.fmu_parameters).items()
               if k != "numerics"}
        return replace(self, fmu_parameters={**own, **parameters}, choices={**self.choices, **choices})

    def record(self) -> dict:
        """What every output records of this reading in force (:func:`record`)."""
        return record(self, self.parameters_in_force)

    @property
    def command_delay(self) -> int:
        """The loop's timing: 0 (the command acts in its own period) or 1 (one period later, as FMI masters)."""
        return int(self.choice("command_delay"))

    def task(self, name: str):
        """The task of that name as this reading's choices shape it (:meth:`co_sim.core.tasks.Task.shaped`)."""
        from co_sim.core.tasks import get_task

        return get_task(name).shaped(self.all_choices())

    def tiling_step(self, task) -> float:
        """The tiling step (mm) of the task's broadcast-state learners (its
        :attr:`~co_sim.core.tasks.Task.tiling_choice`)."""
        return float(self.choice(task.tiling_choice))

    def to_dict(self) -> dict:
        return {"name": self.name, "summary": self.summary, "parameters": dict(self.parameters),
                "sources": dict(self.sources), "choices": self.all_choices()}


_K_SOURCE = ("appendix A: 'K viscosity coefficient 2.75', no unit; eq. (6) F_V = -K eta v needs K to be a "
             "length")
#: the two readings of K: name, value (m), unit read, what follows
_DAMPINGS = (("weak-damping", 2.75e-3, "mm", "damping time m/(K eta) about 133 s: the weakly damped plant of figure 6 "
                                             "and the introduction"),
             ("strong-damping", 2.75, "m", "damping time about 0.13 s: the static field settles, against figure 6"))
#: variants of the stabilization's open choices: suffix, choices, summary
_VARIANTS = (("", {}, ""),
             ("-wide", {"stabilization_dy_mm": 1.0}, "; the stabilization tiling's displacement axis over +/- 1 mm "
                                                     "per period (100 mm/s)"),
             ("-2mm-v20", {"stabilization_dy_mm": 2.0, "stabilization_vy0_mm_s": 20.0},
              "; the stabilization tiling over +/- 2 mm per period, training starts with a y-speed uniform in "
              "+/- 20 mm/s"))
READINGS: dict[str, Reading] = {
    name + suffix: Reading(name + suffix, f"K = 2.75 {unit} ({what}){extra}", {"K": k},
                           {"K": f"{_K_SOURCE}; read in {unit}"}, dict(choices))
    for suffix, choices, extra in _VARIANTS for name, k, unit, what in _DAMPINGS}
DEFAULT_READING = "weak-damping"
#: the readings whose "paper vs ours" tables ``airjet reproduce`` shows side by side
SIDE_BY_SIDE = ("weak-damping", "strong-damping")


def _value(text: str, item: str, flag: str = "--param"):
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
        raise InputError(f"{flag} {item}: value {text!r} is not a number (or true/false)") from None
    if not math.isfinite(v):
        raise InputError(f"{flag} {item}: value {text!r}: expected a finite number")
    return v


def _pairs(items: list[str] | None, flag: str, expected: str):
    """``(name, text, item)`` of each ``NAME=VALUE`` item; a malformed or repeated name raises InputError."""
    seen = set()
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name or not text.strip():
            raise InputError(f"{flag} {item!r}: expected NAME=VALUE ({expected})")
        if name in seen:
            raise InputError(f"{flag} {name}: given twice")
        seen.add(name)
        yield name, text, item


def parse_params(items: list[str] | None) -> dict:
    """``["K=2.75", "m=1e-5"]`` as a dict of FMU parameter values; a malformed item raises InputError."""
    return {name: _value(text, item) for name, text, item in _pairs(
        items, "--param", "an FMU parameter and its value in SI units, e.g. --param K=2.75")}


def parse_choices(items: list[str] | None) -> dict:
    """``["kick_mm_s=10", "soan_bootstrap=optimistic"]`` as a dict of checked :data:`CHOICES` values."""
    out: dict = {}
    for name, text, item in _pairs(items, "--choice", f"NAME one of {', '.join(CHOICES)}"):
        if name not in CHOICES:
            raise InputError(f"--choice {name}: unknown; expected one of {', '.join(CHOICES)}")
        c = CHOICES[name]
        out[name] = c.check(text.strip() if c.options else _value(text, item, "--choice"), "--choice")
    return out


def resolve(reading: str | None, params: list[str] | None = None,
            choices: list[str] | None = None) -> Reading:
    """The reading of that name (default :data:`DEFAULT_READING`) in force: its FMU parameters with the
    ``--param`` items on top and its choices with the ``--choice`` items on top, each item checked."""
    name = DEFAULT_READING if reading is None else reading
    if name not in READINGS:
        raise InputError(f"--reading {name!r}: expected one of {', '.join(READINGS)}")
    return READINGS[name].applied(parse_params(params), parse_choices(choices))


def default_reading(parameters: dict | None = None) -> Reading:
    """The default reading in force, with FMU ``parameters`` on top: what a caller of the Python API that names
    no reading runs under."""
    return READINGS[DEFAULT_READING].applied(parameters)


def check_against_fmus(parameters: dict, fmus: list[str]) -> None:
    """Refuse, before anything runs, a parameter one of ``fmus`` lacks or a value outside its range.

    The message names the parameter and the range the FMU declares, or the FMU's own message for a rule
    its model description cannot state (:func:`co_sim.core.plant.probe_parameters`).
    """
    from co_sim.core.plant import probe_parameters

    for fmu in fmus:
        probe_parameters(fmu, parameters)  # the declared ranges, then the FMU's own checks


def record(reading: Reading, parameters: dict) -> dict:
    """What every output records of the reading in force: its name, its values, the parameters used and
    every open choice's value (``choices``; those set by ``--choice`` also under ``choice_overrides``)."""
    preset = READINGS.get(reading.name)
    preset_choices = preset.all_choices() if preset is not None else {}
    chosen = reading.all_choices()
    return {"reading": reading.name, "reading_values": dict(reading.parameters),
            "fmu_parameters": dict(parameters),
            "overrides": {k: v for k, v in parameters.items()
                          if k != "numerics" and reading.parameters.get(k, object()) != v},
            "choices": chosen,
            "choice_overrides": {k: v for k, v in chosen.items() if preset_choices.get(k) != v}}


def numerics_of(fmu_parameters: dict | None) -> str:
    """The numerics (:data:`NUMERICS`) of a record's FMU parameters; a record without the parameter was made
    before issue 39, under the FMU's old default: paper-ode45."""
    value = (fmu_parameters or {}).get("numerics", NUMERICS.index("paper-ode45"))
    return NUMERICS[int(value)] if value in range(len(NUMERICS)) and not isinstance(value, bool) else str(value)


def choices_of(rec: dict | None) -> dict:
    """Every open choice's value of a record (:func:`record`), the defaults for None or an older record."""
    return {name: c.default for name, c in CHOICES.items()} | dict((rec or {}).get("choices") or {})
