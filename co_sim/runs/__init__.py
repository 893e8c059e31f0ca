"""Running many things: output folders, signals, worker pools, progress, and the one executor.

Holds :mod:`~co_sim.runs.lifecycle` (:class:`~co_sim.runs.lifecycle.OutputFolder`, signal handling,
the worker pool), :mod:`~co_sim.runs.progress` and :mod:`~co_sim.runs.executor` (a local pool or a
Dask cluster, retries, lost workers, Ctrl-C, connect timeout) that every study and sweep runs on.

No physics.  May import: the standard library, numpy, tqdm, dask (when asked), and :mod:`airjet_ctrl`'s
errors.  Nothing else of ``co_sim``.
"""
