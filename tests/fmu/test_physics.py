"""Hand-computed values of the plant's physics (eqs. 1-7), through the FMU."""

from __future__ import annotations

import math

import numpy as np
import pytest

from co_sim import Plant

RHO, CX, L, R, N = 1.3, 1.11, 0.25e-3, 1e-3, 21
V_JET, C_JET, V_COUNTER, C_COUNTER = 5.5, 3.38e-6, 1.0, 0.08e-6
M, J, K_ETA = 6.6e-6, 5e-11, 2.75e-3 * 1.81e-5
LOCK_ALL = {"lock_x": True, "lock_y": True, "lock_theta": True, "failure_probability": 0.0}


def thrust(plant: Plant, valves: dict[int, int]) -> np.ndarray:
    """F_Tx, F_Ty, M_T at the current state with the given valves (0-based nozzle -> command)."""
    cmd = np.zeros(plant.layout.n_nozzles, dtype=int)
    for i, a in valves.items():
        cmd[i] = a
    plant.call("setInteger", [plant.vr(f"valve[{i + 1}]") for i in range(len(cmd))], cmd.tolist())
    return np.array(plant.call("getReal", [plant.vr(n) for n in ("F_Tx", "F_Ty", "M_T")]))


@pytest.fixture(scope="module")
def surface():
    with Plant("surface", LOCK_ALL) as plant:
        yield plant


def nozzle_at(plant: Plant, x_mm: float, y_mm: float) -> int:
    (i,) = np.flatnonzero(np.all(np.isclose(plant.layout.nozzle_xy, (x_mm, y_mm)), axis=1))
    return int(i)


def test_single_jet_on_a_face_square_to_it_matches_eq1(surface):
    """One open x-nozzle, a 0.2 mm opening that wets only the face square to the jet."""
    i = nozzle_at(surface, 6.75, 6.75)
    assert surface.layout.nozzle_axis[i] == 0
    D = 2.5e-3  # centre of the object ahead of the nozzle
    surface.reset(x0=6.75e-3 + D, y0=6.75e-3, theta0=0.0, nozzle_opening=0.2e-3)
    # theta = 0: face 10 of the 21-gon has its outward normal at pi, at x = G - R cos(pi/21)
    d = D - R * math.cos(math.pi / N)
    s = 0.2e-3 * L
    v = V_JET * math.exp(-d * d / C_JET)
    f = 0.5 * RHO * CX * s * v * v
    got = thrust(surface, {i: +1})
    assert got[0] == pytest.approx(f, rel=1e-9)
    assert abs(got[1]) <= 1e-9 * f and abs(got[2]) <= 1e-9 * f * R
    # blowing the other way only the counter-jet reaches it, 1.5 mm away: exp(-d^2/0.08 mm2) ~ 4e-13
    back = thrust(surface, {i: -1})
    assert 0 < back[0] < 1e-20 * f


def test_counter_jet_pushes_an_object_behind_the_nozzle_away(surface):
    i = nozzle_at(surface, 6.75, 6.75)
    gap = 0.15e-3  # face 0 is 0.15 mm behind the nozzle centre
    gx = 6.75e-3 - gap - R * math.cos(math.pi / N)
    surface.reset(x0=gx, y0=6.75e-3, theta0=-math.pi / N, nozzle_opening=0.2e-3)
    v = V_COUNTER * math.exp(-gap * gap / C_COUNTER)
    f = 0.5 * RHO * CX * 0.2e-3 * L * v * v
    got = thrust(surface, {i: +1})  # blows east; the object sits west of the nozzle
    assert got[0] == pytest.approx(-f, rel=1e-9)
    assert got[0] < 0


def test_full_opening_thrust_is_symmetric_and_torque_free(surface):
    i = nozzle_at(surface, 6.75, 6.75)
    surface.reset(x0=6.75e-3 + 2e-3, y0=6.75e-3, theta0=0.0)
    east = thrust(surface, {i: +1})
    surface.reset(x0=6.75e-3 - 2e-3, y0=6.75e-3, theta0=math.pi)
    west = thrust(surface, {i: -1})
    assert east[0] > 0 and west[0] == pytest.approx(-east[0], rel=1e-12)
    assert abs(east[1]) < 1e-12 * east[0] and abs(east[2]) < 1e-12 * east[0] * R


def test_nozzle_under_the_object_gives_nothing(surface):
    i = nozzle_at(surface, 6.75, 6.75)
    for dx in (0.0, 0.5e-3, 0.9e-3):  # the nozzle centre lies inside the polygon
        surface.reset(x0=6.75e-3 + dx, y0=6.75e-3)
        assert np.all(thrust(surface, {i: +1}) == 0.0)
    surface.reset(x0=6.75e-3 + 1.05e-3, y0=6.75e-3)  # just uncovered: the jet pushes hard
    assert thrust(surface, {i: +1})[0] > 1e-6


def test_closed_valves_decay_exponentially_in_a_straight_line_with_constant_spin():
    vx0, vy0, w0 = 20e-3, -10e-3, 3.0
    tau = M / K_ETA
    with Plant("surface", {"failure_probability": 0.0}) as plant:
        plant.reset(x0=7.5e-3, y0=7.5e-3, vx0=vx0, vy0=vy0, omega0=w0, theta0=0.2)
        closed = np.zeros(plant.layout.n_nozzles, dtype=np.int32)
        rows = []
        for _ in range(200):
            plant.step(closed)
            rows.append((plant.time, *plant.outputs[:6]))
    t, x, y, th, vx, vy, w = np.array(rows).T
    decay = np.exp(-t / tau)
    assert vx == pytest.approx(vx0 * decay, rel=1e-6)
    assert vy == pytest.approx(vy0 * decay, rel=1e-6)
    assert x == pytest.approx(7.5e-3 + vx0 * tau * (1 - decay), rel=1e-7)
    assert (y - 7.5e-3) / (x - 7.5e-3) == pytest.approx(vy0 / vx0, rel=1e-9)  # straight line
    assert np.all(w == w0)
    # the switch-located clock resolves 2^-36 s (fmu_build/MODEL.md): the state is theta0 + omega t_tick at the
    # tick of t, t_tick = round(t 2^36) / 2^36, at most 7.3 ps from t (2.2e-11 rad at 3 rad/s)
    t_tick = np.rint(t * 2.0**36) / 2.0**36
    assert np.abs(t_tick - t).max() <= 2.0**-37 and np.abs(t_tick - t).max() > 0
    assert th == pytest.approx(0.2 + w0 * t_tick, rel=1e-12)


# --- an independent implementation of eqs. (1)-(5) with the readings of MODEL.md ---

def reference_thrust(layout, valves, state, opening=1e-3, reach=5e-3):
    gx, gy, th, vx, vy = state[:5]
    k = np.arange(N)
    verts = np.c_[gx + R * np.cos(th + 2 * np.pi * k / N), gy + R * np.sin(th + 2 * np.pi * k / N)]
    normals = np.c_[np.cos(th + np.pi * (2 * k + 1) / N), np.sin(th + np.pi * (2 * k + 1) / N)]
    F = np.zeros(2)
    Mz = 0.0
    for (cx, cy), axis, a in zip(layout.nozzle_xy * 1e-3, layout.nozzle_axis, valves):
        if a == 0:
            continue
        e = np.array([1.0, 0.0]) if axis == 0 else np.array([0.0, 1.0])
        jdir, t = a * e, np.array([-e[1], e[0]])
        c = np.array([cx, cy])
        if all(np.dot(c - verts[n], normals[n]) <= 0 for n in range(N)):
            continue  # nozzle under the object
        for n in range(N):
            A, B = verts[n], verts[(n + 1) % N]
            o = normals[n]
            ta, tb = np.dot(A - c, t), np.dot(B - c, t)
            lo, hi = max(min(ta, tb), -opening / 2), min(max(ta, tb), opening / 2)
            if hi <= lo:
                continue
            P = A + (0.5 * (lo + hi) - ta) / (tb - ta) * (B - A)
            d = np.dot(P - c, jdir)
            if abs(d) > reach:
                continue
            if d >= 0 and np.dot(o, jdir) < 0:
                vair = V_JET * math.exp(-d * d / C_JET) * jdir
            elif d < 0 and np.dot(o, jdir) > 0:
                vair = -V_COUNTER * math.exp(-d * d / C_COUNTER) * jdir
            else:
                continue
            u = -o
            v = np.dot(vair - np.array([vx, vy]), u)
            if v <= 0:
                continue
            f = 0.5 * RHO * CX * (hi - lo) * L * v * v * u
            F += f
            Mz += (P[0] - gx) * f[1] - (P[1] - gy) * f[0]
    return np.array([F[0], F[1], Mz])


def test_thrust_equals_an_independent_implementation_on_random_states(surface):
    rng = np.random.default_rng(12)
    checked = 0
    for _ in range(40):
        state = np.r_[rng.uniform(2e-3, 13e-3, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-0.05, 0.05, 2)]
        valves = rng.integers(-1, 2, surface.layout.n_nozzles)
        surface.reset(x0=state[0], y0=state[1], theta0=state[2], vx0=state[3], vy0=state[4])
        # the locks zero the velocities: set them free for this check
        got = thrust(surface, dict(enumerate(valves)))
        want = reference_thrust(surface.layout, valves, np.r_[state[:3], 0.0, 0.0])
        scale = max(np.abs(want[:2]).max(), 1e-12)
        assert got[:2] == pytest.approx(want[:2], rel=1e-9, abs=1e-12 * scale)
        assert got[2] == pytest.approx(want[2], rel=1e-9, abs=1e-12 * scale * R)
        checked += np.any(want != 0)
    assert checked >= 30  # most random states do get thrust


def test_thrust_with_object_speed_matches_reference():
    """Eq. (2): the object's own speed lowers the relative air speed."""
    rng = np.random.default_rng(5)
    with Plant("surface", {"failure_probability": 0.0}) as plant:
        for _ in range(20):
            state = np.r_[rng.uniform(2e-3, 13e-3, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.3, 2)]
            valves = rng.integers(-1, 2, plant.layout.n_nozzles)
            plant.reset(x0=state[0], y0=state[1], theta0=state[2], vx0=state[3], vy0=state[4])
            got = thrust(plant, dict(enumerate(valves)))
            want = reference_thrust(plant.layout, valves, state)
            scale = max(np.abs(want[:2]).max(), 1e-12)
            assert got[:2] == pytest.approx(want[:2], rel=1e-9, abs=1e-12 * scale)
