"""The loop: one plant FMU, the tasks, and the controllers stepped every period.

Holds :mod:`~co_sim.core.plant` (the FMU over fmpy), :mod:`~co_sim.core.batch` (R instances in one C
crossing per period), :mod:`~co_sim.core.lockstep` (the learning periods in one C crossing),
:mod:`~co_sim.core.learner_path` (the C or Python learner path), :mod:`~co_sim.core.tasks`,
:mod:`~co_sim.core.master` (one run),
:mod:`~co_sim.core.metrics`, :mod:`~co_sim.core.identify`, :mod:`~co_sim.core.controllers` (the built-in
controllers by name) and :mod:`~co_sim.core.errors`.

May import: :mod:`airjet_ctrl`, fmpy, numpy, scipy.  Nothing else of ``co_sim``.
"""
