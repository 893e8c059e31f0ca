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

from .core.batch import BatchPlant, BatchSimulation, EpisodeSummary
from .core.controllers import CONTROLLERS, make_controller
from .core.errors import AirJetError, FileFormatError, FMIError, FMUFileError, InputError, PlantClosedError
from .core.master import Episode, Simulation
from .core.metrics import conveying_metrics, stabilization_metrics
from .core.plant import REAL_OUTPUTS, Plant, Snapshot, find_fmu
from .core.tasks import TASKS, Conveying, ConveyingLocal, Perturbation, Stabilization, Task, get_task

__all__ = ["AirJetError", "InputError", "FileFormatError", "FMIError", "FMUFileError", "PlantClosedError", "Plant",
           "Snapshot", "REAL_OUTPUTS", "find_fmu", "Simulation", "Episode", "BatchSimulation", "EpisodeSummary",
           "Task", "Stabilization", "Conveying", "ConveyingLocal", "Perturbation", "TASKS", "get_task",
           "CONTROLLERS", "make_controller", "BatchPlant", "stabilization_metrics", "conveying_metrics",
           "TrainConfig", "make_learning_controller", "make_local_controller", "train", "plot_stabilization",
           "plot_trajectories",
           "AirJetEnv", "AirJetVectorEnv", "AirJetLocalParallelEnv", "SampledController"]

# names of the upper wings, imported when first asked for (``import co_sim`` stays light: no
# matplotlib, no Gymnasium)
_UPPER = {"TrainConfig": "studies.training", "make_learning_controller": "studies.training",
          "train": "studies.training", "make_local_controller": "studies.training",
          "plot_stabilization": "studies.plots", "plot_trajectories": "studies.plots",
          "AirJetEnv": "interop.envs", "AirJetVectorEnv": "interop.envs",
          "AirJetLocalParallelEnv": "interop.envs", "SampledController": "interop.export"}


def __getattr__(name: str):
    if name in _UPPER:
        import importlib

        value = getattr(importlib.import_module(f".{_UPPER[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'co_sim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
