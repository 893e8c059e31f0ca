"""A policy file as the controller it holds: read, checked whole against the layout it will drive, then built.

This is the one reader of policy files for the command line and the API alike:
:func:`load_policy` returns the controller, :func:`why_refused` the reason it would refuse the
file (or None).  The checks, in the order they run (nothing of a size read from the file is
allocated before its size is checked):

1. the archive: every table's header against the bytes it holds, at most
   :data:`~airjet_ctrl.policy_files.MAX_POLICY_BYTES` (:func:`~airjet_ctrl.policy_files.table_headers`);
2. the record: format, checksum of the tables, action coding, kind of controller
   (:func:`~airjet_ctrl.policy_files.read_policy`);
3. the task it was trained for, when the caller names one;
4. the sizes against the layout: a semi-decentralized policy maps each of the layout's nozzles to an
   agent, a fully decentralized one has one agent per nozzle and was learned on the layout's local views;
5. every field of the record and every table against the record's sizes, and no NaN or inf
   (:meth:`TabularController.load <airjet_ctrl.tabular.TabularController.load>`,
   :meth:`OptionsController.load <airjet_ctrl.local.OptionsController.load>`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import InputError
from .layout import Layout
from .policy_files import PolicyFileError, controller_kind, read_policy
from .readers import refusal

__all__ = ["VALUE_SLACK", "check_values", "load_policy", "why_refused"]


#: how far beyond the largest value the rewards can produce a value table may go before it is refused: the bound
#: R / (1 - gamma) + bias holds for Q-learning's updates (a convex mix of the old value and r + gamma max Q); the
#: slack leaves room for the learners whose steps are not such a mix (traces, hysteresis), and still refuses a
#: forged or corrupted table (1e308, 1e30)
VALUE_SLACK = 10.0


def load_policy(path: str | Path, layout: Layout | None = None, *, task: str | None = None,
                learning: bool = False, reward_bound: float | Mapping[str, float] | None = None):
    """The controller a policy file holds, checked whole (see the module) before it is built.

    Parameters
    ----------
    path : str or Path
        A policy file of ``airjet train`` or ``airjet table1`` (``.npz``).
    layout : Layout, optional
        The layout the controller will drive (an FMU's ``resources/layout.json``). Needed for a fully
        decentralized (``local``) policy; for a semi-decentralized one, its nozzle count is checked when given.
    task : str, optional
        The task the controller will run (``"stabilization"``, ``"conveying"``): a policy of another task is refused.
    learning : bool
        Build the controller learning (its tables go on changing) or greedy.
    reward_bound : float or mapping, optional
        The largest absolute reward of the task (``co_sim.core.tasks.Task.reward_bound``), or a mapping from task
        names to it (the bound of the task the record names; a task it does not hold: no check): a value table
        (Q, Qmax) beyond :data:`VALUE_SLACK` x (reward_bound / (1 - gamma) + the record's start bias) is refused,
        with the bound.

    Returns
    -------
    TabularController or OptionsController

    Raises
    ------
    PolicyFileError
        The file is missing, damaged, foreign, of another task, or does not fit ``layout``; the message says which.
    InputError
        A ``local`` policy without ``layout``.
    """
    path = Path(path)
    meta, _ = read_policy(path)
    if task is not None and meta.get("task") != task:
        raise PolicyFileError(f"{path}: a policy for task {meta.get('task')!r}, not for {task!r}")
    if controller_kind(meta) == "local":
        from .local import OptionsController

        if layout is None:
            raise InputError(f"load_policy({path}): a fully decentralized policy is checked against the layout it "
                             "will drive: pass layout= (an FMU's, co_sim.core.plant.fmu_layout)")
        ctl = OptionsController.load(path, layout, learning=learning)
    else:
        from .tabular import TabularController

        ctl = TabularController.load(path, learning=learning)
        if layout is not None and ctl.n_nozzles != layout.n_nozzles:
            raise PolicyFileError(f"{path}: a policy for {ctl.n_nozzles} nozzles, not for the "
                                  f"{layout.name or 'given'} layout's {layout.n_nozzles}")
    if isinstance(reward_bound, Mapping):
        reward_bound = reward_bound.get(meta.get("task")) if isinstance(meta.get("task"), str) else None
    if reward_bound is not None:
        check_values(path, ctl.learners, meta, reward_bound)
    return ctl


def check_values(path: str | Path, learners, meta: dict, reward_bound: float) -> None:
    """Refuse value tables (Q, Qmax) that rewards within +/- ``reward_bound`` cannot produce (see
    :data:`VALUE_SLACK`); ``meta`` is the policy's record (its ``config.gamma``, ``train_config.bias``)."""
    gamma = float(meta.get("config", {}).get("gamma", 0.0))
    bias = (meta.get("train_config") or {}).get("bias", 0.0)
    bias = abs(float(bias)) if isinstance(bias, (int, float)) and math.isfinite(bias) else 0.0
    bound = reward_bound / (1.0 - gamma) + bias
    for name in ("Q", "Qmax"):
        table = getattr(learners, name, None)
        if table is None or np.size(table) == 0:
            continue
        worst = float(np.max(np.abs(table)))
        if worst > VALUE_SLACK * bound:
            raise PolicyFileError(f"{path}: table {name} holds a value of {worst:.6g}; rewards within +/- "
                                  f"{reward_bound:g} with gamma = {gamma:g} and a start bias of {bias:g} produce at "
                                  f"most {bound:.6g} (refused beyond {VALUE_SLACK:g} x that): not a policy this "
                                  "task trained")


def why_refused(path: str | Path, layout: Layout | None = None, *, task: str | None = None,
                reward_bound: float | Mapping[str, float] | None = None) -> str | None:
    """Why :func:`load_policy` refuses ``path`` for ``layout`` and ``task`` (its error's message), or None if it
    accepts it. Nothing is written; ``airjet check`` prints this."""
    return refusal(load_policy, path, layout, task=task, reward_bound=reward_bound)
