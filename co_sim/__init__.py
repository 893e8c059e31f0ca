"""AirJet co-simulation master: the plant FMU and the controllers, stepped every period.

The face holds what a master script needs::

    from airjet_ctrl.randomness import CounterStream, episode_key
    from co_sim import Simulation, get_task, make_controller

    with Simulation(get_task("stabilization")) as sim:
        episode = sim.run(make_controller("dvf", sim), rng=CounterStream(episode_key(1)), duration=2.0)

The wings below it, each importing only the wings under it:

- :mod:`co_sim.core`: the loop (plant, batch, tasks, master, metrics, identification, controllers, errors);
- :mod:`co_sim.runs`: output folders, signals, worker pools, progress and the executor;
- :mod:`co_sim.studies`: the paper's experiments (readings, training, table 1, compare, study, sweep, plots);
- :mod:`co_sim.interop`: Gymnasium and PettingZoo, controller export, the Modelica check, FMU inspection;
- :mod:`co_sim.cli`: the ``airjet`` command, on top.
"""

__all__ = ["AirJetError", "InputError", "FileFormatError", "FMIError", "FMUFileError", "PlantClosedError", "Plant",
           "Snapshot", "REAL_OUTPUTS", "find_fmu", "Simulation", "Episode", "BatchSimulation", "EpisodeSummary",
           "Task", "Stabilization", "Conveying", "ConveyingLocal", "Perturbation", "TASKS", "get_task",
           "CONTROLLERS", "make_controller", "BatchPlant", "stabilization_metrics", "conveying_metrics",
           "TrainConfig", "make_learning_controller", "make_local_controller", "train", "plot_stabilization",
           "plot_trajectories",
           "AirJetEnv", "AirJetVectorEnv", "AirJetLocalParallelEnv", "GYM_IDS", "SampledController"]

# every name is imported when first asked for (``import co_sim`` costs nothing: no numpy, no fmpy, no matplotlib,
# no Gymnasium), from the wing that holds it
_HOME = {
    **dict.fromkeys(["BatchPlant", "BatchSimulation", "EpisodeSummary"], "core.batch"),
    **dict.fromkeys(["CONTROLLERS", "make_controller"], "core.controllers"),
    **dict.fromkeys(["AirJetError", "FileFormatError", "FMIError", "FMUFileError", "InputError", "PlantClosedError"],
                    "core.errors"),
    **dict.fromkeys(["Episode", "Simulation"], "core.master"),
    **dict.fromkeys(["conveying_metrics", "stabilization_metrics"], "core.metrics"),
    **dict.fromkeys(["REAL_OUTPUTS", "Plant", "Snapshot", "find_fmu"], "core.plant"),
    **dict.fromkeys(["TASKS", "Conveying", "ConveyingLocal", "Perturbation", "Stabilization", "Task", "get_task"],
                    "core.tasks"),
    **dict.fromkeys(["TrainConfig", "make_learning_controller", "train", "make_local_controller"], "studies.training"),
    **dict.fromkeys(["plot_stabilization", "plot_trajectories"], "studies.plots"),
    **dict.fromkeys(["AirJetEnv", "AirJetVectorEnv", "AirJetLocalParallelEnv", "GYM_IDS"], "interop.envs"),
    "SampledController": "interop.export",
}


def __getattr__(name: str):
    if name in _HOME:
        import importlib

        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'co_sim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
