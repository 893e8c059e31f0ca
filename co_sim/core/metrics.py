"""Per-run metrics of the tasks (the figures of merit of the paper's figures 6, 8, 11, 12)."""

from __future__ import annotations

import math

import numpy as np

from .master import Episode

__all__ = ["stabilization_metrics", "conveying_metrics"]


def _settle_time(t: np.ndarray, y: np.ndarray, y_g: float, band: float, t_from: float, t_to: float) -> float:
    """Time from ``t_from`` after which |y - y_g| <= band holds until ``t_to`` (inf if never)."""
    sel = (t >= t_from - 1e-9) & (t < t_to - 1e-9)
    ts, ys = t[sel], y[sel]
    if len(ts) == 0:
        return math.inf
    outside = np.flatnonzero(np.abs(ys - y_g) > band)
    if len(outside) == 0:
        return 0.0
    last = outside[-1]
    if last == len(ts) - 1:
        return math.inf  # still outside at the end of the window
    return float(ts[last + 1] - t_from)


def stabilization_metrics(ep: Episode, y_g: float = 9.5, band: float = 0.1,
                          perturbation_times=(), window: float = 1.0, rho: float = 0.5) -> dict:
    """Metrics of a stabilization run.

    Returns
    -------
    dict
        ``settling_time`` (s): from the start until y enters and stays within ``band`` of
        ``y_g`` (up to the first perturbation after the start, or the end);
        ``recovery_times`` (s): the same after each later perturbation;
        ``oscillation_range`` (mm): peak-to-peak of y over the last ``window`` seconds;
        ``steady_error`` (mm): ``|mean y - y_g|`` over that window;
        ``final_y`` (mm); ``left_area`` (bool); ``other_equilibrium`` (bool): over the
        last window the part swings around another point, the target outside its swing
        (steady error larger than half the range and than the band).
        ``settling_time_rho``, ``recovery_times_rho`` (s): the same with the reward's
        margin ``rho`` (0.5 mm, eq. 12) instead of ``band``.
        Times are ``inf`` when the run never settles.
    """
    t, y = ep.t, ep.state[:, 1]
    later = sorted(p for p in perturbation_times if p > 1e-9)
    edges = [0.0, *later, math.inf]  # the last window holds the last sample (t[-1] + 1e-9 - 1e-9 may be t[-1])
    windows = [_settle_time(t, y, y_g, band, a, b) for a, b in zip(edges[:-1], edges[1:])]
    windows_rho = [_settle_time(t, y, y_g, rho, a, b) for a, b in zip(edges[:-1], edges[1:])]
    tail = y[t >= t[-1] - window - 1e-9]
    rng = float(tail.max() - tail.min())
    err = float(abs(tail.mean() - y_g))
    return {
        "settling_time": windows[0],
        "recovery_times": windows[1:],
        "settling_time_rho": windows_rho[0],
        "recovery_times_rho": windows_rho[1:],
        "oscillation_range": rng,
        "steady_error": err,
        "final_y": float(y[-1]),
        "left_area": bool(ep.terminated),
        "other_equilibrium": bool(not ep.terminated and err > max(rng / 2, band)),
        "duration": ep.duration,
    }


def conveying_metrics(ep: Episode, x_target: float = 7.5) -> dict:
    """Metrics of a conveying run: success, crossing point and its error (mm), duration (s)."""
    x_cross = ep.crossing_x
    return {
        "success": bool(ep.success),
        "crossing_x": x_cross,
        "crossing_error": None if x_cross is None else float(abs(x_cross - x_target)),
        "exit": "north" if x_cross is not None else ("time limit" if ep.truncated else "other border"),
        "duration": ep.duration,
        "final_x": float(ep.state[-1, 0]),
        "final_y": float(ep.state[-1, 1]),
    }
