"""Pure aggregation: evaluation episodes' metrics in, the numbers the reports show out.

Every experiment runs in three steps: *run* (the FMU, processes, files), *aggregate*
(this module: plain numbers in, plain numbers out, no FMU, no file, no randomness) and
*render* (text and figures from the aggregated numbers only).  Each quantity a report
shows has one function here, used by every report that shows it: the success rate over
episodes (``airjet table1``, ``airjet compare``, ``airjet sweep``, the training's progress
bar), its mean and standard deviation over runs as the paper's table 1 reports them, the
conveying summaries, the per-speed outcome of figure 12 and the distance of the
stabilization metrics to the paper's figure 11.

Undefined values are ``None`` (JSON ``null``, shown as ``-`` in the tables), never a
made-up number:

- a success rate over no episode (or only episodes whose task has no notion of
  success) is ``None``;
- the standard deviation over runs is the sample one (n - 1, as the paper's table),
  so one run has none: ``None`` (not 0, which would claim a measured spread of zero);
- a mean over no value (no run, no successful crossing) is ``None``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from airjet_ctrl.errors import InputError

__all__ = [
    "RunStats",
    "across_runs",
    "conveying_summary",
    "learning_curve",
    "mean_or_none",
    "per_speed_outcome",
    "recent_mean",
    "stabilization_vs_paper",
    "success_across_runs",
    "success_percent",
    "sweep_key_means",
    "table1_rows",
]


def _countable(s) -> bool:
    """False for an episode without a notion of success (None, or NaN as the training history codes it)."""
    return s is not None and not (isinstance(s, float) and math.isnan(s))


def success_percent(successes: Iterable) -> float | None:
    """Percentage of successful episodes.

    Parameters
    ----------
    successes : iterable of bool
        One truth value per episode; ``None`` or NaN (a task without a notion of success)
        is left out of both counts.

    Returns
    -------
    float or None
        :math:`100 \\, k / n` for k successes among n countable episodes; None when n = 0.
        Computed as ``100 * (k / n)``, bit for bit the ``100 * np.mean(successes)`` of the
        earlier reports.
    """
    kept = [bool(s) for s in successes if _countable(s)]
    if not kept:
        return None
    return 100.0 * (sum(kept) / len(kept))


def mean_or_none(values: Iterable[float]) -> float | None:
    """Arithmetic mean (numpy's), or None for no value."""
    v = [float(x) for x in values]
    return float(np.mean(v)) if v else None


def recent_mean(values: Sequence[float], window: int = 50) -> float | None:
    """Mean of the last ``window`` values (all of them when fewer), None for no value."""
    if window < 1:
        raise InputError(f"recent_mean: window {window}: expected a positive number of values")
    return mean_or_none(list(values)[-window:])


@dataclass(frozen=True)
class RunStats:
    """A quantity measured once per independent run, and its spread.

    Attributes
    ----------
    runs : tuple of float
        The value of each run, in run order.
    mean : float or None
        Mean over the runs; None for no run.
    std : float or None
        Sample standard deviation over the runs (n - 1, as the paper's table 1);
        None for fewer than two runs.
    """

    runs: tuple[float, ...]
    mean: float | None
    std: float | None


def across_runs(values: Iterable[float]) -> RunStats:
    """Mean and sample standard deviation (n - 1) of one value per run."""
    v = tuple(float(x) for x in values)
    mean = float(np.mean(v)) if v else None
    std = float(np.std(v, ddof=1)) if len(v) > 1 else None
    return RunStats(v, mean, std)


def success_across_runs(runs: Iterable[Iterable]) -> RunStats:
    """The paper's table-1 quantity: success percentage of each run's episodes, then mean and std over runs.

    Raises
    ------
    InputError
        A run has no countable episode (its percentage is undefined).
    """
    pct = []
    for r, successes in enumerate(runs):
        p = success_percent(successes)
        if p is None:
            raise InputError(f"run {r}: no episode with a success or failure to count")
        pct.append(p)
    return across_runs(pct)


def table1_rows(successes: Mapping[str, Iterable[Iterable]], labels: Mapping[str, str],
                paper: Mapping[str, tuple[float, float]], greedy: Mapping[str, Iterable[Iterable]] | None = None,
                last: int = 100) -> list[dict]:
    """The rows of table 1: per algorithm, the runs' success percentages, their mean and std, and the paper's.

    Parameters
    ----------
    successes : mapping
        Algorithm key -> one sequence of per-episode successes per run.
    labels : mapping
        Algorithm key -> label shown in the table.
    paper : mapping
        Algorithm key -> the paper's (mean, std), percent.
    greedy : mapping, optional
        Algorithm key -> per run, the successes of its final greedy policy on the fixed
        evaluation starts.
    last : int
        The learning episodes at the end of each run whose success is ``last_runs`` (figure 15's 100).

    Returns
    -------
    list of dict
        In the order of ``successes``: ``algorithm`` (label), ``key``, ``runs`` (percent per
        run), ``mean``, ``std`` (None for one run), ``paper_mean``, ``paper_std``,
        ``difference`` (ours - paper, points), ``last_runs`` and ``last_median`` (the last
        ``last`` episodes, percent); with ``greedy`` also ``greedy_runs`` and ``greedy_median``
        (percent).
    """
    rows = []
    for key, per_run in successes.items():
        per_run = [list(r) for r in per_run]
        st = success_across_runs(per_run)
        pm, ps = paper[key]
        tail = [success_percent(r[-last:]) for r in per_run]
        row = {"algorithm": labels[key], "key": key, "runs": list(st.runs), "mean": st.mean, "std": st.std,
               "paper_mean": pm, "paper_std": ps, "difference": st.mean - pm, "last_runs": tail,
               "last_median": float(np.median(tail))}
        if greedy is not None:
            g = [success_percent(r) for r in greedy[key]]
            row |= {"greedy_runs": g, "greedy_median": float(np.median(g))}
        rows.append(row)
    return rows


def conveying_summary(metrics: Iterable[Mapping]) -> dict:
    """Summary of conveying runs (each a :func:`~co_sim.core.metrics.conveying_metrics` dict).

    Returns
    -------
    dict
        ``n`` runs, ``success`` (how many succeeded), and over the successful ones only the
        mean ``crossing_error`` (mm) and mean ``duration`` (s); both None without a success.
    """
    ms = list(metrics)
    ok = [m for m in ms if m["success"]]
    return {"n": len(ms), "success": len(ok),
            "crossing_error": mean_or_none(m["crossing_error"] for m in ok),
            "duration": mean_or_none(m["duration"] for m in ok)}


def per_speed_outcome(runs: Mapping[tuple, Mapping], speeds: Iterable[float], n_seeds: int) -> list[dict]:
    """Figure 12's outcome per initial x-speed.

    Parameters
    ----------
    runs : mapping
        ``(vx0, seed index) -> conveying metrics``.
    speeds : iterable of float
        The x-speeds (mm/s), in the order of the report.
    n_seeds : int
        Seeds per speed; every ``(vx0, s)`` for s < n_seeds must be in ``runs``.

    Returns
    -------
    list of dict
        Per speed: ``vx0``, ``n`` runs, ``conveyed`` (successes), ``difference``
        (conveyed - n: the runs short of the paper's "all conveyed") and ``outcomes``:
        per seed the crossing x (mm) or, for a run that did not cross the north border,
        its exit (``"time limit"``, ``"other border"``).
    """
    out = []
    for v in speeds:
        try:
            ms = [runs[(v, s)] for s in range(n_seeds)]
        except KeyError as exc:
            raise InputError(f"per_speed_outcome: no run for (vx0, seed) = {exc.args[0]}") from None
        ok = sum(bool(m["success"]) for m in ms)
        out.append({"vx0": v, "n": len(ms), "conveyed": ok, "difference": ok - len(ms),
                    "outcomes": [m["crossing_x"] if m["crossing_x"] is not None else m["exit"] for m in ms]})
    return out


def stabilization_vs_paper(m: Mapping, paper_settling: float, paper_range: float) -> dict:
    """Differences of one stabilization run's metrics to the paper's figure 11.

    Returns
    -------
    dict
        ``settling_difference``: ``settling_time_rho`` - ``paper_settling`` (s), None when the
        run never settles within the reward's margin; ``range_difference``:
        ``oscillation_range`` - ``paper_range`` (mm), None when the part left the strip (its
        range is then not an oscillation).
    """
    t = m["settling_time_rho"]
    return {"settling_difference": t - paper_settling if math.isfinite(t) else None,
            "range_difference": None if m["left_area"] else m["oscillation_range"] - paper_range}


def learning_curve(runs: Sequence[Sequence[bool]], window: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """Success during learning: mean over runs per episode, then a moving mean over ``window`` episodes.

    Returns
    -------
    episode : ndarray of int
        The last episode (1-based) of each window: ``window`` .. n (the window shrinks to n
        when there are fewer episodes).
    percent : ndarray of float
        Success percentage of the window, runs pooled.
    """
    if window < 1:
        raise InputError(f"learning_curve: window {window}: expected a positive number of episodes")
    lengths = {len(r) for r in runs}
    if len(lengths) > 1:
        raise InputError(f"learning_curve: runs of different lengths {sorted(lengths)}")
    if not runs or not lengths.pop():
        return np.arange(0), np.zeros(0)
    s = np.mean(np.array(runs, dtype=float), axis=0)
    w = min(window, len(s))
    smooth = np.convolve(s, np.ones(w) / w, mode="valid")
    return np.arange(w, len(s) + 1), 100 * smooth


def sweep_key_means(rows: Sequence[Mapping], key: str, metric: str = "success_pct") -> tuple[list, list]:
    """A sweep's plot of one key: its values (sorted) and the mean of ``metric`` over the other settings.

    Failed runs (NaN or None) are left out of the mean; a value whose runs all failed gets None.
    Runs without the key (another ``[[grid]]``'s: ``beta`` of a SOaN run) are left out.
    """
    rows = [r for r in rows if r.get(key) is not None]
    values = sorted({r[key] for r in rows}, key=lambda v: (str(type(v)), v))
    means = []
    for v in values:
        got = [float(r[metric]) for r in rows if r[key] == v and r[metric] is not None and not math.isnan(r[metric])]
        means.append(float(np.mean(got)) if got else None)
    return values, means
