"""One door per outside world: Gymnasium and PettingZoo, controller export, Modelica, FMU inspection.

Holds :mod:`~co_sim.interop.envs` (the Gymnasium and PettingZoo environments, registered as
``AirJet/...`` ids), :mod:`~co_sim.interop.export` (``airjet export`` and ``airjet bundle``),
:mod:`~co_sim.interop.modelica_check` and :mod:`~co_sim.interop.fmu_info`.  Each module imports its
optional extra only when used where it can.

May import: :mod:`co_sim.core`, :mod:`co_sim.runs`, :mod:`airjet_ctrl`.  Not :mod:`co_sim.studies`.
"""
