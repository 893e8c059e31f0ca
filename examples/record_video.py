"""A run recorded as MP4 through Gymnasium's RecordVideo: the dynamic vector field holding the part on the strip.

    pip install moviepy              # RecordVideo's writer (also in the [sb3] extra)
    python examples/record_video.py [OUT_DIR] [STEPS]

The environment is made with ``render_mode="rgb_array"``: each step's frame is the drawing of ``airjet animate``
(the part, the jets of the command that acted, the covered detectors), written at the plant's pace
(``metadata["render_fps"]``: 100 frames per second of plant time).
"""

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import RecordVideo

from airjet_ctrl.controller import actions_of_valves
from co_sim import GYM_IDS, make_controller  # GYM_IDS: the ids, registered

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/video")
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 300
assert "AirJet/Stabilization-v0" in GYM_IDS
env = RecordVideo(gym.make("AirJet/Stabilization-v0", render_mode="rgb_array", max_episode_steps=steps),
                  video_folder=str(out), name_prefix="stabilization-dvf", disable_logger=True)
obs, _ = env.reset(seed=1, options={"start": {"y0": 5.0, "vy0": 0.0}})
controller = make_controller("dvf", env.unwrapped.simulation)
controller.reset(np.random.default_rng(0))
done = False
while not done:
    obs, reward, terminated, truncated, _ = env.step(actions_of_valves(controller.act(obs)))
    done = terminated or truncated
env.close()
print(f"wrote {sorted(out.glob('stabilization-dvf*.mp4'))[-1]}")
