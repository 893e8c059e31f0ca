"""Plug a controller of your own into the master: a dozen lines through the same interface.

    python examples/custom_controller.py

A sign-of-PD rule on the strip: push north or south by the sign of -(y - y_g) - tau vy,
with the jets along y that lie 1 to 3 mm behind the part in that direction.  The same
class would drive a real device: it sees only the observation array.
"""

import numpy as np

from airjet_ctrl import AXIS_Y, OBS_VY, OBS_Y, Controller
from co_sim import Simulation, get_task, stabilization_metrics


class PushFromBehind(Controller):
    def __init__(self, layout, y_g=9.5, tau=0.1):
        self.n_nozzles = layout.n_nozzles
        self.y, self.along_y, self.y_g, self.tau = layout.nozzle_xy[:, 1], layout.nozzle_axis == AXIS_Y, y_g, tau

    def act(self, obs):
        push = np.sign(self.y_g - obs[OBS_Y] - self.tau * obs[OBS_VY])  # +1: north, -1: south
        behind = push * (obs[OBS_Y] - self.y)                             # mm behind the part
        return np.where(self.along_y & (behind > 1.0) & (behind < 3.0), push, 0).astype(np.int8)


task = get_task("stabilization")
with Simulation(task) as sim:
    episode = sim.run(PushFromBehind(sim.layout), rng=np.random.default_rng(0), start={"y0": 6.0}, duration=3.0)
m = stabilization_metrics(episode, task.y_g, task.band)
print(f"final y = {m['final_y']:.2f} mm, |mean y - y_g| over the last second = {m['steady_error']:.2f} mm, "
      f"oscillation range = {m['oscillation_range']:.2f} mm")
