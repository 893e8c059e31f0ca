"""Closed-loop dynamic vector field: state feedback designed with python-control, realized by the jets.

The paper's conclusion proposes a closed-loop *dynamic* vector field; this module builds
one.  Each period it turns the measured position and velocity into a desired force with
a discrete LQR state feedback, then chooses every nozzle's direction so that the sum of
the jets' thrusts comes closest to that force.  The thrust each nozzle can give comes
from a :class:`ThrustMap` identified on the plant (counter-jets and nozzles under the
object included), so the controller needs no model beyond that map, the object's mass
and the viscous coefficient.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .controller import CLOSED_ACTION, N_ACTIONS, OBS_VX, OBS_VY, OBS_X, OBS_Y, VALVE_COMMANDS, VALVE_DTYPE, Controller
from .errors import FileFormatError, InputError
from .layout import AXIS_X, Layout

__all__ = ["PartModel", "ThrustMap", "AxisLaw", "design_axis_gain", "DynamicVectorField", "stabilization_dvf",
           "conveying_dvf"]

#: the action of valve +1 and of valve -1 in the shared coding (:data:`~airjet_ctrl.controller.VALVE_COMMANDS`)
_OPEN_PLUS, _OPEN_MINUS = (int(np.flatnonzero(VALVE_COMMANDS == c)[0]) for c in (1, -1))
#: the allocation's preference on equal force errors: closed, then +1, then -1
_PREFERENCE = np.array([CLOSED_ACTION, _OPEN_PLUS, _OPEN_MINUS])


@dataclass(frozen=True)
class PartModel:
    """The constants of eq. (7) a model-based design needs, as the plant has them in force.

    Attributes
    ----------
    m : float
        Object mass, kg.
    c : float
        Viscous coefficient K eta of eq. (6), kg/s.
    T : float
        Sample period, s.

    Examples
    --------
    >>> model = PartModel.from_parameters({"m": 6.6e-6, "K": 2.75e-3, "eta": 1.81e-5}, T=0.01)
    >>> f"{model.c:.4e} kg/s, damping time m/c = {model.m / model.c:.0f} s"
    '4.9775e-08 kg/s, damping time m/c = 133 s'
    """

    m: float
    c: float
    T: float

    def __post_init__(self) -> None:
        for name in ("m", "c", "T"):
            value = getattr(self, name)
            if not (np.isfinite(value) and (value > 0 or (name == "c" and value == 0))):
                raise InputError(f"PartModel.{name} = {value!r}: expected a finite positive number (SI)")

    @classmethod
    def from_parameters(cls, parameters, T: float) -> "PartModel":
        """From the plant's parameters ``m`` (kg), ``K`` (m) and ``eta`` (kg/(m s)) and the period T (s)."""
        try:
            return cls(float(parameters["m"]), float(parameters["K"]) * float(parameters["eta"]), float(T))
        except KeyError as exc:
            raise InputError(f"PartModel.from_parameters: missing plant parameter {exc.args[0]!r} "
                             "(expected m, K and eta)") from None


#: the largest thrust a thrust map may hold, N: six orders above the jets' (the surface's at its start: at most
#: 1.4e-6 N on the part over 50 random valve patterns)
MAX_THRUST_N = 1.0
#: the largest offset of a thrust map, mm (a layout's coordinates are bounded alike: airjet_ctrl.layout)
MAX_OFFSET_MM = 1000.0


@dataclass(frozen=True, eq=False)
class ThrustMap:
    """Thrust of one open nozzle on the object, by the object's offset from the nozzle.

    Attributes
    ----------
    along : ndarray, shape (A,)
        Offsets of the object's centre along the nozzle's jet axis, mm (ascending).
    lateral : ndarray, shape (L,)
        Offsets across the axis (towards t = (-e_y, e_x)), mm (ascending).
    force : ndarray, shape (2, A, L, 2)
        ``force[k, a, l]``: thrust (along, across) in N with valve +1 (k = 0) or -1
        (k = 1), the object at rest at offset ``(along[a], lateral[l])``.
    """

    along: np.ndarray
    lateral: np.ndarray
    force: np.ndarray

    def __post_init__(self) -> None:
        a, lat = len(self.along), len(self.lateral)
        if self.force.shape != (2, a, lat, 2):
            raise InputError(f"force: expected shape (2, {a}, {lat}, 2), got {self.force.shape}")

    def lookup(self, along: np.ndarray, lateral: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of the map; zero outside it.

        Parameters
        ----------
        along, lateral : ndarray, shape (n,)
            Offsets of the object from n nozzles, mm.

        Returns
        -------
        ndarray, shape (2, n, 2)
            Thrust (along, across), N, for valve +1 and -1.
        """
        ga, gl = self.along, self.lateral
        fa = (along - ga[0]) / (ga[1] - ga[0])
        fl = (lateral - gl[0]) / (gl[1] - gl[0])
        inside = (fa >= 0) & (fa <= len(ga) - 1) & (fl >= 0) & (fl <= len(gl) - 1)
        ia = np.clip(np.floor(fa).astype(int), 0, len(ga) - 2)
        il = np.clip(np.floor(fl).astype(int), 0, len(gl) - 2)
        wa = np.clip(fa - ia, 0, 1)[None, :, None]
        wl = np.clip(fl - il, 0, 1)[None, :, None]
        f = self.force
        out = ((1 - wa) * (1 - wl) * f[:, ia, il] + wa * (1 - wl) * f[:, ia + 1, il]
               + (1 - wa) * wl * f[:, ia, il + 1] + wa * wl * f[:, ia + 1, il + 1])
        return np.where(inside[None, :, None], out, 0.0)

    def save(self, path) -> None:
        """Write the map as ``.npz`` (no pickle)."""
        np.savez(path, along=self.along, lateral=self.lateral, force=self.force)

    @classmethod
    def load(cls, path) -> ThrustMap:
        """Read a map written by :meth:`save`, checked whole (:meth:`why_refused` says why one is refused).

        Raises
        ------
        FileFormatError
            Not an ``.npz`` of ``along``, ``lateral`` and ``force``; tables of other sizes than a map's, offsets not
            ascending, or values not finite.
        """
        from .policy_files import table_headers

        if not Path(path).is_file():
            raise FileFormatError(f"{path}: no such file; expected a thrust map (.npz of ThrustMap.save)")
        shapes = {k: v[0] for k, v in table_headers(path, FileFormatError, "thrust map").items()}  # nothing read yet
        missing = sorted({"along", "lateral", "force"} - set(shapes))
        if missing:
            raise FileFormatError(f"{path}: no table {', '.join(missing)}; expected a thrust map of ThrustMap.save")
        na, nl = (shapes[k][0] if len(shapes[k]) == 1 else 0 for k in ("along", "lateral"))
        if min(na, nl) < 2 or shapes["force"] != (2, na, nl, 2):
            raise FileFormatError(f"{path}: tables of shapes {', '.join(f'{k} {v}' for k, v in shapes.items())}; "
                                  "expected along (A,), lateral (L,) with A, L >= 2, and force (2, A, L, 2)")
        with np.load(path, allow_pickle=False) as z:
            along, lateral, force = (np.asarray(z[k], dtype=float) for k in ("along", "lateral", "force"))
        if not all(np.isfinite(t).all() for t in (along, lateral, force)):
            raise FileFormatError(f"{path}: a table holds nan or inf; expected finite offsets (mm) and thrusts (N)")
        if (np.diff(along) <= 0).any() or (np.diff(lateral) <= 0).any():
            raise FileFormatError(f"{path}: along and lateral must be strictly ascending offsets (mm)")
        if np.abs(force).max(initial=0.0) > MAX_THRUST_N:
            raise FileFormatError(f"{path}: a thrust of {np.abs(force).max():.6g} N; a nozzle's thrust is at most "
                                  f"{MAX_THRUST_N:g} N (the jets push the 6.6 mg part with micronewtons)")
        if max(np.abs(along).max(initial=0.0), np.abs(lateral).max(initial=0.0)) > MAX_OFFSET_MM:
            raise FileFormatError(f"{path}: an offset beyond +/- {MAX_OFFSET_MM:g} mm; a jet reaches millimetres")
        return cls(along, lateral, force)

    @classmethod
    def why_refused(cls, path) -> str | None:
        """Why :meth:`load` refuses the thrust map file ``path`` (its error's message), or None if it accepts it."""
        from .readers import refusal

        return refusal(cls.load, path)


@dataclass(frozen=True)
class AxisLaw:
    """Feedback law of one axis: desired force F* = -k_p (p - p_ref) - k_v (v - v_ref) (SI).

    ``k_p = 0`` makes it a pure speed regulator (the conveying task's northward axis).
    """

    k_p: float
    k_v: float
    p_ref: float = 0.0
    v_ref: float = 0.0

    def force(self, p: float, v: float) -> float:
        return -self.k_p * (p - self.p_ref) - self.k_v * (v - self.v_ref)


def design_axis_gain(m: float, c: float, T: float, q_position: float, q_velocity: float,
                     r_force: float) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQR gain of one translational axis of the object.

    The axis obeys eq. (7) with the viscous force of eq. (6),

    .. math::

        m \\ddot p = F - c \\dot p, \\qquad c = K \\eta,

    that is :math:`\\dot z = A z + B F` with :math:`z = (p, \\dot p)`,
    :math:`A = \\begin{pmatrix} 0 & 1 \\\\ 0 & -c/m \\end{pmatrix}`,
    :math:`B = \\begin{pmatrix} 0 \\\\ 1/m \\end{pmatrix}`.  The force is held over each
    sample period T (the valves are), so the model is discretized with a zero-order hold
    (:func:`control.c2d`) and the gain minimizes

    .. math::

        J = \\sum_k z_k^T Q z_k + R F_k^2, \\qquad
        Q = \\mathrm{diag}(q_p^{-2}, q_v^{-2}), \\quad R = r_F^{-2}

    (Bryson's rule: the weights are the inverse squares of the acceptable position error,
    speed error and force), by :func:`control.dlqr`.

    Parameters
    ----------
    m : float
        Mass, kg.
    c : float
        Viscous coefficient K eta, kg/s.
    T : float
        Sample period, s.
    q_position, q_velocity : float
        Acceptable position error (m) and speed error (m/s).
    r_force : float
        Acceptable force, N.

    Returns
    -------
    K : ndarray, shape (2,)
        Gains (k_p in N/m, k_v in N s/m) of F = -K z.
    poles : ndarray, shape (2,)
        Closed-loop poles in the z-plane.

    Examples
    --------
    >>> K, poles = design_axis_gain(6.6e-6, 4.98e-8, 0.01, 1e-4, 2e-2, 5e-6)
    >>> bool(np.all(np.abs(poles) < 1)) and bool(np.all(K > 0))
    True
    """
    import control  # python-control (and scipy.signal) load in 2 s: only when a gain is designed

    A = np.array([[0.0, 1.0], [0.0, -c / m]])
    B = np.array([[0.0], [1.0 / m]])
    sysd = control.c2d(control.ss(A, B, np.eye(2), np.zeros((2, 1))), T, method="zoh")
    Q = np.diag([q_position ** -2, q_velocity ** -2])
    R = np.array([[r_force ** -2]])
    K, _, poles = control.dlqr(sysd.A, sysd.B, Q, R)
    return np.asarray(K).ravel(), np.asarray(poles)


class DynamicVectorField(Controller):
    r"""Closed-loop dynamic vector field.

    Each period, from the measured state (mm, mm/s):

    1. desired force :math:`F^* = (F^*_x, F^*_y)` from one :class:`AxisLaw` per axis,
       plus the viscous force :math:`c v` it must overcome;
    2. for every controllable nozzle i, the thrusts :math:`f_i^+` and :math:`f_i^-` it
       would give with valve +1 or -1 at the object's current offset, from the
       :class:`ThrustMap` (zero for a nozzle under the object or out of reach, a push
       away from the nozzle for an object in its counter-jet);
    3. valves that bring the sum of the thrusts closest to :math:`F^*` in the weighted norm
       :math:`\|W (F^* - \sum_i f_i(a_i))\|`, :math:`a_i \in \{-1, 0, 1\}`: a greedy sweep
       over the nozzles in decreasing order of the thrust they can give (large thrusts
       placed first, the weak jets of far nozzles trim the remainder, so small forces are
       realized too), then up to ``sweeps - 1`` sweeps of single-nozzle improvements
       (coordinate descent, stopped when no command changes).

    Parameters
    ----------
    layout : Layout
        Nozzle positions (mm) and axes.
    thrust_map : ThrustMap
        Thrust of one nozzle by offset (identified on the plant).
    law_x, law_y : AxisLaw or None
        Feedback law of each axis; ``None`` leaves the axis unforced (F* = 0).
    c : float
        Viscous coefficient K eta of the plant, kg/s (:attr:`PartModel.c`).
    controllable : array_like of bool, shape (M,), optional
        Nozzles the controller may open (default all); the others stay closed.
    weight : tuple of float
        W = diag(weight): the relative importance of the x and y force errors.
    sweeps : int
        Allocation sweeps (1: greedy only).
    """

    def __init__(self, layout: Layout, thrust_map: ThrustMap, law_x: AxisLaw | None, law_y: AxisLaw | None,
                 *, c: float, controllable=None, weight=(1.0, 1.0), sweeps: int = 3) -> None:
        self.layout = layout
        self.thrust_map = thrust_map
        self.law_x, self.law_y = law_x, law_y
        self.c = c
        self.n_nozzles = layout.n_nozzles
        mask = np.ones(self.n_nozzles, bool) if controllable is None else np.asarray(controllable, bool)
        if mask.shape != (self.n_nozzles,):
            raise InputError(f"controllable: expected {self.n_nozzles} booleans, got shape {mask.shape}")
        self._idx = np.flatnonzero(mask)
        axis = layout.nozzle_axis[self._idx]
        self._e = np.where(axis[:, None] == AXIS_X, [1.0, 0.0], [0.0, 1.0])  # jet axis
        self._t = np.c_[-self._e[:, 1], self._e[:, 0]]                         # lateral direction
        self._xy = layout.nozzle_xy[self._idx]
        self._weight = np.asarray(weight, dtype=float)
        self.sweeps = int(sweeps)
        self.last_force = np.zeros(2)
        self._valves = np.zeros(self.n_nozzles, dtype=VALVE_DTYPE)

    def desired_force(self, obs: np.ndarray) -> np.ndarray:
        """F* (N) for an observation (mm, mm/s)."""
        p = obs[[OBS_X, OBS_Y]] * 1e-3
        v = obs[[OBS_VX, OBS_VY]] * 1e-3
        f = self.c * v
        if self.law_x is not None:
            f[0] += self.law_x.force(p[0], v[0])
        if self.law_y is not None:
            f[1] += self.law_y.force(p[1], v[1])
        return f

    def available_thrust(self, obs: np.ndarray) -> np.ndarray:
        """Thrust of each controllable nozzle with valve +1 and -1, world frame: shape (2, n, 2), N."""
        r = obs[[OBS_X, OBS_Y]] - self._xy
        along = np.einsum("ij,ij->i", r, self._e)
        lateral = np.einsum("ij,ij->i", r, self._t)
        local = self.thrust_map.lookup(along, lateral)
        return local[..., :1] * self._e[None] + local[..., 1:] * self._t[None]

    def act(self, obs: np.ndarray) -> np.ndarray:
        target = self.desired_force(obs)
        self.last_force = target
        options = self.available_thrust(obs) * self._weight  # weighted (2, n, 2)
        goal = target * self._weight
        strength = np.maximum(np.linalg.norm(options[0], axis=1), np.linalg.norm(options[1], axis=1))
        live = np.flatnonzero(strength > 0)
        live = live[np.argsort(-strength[live], kind="stable")]
        cmd = np.full(len(live), CLOSED_ACTION, dtype=np.int64)
        # force of each action per live nozzle, in the shared action coding: (n, N_ACTIONS, 2)
        choice = np.zeros((len(live), N_ACTIONS, 2))
        choice[:, _OPEN_PLUS], choice[:, _OPEN_MINUS] = options[0, live], options[1, live]
        total = np.zeros(2)
        for _sweep in range(self.sweeps):  # greedy first sweep, then 1-opt improvement
            changed = False
            for j in range(len(live)):
                rest = total - choice[j, cmd[j]]
                err = goal - rest - choice[j, _PREFERENCE]          # (3, 2), in order of preference
                best = int(_PREFERENCE[np.argmin(np.einsum("ij,ij->i", err, err))])
                if best != cmd[j]:
                    cmd[j], changed = best, True
                total = rest + choice[j, best]
            if not changed:
                break
        self._valves[:] = 0
        self._valves[self._idx[live]] = VALVE_COMMANDS[cmd]
        return self._valves.copy()


def stabilization_dvf(layout: Layout, thrust_map: ThrustMap, model: PartModel, y_g: float = 9.5
                      ) -> DynamicVectorField:
    """The dynamic vector field of the stabilization task: LQR on y towards ``y_g`` (mm).

    Design (Bryson weights of :func:`design_axis_gain`) on the plant's ``model`` (its mass,
    damping and period in force): acceptable position error 0.1 mm, speed error 20 mm/s,
    force 5 uN, giving closed-loop poles of modulus 0.53 per 0.01 s period with
    appendix A's constants.  Only the nozzles blowing along y may open (the task keeps the
    others closed).
    """
    K, _ = design_axis_gain(model.m, model.c, model.T, 1e-4, 2e-2, 5e-6)
    return DynamicVectorField(layout, thrust_map, None, AxisLaw(K[0], K[1], p_ref=y_g * 1e-3), c=model.c,
                              controllable=layout.nozzle_axis != AXIS_X)


def conveying_dvf(layout: Layout, thrust_map: ThrustMap, model: PartModel, x_target: float | None = None,
                  v_north: float = 40.0) -> DynamicVectorField:
    """The dynamic vector field of the conveying task: hold x, push north at ``v_north`` (mm/s).

    x: LQR towards ``x_target`` (mm, default the middle of the surface) with acceptable
    position error 1 mm (the success window is +/- 2.5 mm), speed error 10 mm/s, force
    2 uN.  y: a speed regulator F* = -k_v (v_y - v_north) with the speed gain of the same
    design (speed error 20 mm/s, force 2 uN).  The allocation weighs the y error twice the
    x error (``weight=(1, 2)``): near the south border, where the part starts, a push
    south is what loses it.
    """
    if x_target is None:
        x_target = 0.5 * (layout.area[0] + layout.area[1])
    Kx, _ = design_axis_gain(model.m, model.c, model.T, 1e-3, 1e-2, 2e-6)
    Ky, _ = design_axis_gain(model.m, model.c, model.T, 1.0, 2e-2, 2e-6)
    return DynamicVectorField(layout, thrust_map, AxisLaw(Kx[0], Kx[1], p_ref=x_target * 1e-3),
                              AxisLaw(0.0, Ky[1], v_ref=v_north * 1e-3), c=model.c, weight=(1.0, 2.0))
