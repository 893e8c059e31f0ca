"""Run a built-in controller over the plant FMU and plot the run.

    python examples/run_builtin.py [OUT_DIR]

The closed-loop dynamic vector field holds the part at y_g = 9.5 mm on the strip while it
is pushed at 0, 2 and 4 s.
"""

import sys
from pathlib import Path

import numpy as np

from co_sim import Simulation, get_task, make_controller, plot_stabilization, stabilization_metrics

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples")
out.mkdir(parents=True, exist_ok=True)
task = get_task("stabilization")
with Simulation(task) as sim:
    controller = make_controller("dvf", sim)
    pushes = sim.perturbations([0, 2, 4])
    episode = sim.run(controller, rng=np.random.default_rng(1), start={"y0": 5.0}, duration=6.0, perturbations=pushes)
metrics = stabilization_metrics(episode, task.y_g, task.band, [0, 2, 4])
print(f"settled in {metrics['settling_time']:.2f} s, recovered in "
      f"{', '.join(f'{t:.2f}' for t in metrics['recovery_times'])} s, final y = {metrics['final_y']:.3f} mm")
plot_stabilization({"dynamic vector field": episode}, task.y_g, task.band, [0, 2, 4], out / "builtin.png",
                   "Stabilization with the dynamic vector field")
print(f"wrote {out / 'builtin.png'}")
