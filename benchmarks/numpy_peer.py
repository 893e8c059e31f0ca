"""The peer a researcher would write instead: eqs. (1)-(7) in numpy, scipy's solve_ivp (RK45) per period.

Kept out of the product: it exists to be measured against (``bench_all.py``) and checked
against the FMU on one trajectory.  Same readings as fmu_build/MODEL.md, failures off.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

RHO, CX, L, R, N = 1.3, 1.11, 0.25e-3, 1e-3, 21
V_JET, C_JET, V_COUNTER, C_COUNTER, REACH, OPENING = 5.5, 3.38e-6, 1.0, 0.08e-6, 5e-3, 1e-3
M, J, K_ETA = 6.6e-6, 5e-11, 2.75e-3 * 1.81e-5


class NumpyPlant:
    """The surface plant in numpy: state (x, y, theta, vx, vy, omega), SI."""

    def __init__(self, nozzle_xy_mm: np.ndarray, nozzle_axis: np.ndarray, rtol=1e-3, atol=1e-6):
        self.c = nozzle_xy_mm * 1e-3
        self.e = np.where(nozzle_axis[:, None] == 0, [1.0, 0.0], [0.0, 1.0])
        self.t_dir = np.c_[-self.e[:, 1], self.e[:, 0]]
        k = np.arange(N)
        self.ang_v, self.ang_n = 2 * np.pi * k / N, np.pi * (2 * k + 1) / N
        self.rtol, self.atol = rtol, atol

    def thrust(self, s, valves):
        gx, gy, th, vx, vy = s[:5]
        V = np.c_[gx + R * np.cos(th + self.ang_v), gy + R * np.sin(th + self.ang_v)]
        O = np.c_[np.cos(th + self.ang_n), np.sin(th + self.ang_n)]  # noqa: E741 (the paper's O_i)
        B = np.roll(V, -1, axis=0)
        on = valves != 0
        if not on.any():
            return np.zeros(3)
        c, e, t = self.c[on], self.e[on], self.t_dir[on]
        j = e * valves[on][:, None]
        under = np.all(((c[:, None, :] - V[None]) * O[None]).sum(-1) <= 0, axis=1)
        ta = ((V[None] - c[:, None]) * t[:, None]).sum(-1)
        tb = ((B[None] - c[:, None]) * t[:, None]).sum(-1)
        lo = np.maximum(np.minimum(ta, tb), -OPENING / 2)
        hi = np.minimum(np.maximum(ta, tb), OPENING / 2)
        span = tb - ta
        f = (0.5 * (lo + hi) - ta) / np.where(span == 0, 1.0, span)  # span 0: a face along the jet, never wet
        P = V[None] + f[..., None] * (B - V)[None]
        d = ((P - c[:, None]) * j[:, None]).sum(-1)
        oj = (O[None] * j[:, None]).sum(-1)
        main = (d >= 0) & (oj < 0)
        counter = (d < 0) & (oj > 0)
        vair = np.where(main, V_JET * np.exp(-d * d / C_JET),
                        np.where(counter, -V_COUNTER * np.exp(-d * d / C_COUNTER), 0))
        u = -O
        v = ((vair[..., None] * j[:, None] - np.array([vx, vy])) * u[None]).sum(-1)
        ok = (hi > lo) & (np.abs(d) <= REACH) & (main | counter) & (v > 0) & ~under[:, None] & (oj != 0)
        mag = np.where(ok, 0.5 * RHO * CX * (hi - lo) * L * v * v, 0.0)
        F = (mag[..., None] * u[None]).sum(axis=(0, 1))
        Mz = np.where(ok, (P[..., 0] - gx) * mag * u[None, :, 1] - (P[..., 1] - gy) * mag * u[None, :, 0], 0.0).sum()
        return np.array([F[0], F[1], Mz])

    def rhs(self, _t, s, valves):
        f = self.thrust(s, valves)
        return [s[3], s[4], s[5], (f[0] - K_ETA * s[3]) / M, (f[1] - K_ETA * s[4]) / M, f[2] / J]

    def step(self, s, valves, h=0.01):
        r = solve_ivp(self.rhs, (0.0, h), s, method="RK45", rtol=self.rtol, atol=self.atol, args=(valves,))
        return r.y[:, -1]
