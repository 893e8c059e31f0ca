"""Every kind of file the ``airjet`` commands read, with its one reader and the reason it refuses a file.

=============  ============================================  ===================================================
kind           reader (which checks it whole)                why it refuses a file
=============  ============================================  ===================================================
policy         :func:`airjet_ctrl.policies.load_policy`      :func:`airjet_ctrl.policies.why_refused`
checkpoint     :func:`~co_sim.studies.training.              :func:`~co_sim.studies.training.
               read_checkpoint`                              why_refused_checkpoint`
sweep          :func:`~co_sim.studies.sweep.load_sweep`      :func:`co_sim.studies.sweep.why_refused`
run            :func:`~co_sim.studies.animate.load_runs`     :func:`co_sim.studies.animate.why_refused`
layout         :meth:`airjet_ctrl.Layout.from_json`          :meth:`airjet_ctrl.Layout.why_refused`
thrust-map     :meth:`airjet_ctrl.dynamic_vf.ThrustMap.      :meth:`airjet_ctrl.dynamic_vf.ThrustMap.why_refused`
               load`
fmu            :class:`co_sim.core.plant.Plant`              :func:`why_refused_fmu`
fmu-state      :func:`co_sim.core.plant.read_state_file`     :func:`why_refused` (the FMU's C checks the bytes)
tables         :func:`airjet_ctrl.cell_tables.read_tables`   :func:`airjet_ctrl.cell_tables.why_refused`
=============  ============================================  ===================================================

Each ``why_refused`` runs its reader and returns the reader's message, so ``airjet check`` (which
prints them), the commands that read the files, and the API refuse a file for one reason, said
once. The FMU states a plant serializes are checked by the C of the FMU that reads them
(``fmi2DeSerializeFMUstate``: header, checksum, every value as strictly as a set call), run on the
file by :func:`~co_sim.core.plant.read_state_file`; the learning FMUs' C reads their tables files
(``tables_in``) and refuses them with an error status and a logged message, and
:mod:`airjet_ctrl.cell_tables` checks the same files in Python (size, header, values).

May import: :mod:`co_sim.core`, :mod:`co_sim.runs`, :mod:`airjet_ctrl` (it is a module of the studies wing).
"""

from __future__ import annotations

from pathlib import Path

from airjet_ctrl.errors import AirJetError, InputError
from airjet_ctrl.readers import refusal

__all__ = ["KINDS", "guess_kind", "why_refused", "why_refused_fmu"]

#: the kinds of file, and what each is
KINDS = {
    "policy": "a policy file of airjet train or airjet table1 (.npz)",
    "checkpoint": "a checkpoint of airjet train (DIR/checkpoint.npz)",
    "sweep": "a sweep file of airjet sweep (TOML)",
    "run": "a run folder of airjet simulate (trajectory.csv and summary.json)",
    "layout": "a layout (JSON: the nozzles, their views and the detectors)",
    "thrust-map": "a thrust map of ThrustMap.save (.npz)",
    "fmu": "a plant FMU of AirJet (.fmu)",
    "fmu-state": "a serialized FMU state of Plant.serialize_state (.fmustate)",
    "tables": "a tables file of a learning FMU (tables_out: the surface's, or one cell's; .bin)",
}


def guess_kind(path: str | Path) -> str:
    """The kind of ``path`` by its form: a folder is a run, then by suffix; an ``.npz`` by its tables and record."""
    path = Path(path)
    if path.is_dir():
        return "run"
    suffix = path.suffix.lower()
    by_suffix = {".toml": "sweep", ".json": "layout", ".fmu": "fmu", ".fmustate": "fmu-state", ".bin": "tables"}
    if suffix in by_suffix:
        return by_suffix[suffix]
    if suffix == ".npz":
        from airjet_ctrl.policy_files import PolicyFileError, table_headers

        try:
            tables = table_headers(path)
        except PolicyFileError:
            return "policy"  # the policy reader says why
        if {"along", "lateral", "force"} <= set(tables):
            return "thrust-map"
        return "checkpoint" if path.name.startswith("checkpoint") else "policy"
    raise InputError(f"{path}: cannot tell its kind from its name; give --kind, one of {', '.join(KINDS)}")


def why_refused_fmu(path: str | Path) -> str | None:
    """Why :class:`~co_sim.core.plant.Plant` refuses the FMU ``path`` (instantiated, then freed), or None."""
    from co_sim.core.plant import Plant

    def open_and_free():
        with Plant(str(path)):
            pass

    return refusal(open_and_free)


def _policy_layout(path: Path, fmu: str | None):
    """The layout a policy or checkpoint is checked against: ``fmu``'s, or that of the task its record names."""
    from airjet_ctrl.policy_files import read_policy
    from co_sim.core.plant import fmu_layout
    from co_sim.core.tasks import TASKS

    if fmu is not None:
        return fmu_layout(fmu), None
    meta, _ = read_policy(path)
    task = TASKS.get(meta.get("task")) if isinstance(meta.get("task"), str) else None
    return (None, None) if task is None else (fmu_layout(task.fmu), task.name)


def why_refused(path: str | Path, kind: str | None = None, *, fmu: str | None = None) -> str | None:
    """Why the reader of ``kind`` (default: :func:`guess_kind`) refuses ``path``, or None if it accepts it.

    Parameters
    ----------
    path : str or Path
        The file (or, for a run, the folder).
    kind : str, optional
        One of :data:`KINDS`.
    fmu : str, optional
        For a policy or a checkpoint: the FMU (a path, ``"surface"`` or ``"strip"``) whose layout it must fit;
        by default that of the task its record names.  For an FMU state: the FMU that reads it; by default the
        one its header names.

    Raises
    ------
    InputError
        An unknown ``kind``, or one that cannot be told from the name.
    """
    path = Path(path)
    kind = guess_kind(path) if kind is None else kind
    if kind not in KINDS:
        raise InputError(f"kind {kind!r}: expected one of {', '.join(KINDS)}")
    try:
        if kind in ("policy", "checkpoint"):
            layout, task = _policy_layout(path, fmu)
            if kind == "checkpoint":
                from .training import read_checkpoint

                saved = read_checkpoint(path)[0]
                if layout is not None and saved.n_nozzles != layout.n_nozzles:
                    return (f"{path}: a checkpoint for {saved.n_nozzles} nozzles, not for the {layout.name} "
                            f"layout's {layout.n_nozzles}")
                return None
            from airjet_ctrl.policies import why_refused as policy_why
            from co_sim.core.tasks import REWARD_BOUNDS

            return policy_why(path, layout, task=task, reward_bound=REWARD_BOUNDS)  # the record's task's bound
        if kind == "sweep":
            from .sweep import why_refused as sweep_why

            return sweep_why(path)
        if kind == "run":
            from .animate import why_refused as run_why

            return run_why(path)
        if kind == "layout":
            from airjet_ctrl import Layout

            return Layout.why_refused(path)
        if kind == "thrust-map":
            from airjet_ctrl.dynamic_vf import ThrustMap

            return ThrustMap.why_refused(path)
        if kind == "fmu-state":
            from co_sim.core.plant import read_state_file

            return refusal(read_state_file, path, fmu)
        if kind == "tables":
            from airjet_ctrl.cell_tables import why_refused as tables_why

            return tables_why(path)
        return why_refused_fmu(path)
    except AirJetError as exc:
        return str(exc)
