"""The paper's claims and the criterion each is checked against, per training seed (``airjet readings``).

:data:`CLAIMS` says each criterion in one line and :data:`JOB_OF_CLAIM` which job of the study measures it;
:func:`fig6_criteria`, :func:`fig11_criteria` and :func:`table1_criteria` judge one seed's numbers,
:func:`seed_claims` all of a seed's claims, :func:`claims_table` the seeds passing per row.  Pure: numbers in,
verdicts out (:mod:`co_sim.studies.study` runs the experiments).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CLAIMS", "JOB_OF_CLAIM", "claims_table", "fig6_criteria", "fig11_criteria", "seed_claims",
           "table1_criteria"]


#: the jobs behind each claim
JOB_OF_CLAIM = {"figure 6": "classical", "figure 8": "classical", "figure 11": "fig11", "figure 12": "fig12",
                "table 1": "table1", "figure 15": "table1", "table 1, greedy": "table1", "dynamic VF": "classical"}
#: claim -> one line of its criterion (for the tables)
CLAIMS = {
    "figure 6": "static field: oscillatory (range > 0.5 mm), two phases, holds at another position after a push",
    "figure 8": "static field: fails some of the five speeds",
    "figure 11": "Q-learning: +/- 0.1 mm within 0.5 s, range <= 0.15 mm, pushes recovered within 0.5 s",
    "figure 12": "Q(lambda) + bias: all five speeds conveyed",
    "table 1": "SOaN >= 81 % mean, <= 6 % std, ahead of Q and hysteretic",
    "figure 15": "SOaN: >= 90 of the last 100 learning episodes successful",
    "table 1, greedy": "(target) SOaN's final greedy policies: median >= 98 % of 100 fixed starts, ahead of both "
                       "others",
    "dynamic VF": "(target) all five speeds conveyed, settling <= 0.4 s",
}


def _window(t, y, a, b):
    sel = (t >= a - 1e-9) & (t < b - 1e-9)
    return y[sel]


def fig6_criteria(t: np.ndarray, y: np.ndarray, y_g: float = 9.5, phases=(0.0, 5.0, 10.0, 15.0)) -> dict:
    """Figure 6's three observations on a static-field run (t in s, y in mm): see the module's table."""
    last = _window(t, y, phases[-1] - 1.0, phases[-1] + 1e-6)
    rng = float(np.ptp(last)) if len(last) else math.nan
    two, other = False, False
    swings = []
    for a, b in zip(phases[:-1], phases[1:]):
        early, late, tail = _window(t, y, a, a + 2.0), _window(t, y, b - 2.0, b), _window(t, y, b - 1.0, b)
        if len(early) and len(late):
            e, l_ = float(np.ptp(early)), float(np.ptp(late))
            swings.append((e, l_))
            two = two or (e >= 2.0 * l_ and l_ > 0.2)
        if a > 0 and len(tail):
            other = other or abs(float(tail.mean()) - y_g) > max(float(np.ptp(tail)) / 2.0, 0.1)
    return {"range_last_s": rng, "oscillatory": bool(rng > 0.5), "two_phases": bool(two),
            "other_position": bool(other), "swings": swings,
            "pass": bool(rng > 0.5 and two and other)}


def fig11_criteria(m: dict, settle: float = 0.5, max_range: float = 0.15, recover: float = 0.5) -> dict:
    """Figure 11's criteria on :func:`co_sim.core.metrics.stabilization_metrics`' numbers."""
    rec = list(m["recovery_times"])
    ok = (not m["left_area"] and m["settling_time"] <= settle and m["oscillation_range"] <= max_range
          and all(r <= recover for r in rec))
    return {"settling_time": m["settling_time"], "settling_time_rho": m["settling_time_rho"],
            "recovery_max": max(rec) if rec else 0.0, "recovery_max_rho": max(m["recovery_times_rho"] or [0.0]),
            "oscillation_range": m["oscillation_range"], "offset": m["steady_error"],
            "left_area": bool(m["left_area"]), "pass": bool(ok)}


def table1_criteria(success: dict, last: int = 100, greedy: dict | None = None) -> dict:
    """Table 1's and figure 15's criteria from each algorithm's per-run episode successes.

    ``greedy``: each algorithm's per-run successes of its final greedy policy on the fixed
    evaluation starts (:func:`co_sim.studies.table1.evaluation_keys`); then also ``greedy_median``
    (median over the runs, %), ``last100_median`` (the runs' last ``last`` learning episodes, %)
    and ``greedy_pass``: SOaN's median >= 98 % and ahead of both others."""
    pct = {a: [100.0 * float(np.mean(s)) for s in runs] for a, runs in success.items()}
    mean = {a: float(np.mean(v)) for a, v in pct.items()}
    std = {a: float(np.std(v, ddof=1)) if len(v) > 1 else math.nan for a, v in pct.items()}
    soan = mean["soan"]
    ok = soan >= 81.0 and (std["soan"] <= 6.0) and soan > mean["q"] and soan > mean["hysteretic"]
    run0 = success["soan"][0]
    tail = run0[-min(last, len(run0)):]
    tail_pct = 100.0 * float(np.mean(tail))
    out = {"mean": mean, "std": std, "table1_pass": bool(ok), "fig15_last_pct": tail_pct,
           "fig15_pass": bool(tail_pct >= 90.0),
           "last100_median": {a: float(np.median([100.0 * float(np.mean(s[-min(last, len(s)):])) for s in runs]))
                              for a, runs in success.items()}}
    if greedy:
        med = {a: float(np.median([100.0 * float(np.mean(s)) for s in runs])) for a, runs in greedy.items()}
        out["greedy_median"] = med
        out["greedy_pass"] = bool(med["soan"] >= 98.0 and med["soan"] > med["q"] and med["soan"] > med["hysteretic"])
    return out


def seed_claims(numbers: dict) -> dict:
    """claim -> pass (bool) of one seed from its numbers (the jobs' results joined); a claim whose job did
    not run (``--claims``) is absent."""
    checks = {"figure 6": lambda n: n["fig6"]["pass"],
              "figure 8": lambda n: n["fig8_conveyed"] < 5,
              "figure 11": lambda n: n["fig11"]["pass"],
              "figure 12": lambda n: n["fig12_conveyed"] == 5,
              "table 1": lambda n: n["table1"]["table1_pass"],
              "figure 15": lambda n: n["table1"]["fig15_pass"],
              "table 1, greedy": lambda n: n["table1"]["greedy_pass"],
              "dynamic VF": lambda n: n["dvf_conveyed"] == 5 and n["dvf_settling"] <= 0.4}
    out = {}
    for claim, check in checks.items():
        try:
            out[claim] = bool(check(numbers))
        except KeyError:
            pass
    return out


def claims_table(rows: list, per_row: dict, claims=tuple(CLAIMS)) -> list[dict]:
    """One line per claim of ``claims``: for each row (a :class:`~co_sim.studies.study.StudyRow`) label, (seeds
    passing, seeds)."""
    out = []
    for claim in claims:
        line = {"claim": claim}
        for r in rows:
            passes = [seed_claims(n)[claim] for n in per_row[r.label].values()]
            line[r.label] = (sum(passes), len(passes))
        out.append(line)
    return out
