"""The paper's experiments: readings, training, table 1, the comparison, studies, sweeps, figures.

Holds :mod:`~co_sim.studies.readings` (the named readings of what the paper leaves open),
:mod:`~co_sim.studies.training`, :mod:`~co_sim.studies.experiments` (the paper's figures),
:mod:`~co_sim.studies.table1`, :mod:`~co_sim.studies.compare`, :mod:`~co_sim.studies.study`,
:mod:`~co_sim.studies.sweep`, :mod:`~co_sim.studies.aggregate`, :mod:`~co_sim.studies.plots`,
:mod:`~co_sim.studies.animate` and :mod:`~co_sim.studies.games` (the cooperative-games bench).

May import: :mod:`co_sim.core`, :mod:`co_sim.runs`, :mod:`airjet_ctrl`.
"""
