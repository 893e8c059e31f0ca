"""The paper's three tasks: start state, reward, termination and success.

Positions are in mm and speeds in mm/s, as the paper writes them (the observation of
:mod:`airjet_ctrl.controller`); the FMU start parameters a task returns are SI.

=================  ========  =========================================================
task               FMU       paper
=================  ========  =========================================================
stabilization      strip     sections 3.3 and 4.5: hold y at y_g = 9.5 mm, eq. (12)
conveying          surface   sections 3.4 and 4.6: from (7.5, 1.5) mm at vx0 in
                             [-50, -10] mm/s to the middle of the north border, eq. (13)
conveying-local    surface   section 5.4: from the centre at -1 mm/s, eq. (13)
=================  ========  =========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from airjet_ctrl import conveying_dvf, conveying_field, stabilization_dvf, stabilization_field
from airjet_ctrl.errors import InputError
from airjet_ctrl.layout import Layout
from airjet_ctrl.tabular import column_agents, nozzle_agents
from airjet_ctrl.tiles import conveying_tiling, stabilization_tiling

__all__ = ["Task", "Stabilization", "Conveying", "ConveyingLocal", "Perturbation", "TASKS", "get_task"]


@dataclass(frozen=True)
class Perturbation:
    """A short external push: a constant disturbance force over ``duration`` seconds from ``time``.

    Attributes
    ----------
    time : float
        Start, s.
    force : tuple of float
        (F_x, F_y), N.
    duration : float
        Length, s (default two periods).
    """

    time: float
    force: tuple[float, float]
    duration: float = 0.02

    def active(self, t: float) -> bool:
        return self.time - 1e-9 <= t < self.time + self.duration - 1e-9


@dataclass(frozen=True)
class Task:
    """Base class of the tasks.

    Attributes
    ----------
    name : str
        Task name as the CLI spells it.
    fmu : str
        ``"strip"`` or ``"surface"``.
    fixed : dict
        FMU parameters the task always sets (SI).
    max_duration : float
        Episode cap, s (the paper's trials run "at the most 10 seconds").
    figure : int
        The paper's figure of the task's evaluation (11: the stabilization's pushes; 12: the conveying
        speeds).
    tiling_choice : str
        The reading's choice (:data:`co_sim.studies.readings.CHOICES`) that sets the tiling step of the
        task's broadcast-state learners, mm.
    classical : tuple of str
        The built-in controllers of :mod:`co_sim.core.controllers` that apply (vector fields).
    learners : tuple of str
        The learning algorithms that apply: broadcast-state learners (:data:`airjet_ctrl.LEARNERS`) or,
        for a decentralized task, the per-nozzle learners of the options framework.
    decentralized : bool
        One agent per nozzle on its own detectors (section 5), not a broadcast state.
    start_values : dict
        The start values a user may give: name -> (low, high), mm or mm/s, or None for a position
        anywhere inside the layout's area along its axis (:meth:`start_range`).
    paper_training : dict or None
        The paper's training settings of the task (:meth:`co_sim.studies.training.TrainConfig.paper`);
        None: the task is trained by the table-1 protocol only.
    reward_bound : float or None
        The largest absolute reward :meth:`reward` gives (None: not known, a subclass's own reward): a policy's value
        tables are checked against what such rewards can produce (:func:`airjet_ctrl.policies.load_policy`).
    """

    name: str
    fmu: str
    fixed: dict = field(default_factory=dict)
    max_duration: float = 10.0
    figure: int = 12
    tiling_choice: str = "conveying_step_mm"
    classical: tuple[str, ...] = ("pvf", "dvf")
    learners: tuple[str, ...] = ("q", "qlambda")
    decentralized: bool = False
    start_values: dict = field(default_factory=dict)
    paper_training: dict | None = None
    reward_bound: float | None = None

    def start_range(self, value: str, layout: Layout) -> tuple[float, float]:
        """The range a given start ``value`` must lie in (mm or mm/s) on ``layout``, or an InputError naming the
        ones that apply."""
        if value not in self.start_values:
            given = ", ".join(self.start_values) or "none"
            raise InputError(f"{value}: not a start value of the {self.name} task (it takes: {given})")
        given = self.start_values[value]
        if given is not None:
            return given
        x0, x1, y0, y1 = layout.area
        return (x0, x1) if value.startswith("x") else (y0, y1)

    def shaped(self, choices: dict) -> Task:
        """The task as a reading's open choices shape it (default: unchanged)."""
        return self

    def static_field(self, layout: Layout):
        """The task's static programmable vector field: one valve command per nozzle (paper, figures 5 and 7)."""
        raise InputError(f"the {self.name} task has no static vector field")

    def dynamic_field(self, layout: Layout, thrust_map, model):
        """The task's closed-loop dynamic vector field (:mod:`airjet_ctrl.dynamic_vf`)."""
        raise InputError(f"the {self.name} task has no dynamic vector field")

    def learning_tiling(self, layout: Layout, step_mm: float):
        """(tiling, agent of each nozzle, features) of the task's broadcast-state learners."""
        raise InputError(f"the {self.name} task has no broadcast-state learners")

    def outcome(self, ep) -> str:
        """How an episode ended, in a few words."""
        return "left the area" if ep.terminated else ("time limit" if ep.truncated else "ended")

    def start(self, layout: Layout, rng: np.random.Generator, **given: float) -> dict:
        """FMU start parameters (SI) of an episode: ``given`` values (mm, mm/s) or the task's draw."""
        raise NotImplementedError

    def reward(self, s: np.ndarray, s_prev: np.ndarray, layout: Layout):
        """Reward of the transition to state ``s`` (mm) from ``s_prev``.

        ``s`` and ``s_prev`` are one state (shape (6,): a float is returned) or the states
        of R runs (shape (R, 6): an array of R rewards), as every method of a task takes them.
        """
        raise NotImplementedError

    def terminated(self, s: np.ndarray, layout: Layout):
        """True when the centre has left the task's area (the episode ends)."""
        x0, x1, y0, y1 = self.bounds(layout)
        x, y = _column(s, 0), _column(s, 1)
        return _not((x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1))

    def bounds(self, layout: Layout) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the area the centre must stay in, mm."""
        return layout.area

    def success(self, s: np.ndarray, s_prev: np.ndarray, layout: Layout):
        """Whether an episode that ends on this transition succeeded (None: no notion of success)."""
        return None

    def native_terms(self, layout: Layout) -> dict | None:
        """The constants of this task's reward and end in C (``fmu_build/src/lockstep.c``), or None: a task
        whose reward has no C version runs its periods in the Python loop."""
        return None

    def _terms(self, layout: Layout, kind: int, **values) -> dict:
        bx0, bx1, by0, by1 = self.bounds(layout)
        ax0, ax1, ay0, ay1 = layout.area
        return {"task": kind, "bx0": bx0, "bx1": bx1, "by0": by0, "by1": by1, "ax0": ax0, "ax1": ax1, "ay0": ay0,
                "ay1": ay1, "y_g": 0.0, "rho": 0.0, "x_target": 0.0, **values}


@dataclass(frozen=True)
class Stabilization(Task):
    """Hold the part at y_g on the strip, x and theta locked (paper, sections 3.3 and 4.5).

    Reward, eq. (12): 1 when both y_k and y_{k-1} lie within rho of y_g; -1 when y_k
    leaves [y_min, y_max] (the strip, 0 .. 19 mm); 0 otherwise.  Start: y0 uniform in
    [3, 15] mm, at rest or with a y-speed uniform in ``vy0_range``, unless given.
    """

    name: str = "stabilization"
    fmu: str = "strip"
    fixed: dict = field(default_factory=lambda: {"lock_x": True, "lock_theta": True})
    figure: int = 11
    tiling_choice: str = "stabilization_dy_mm"
    reward_bound: float = 1.0  #: the largest absolute reward of eq. (12): 1 held, -1 lost
    start_values: dict = field(default_factory=lambda: {"y0": None})
    paper_training: dict | None = field(default_factory=lambda: dict(algo="q", trials=300, lam=0.0, bias=0.0))
    y_g: float = 9.5
    rho: float = 0.5
    band: float = 0.1  #: the +/- band of the paper's figure 11, mm
    y0_range: tuple[float, float] = (3.0, 15.0)
    vy0_range: tuple[float, float] = (0.0, 0.0)
    """Range of the initial y-speed of a drawn start, mm/s ((0, 0): at rest; the reading's
    ``stabilization_vy0_mm_s``): section 4.5's "random initial state" names y0 only."""

    def shaped(self, choices):
        """The training starts' y-speeds from the reading's ``stabilization_vy0_mm_s`` (0: at rest)."""
        v = float(choices.get("stabilization_vy0_mm_s", 0.0))
        return replace(self, vy0_range=(-v, v)) if v > 0 else self

    def static_field(self, layout):
        return stabilization_field(layout, self.y_g)

    def dynamic_field(self, layout, thrust_map, model):
        return stabilization_dvf(layout, thrust_map, model, self.y_g)

    def learning_tiling(self, layout, step_mm):
        """The strip's columns as agents on the state y (section 3.3)."""
        return stabilization_tiling(layout.area[2:], step_mm), column_agents(layout), "y"

    def outcome(self, ep):
        return "left the strip" if ep.terminated else f"y = {ep.state[-1, 1]:.2f} mm at the end"

    def start(self, layout, rng, **given):
        y0 = given.pop("y0", None)
        vy0 = given.pop("vy0", None)
        if y0 is None:
            y0 = rng.uniform(*self.y0_range)
            if vy0 is None and self.vy0_range != (0.0, 0.0):  # drawn after y0: at rest, the draws are today's
                vy0 = rng.uniform(*self.vy0_range)
        x_mid = 0.5 * (layout.area[0] + layout.area[1])
        out = {"x0": x_mid * 1e-3, "y0": y0 * 1e-3, "vy0": (0.0 if vy0 is None else vy0) * 1e-3}
        _no_more(given, self.name)
        return out

    def reward(self, s, s_prev, layout):
        lo, hi = self.y_g - self.rho, self.y_g + self.rho
        y, y_prev = _column(s, 1), _column(s_prev, 1)
        held = (lo <= y) & (y <= hi) & (lo <= y_prev) & (y_prev <= hi)
        return _pick(self.terminated(s, layout), -1.0, _pick(held, 1.0, 0.0))

    def native_terms(self, layout):
        if type(self).reward is not Stabilization.reward or type(self).terminated is not Task.terminated:
            return None  # a subclass with its own reward: the Python loop
        return self._terms(layout, 0, y_g=self.y_g, rho=self.rho)

    def perturbations(self, times, *, mass: float, period: float, kick: float = 20.0,
                      periods: int = 2) -> list[Perturbation]:
        """Short pushes along y at ``times`` (s), alternately north and south.

        Each push is a speed kick of ``kick`` mm/s (the paper's figures 6 and 11 do not give
        their size; 20 mm/s is this project's reading) given over ``periods`` sample periods
        to the part of ``mass`` kg: a force of mass * kick / (periods * period), 6.6 uN for
        two 0.01 s periods on appendix A's 6.6 mg part.  Pass the plant's mass and period in
        force (:meth:`co_sim.core.master.Simulation.perturbations` does).
        """
        duration = periods * period
        force = mass * (kick * 1e-3) / duration
        return [Perturbation(t, (0.0, force if k % 2 == 0 else -force), duration) for k, t in enumerate(times)]


@dataclass(frozen=True)
class Conveying(Task):
    """Convey the part to the middle of the north border (paper, sections 3.4 and 4.6).

    Reward, eq. (13), with x_target the middle of the north border (the paper writes
    x_max in the exponent; its text's target is the middle): 10 exp(-(x - x_target)^2 / 2)
    when the centre reaches y_max, -3 when it crosses another border, 0 otherwise.
    Success: the centre crosses the north border within x_target +/- 2.5 mm.
    """

    name: str = "conveying"
    fmu: str = "surface"
    reward_bound: float = 10.0  #: the largest absolute reward of eq. (13): 10 at the target, -3 at another border
    start_values: dict = field(default_factory=lambda: {"vx0": (-500.0, 500.0)})
    paper_training: dict | None = field(default_factory=lambda: dict(algo="qlambda", trials=1000, lam=0.7, bias=1.0))
    x_start: float = 7.5
    y_start: float = 1.5
    vx0_range: tuple[float, float] = (-50.0, -10.0)
    window: float = 2.5

    def static_field(self, layout):
        return conveying_field(layout)

    def dynamic_field(self, layout, thrust_map, model):
        return conveying_dvf(layout, thrust_map, model)

    def learning_tiling(self, layout, step_mm):
        """Every nozzle an agent on the state (x, y) (section 3.4)."""
        return conveying_tiling(layout.area, step_mm), nozzle_agents(layout), "xy"

    def outcome(self, ep):
        if ep.crossing_x is not None:
            return f"crossed the north border at x = {ep.crossing_x:.2f} mm" + (" (success)" if ep.success else "")
        return "time limit" if ep.truncated else "left by another border"

    def x_target(self, layout: Layout) -> float:
        return 0.5 * (layout.area[0] + layout.area[1])

    def start(self, layout, rng, **given):
        vx0 = given.pop("vx0", None)
        if vx0 is None:
            vx0 = rng.uniform(*self.vx0_range)
        out = {"x0": given.pop("x0", self.x_start) * 1e-3, "y0": given.pop("y0", self.y_start) * 1e-3,
               "vx0": vx0 * 1e-3, "vy0": given.pop("vy0", 0.0) * 1e-3}
        _no_more(given, self.name)
        return out

    def reward(self, s, s_prev, layout):
        x0, x1, y0, y1 = layout.area
        x, y = _column(s, 0), _column(s, 1)
        north = 10.0 * _exp(-((x - self.x_target(layout)) ** 2) / 2.0)
        return _pick(y >= y1, north, _pick((x < x0) | (x > x1) | (y < y0), -3.0, 0.0))

    def native_terms(self, layout):
        if (type(self).reward is not Conveying.reward or type(self).terminated is not Task.terminated
                or type(self).x_target is not Conveying.x_target):
            return None  # a subclass with its own reward: the Python loop
        return self._terms(layout, 1, x_target=self.x_target(layout))

    def crossing_points(self, s, s_prev, layout) -> np.ndarray:
        """x (mm) where each segment s_prev -> s crosses the north border, NaN where it does not (shape (R,))."""
        y1 = layout.area[3]
        x, y, xp, yp = _column(s, 0), _column(s, 1), _column(s_prev, 0), _column(s_prev, 1)
        crosses = (y >= y1) & (yp < y1)
        if not isinstance(crosses, np.ndarray):
            return xp + (y1 - yp) / (y - yp) * (x - xp) if crosses else np.nan
        with np.errstate(invalid="ignore", divide="ignore"):
            f = (y1 - yp) / (y - yp)
            return np.where(crosses, xp + f * (x - xp), np.nan)

    def crossing_point(self, s, s_prev, layout) -> float | None:
        """x (mm) where the segment s_prev -> s crosses the north border, or None."""
        x = float(self.crossing_points(s, s_prev, layout))
        return None if np.isnan(x) else x

    def success(self, s, s_prev, layout):
        x = self.crossing_points(s, s_prev, layout)
        with np.errstate(invalid="ignore"):
            return abs(x - self.x_target(layout)) <= self.window


@dataclass(frozen=True)
class ConveyingLocal(Conveying):
    """Conveying for the fully decentralized controllers (paper, section 5.4).

    Start at the surface's centre with -1 mm/s to the west; reward, end and success as
    :class:`Conveying`.
    """

    name: str = "conveying-local"
    learners: tuple[str, ...] = ("q", "hysteretic", "soan")
    decentralized: bool = True
    paper_training: dict | None = None
    x_start: float = 7.5
    y_start: float = 7.5
    vx0_range: tuple[float, float] = (-1.0, -1.0)


def _column(s: np.ndarray, j: int):
    """Field j of one state (a Python float: the scalar path costs no numpy call) or of a batch (an array)."""
    return float(s[j]) if s.ndim == 1 else s[:, j]


def _exp(v):
    """The C library's exp of one value or of each of a batch: the C lockstep's (lockstep.c) to the bit, where
    numpy's vectorized exp may differ by an ulp."""
    return math.exp(v) if isinstance(v, float) else np.array([math.exp(e) for e in v.tolist()])


def _pick(cond, a, b):
    """``a`` where ``cond`` else ``b``: np.where for a batch, a conditional for one state."""
    return np.where(cond, a, b) if isinstance(cond, np.ndarray) else (a if cond else b)


def _not(cond):
    return ~cond if isinstance(cond, np.ndarray) else not cond


def _no_more(given: dict, task: str) -> None:
    if given:
        raise InputError(f"task {task}: unknown start value(s) {', '.join(sorted(given))}")


TASKS: dict[str, Task] = {t.name: t for t in (Stabilization(), Conveying(), ConveyingLocal())}
#: each task's largest absolute reward, by name (the bound of a policy's values: airjet_ctrl.policies.load_policy)
REWARD_BOUNDS: dict[str, float] = {name: t.reward_bound for name, t in TASKS.items() if t.reward_bound is not None}


def get_task(name: str) -> Task:
    """The task of that name, or a ValueError listing the known ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise InputError(f"unknown task {name!r}: expected one of {', '.join(TASKS)}") from None
