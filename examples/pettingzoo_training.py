"""Train this project's SOaN agents through the PettingZoo environment; the native loop gives the same tables.

    python examples/pettingzoo_training.py [EPISODES]

Each episode k is seeded with seed k (the environment's ``reset(seed=k)``), and the
agents draw their exploration from the environment's generator, as the native master
hands the episode's generator to the controller.
"""

import sys

import numpy as np

from airjet_ctrl import actions_of_valves
from co_sim import AirJetLocalParallelEnv, Simulation, get_task, make_local_controller

episodes = int(sys.argv[1]) if len(sys.argv) > 1 else 20

# through PettingZoo
env = AirJetLocalParallelEnv("conveying-local")
agents = make_local_controller("soan", env._ep.layout)
successes_env = 0
for k in range(episodes):
    obs, _ = env.reset(seed=k)
    agents.reset(env.np_random)
    while env.agents:
        valves = agents.act_local(np.array([obs[a] for a in env.possible_agents]))
        actions = dict(zip(env.possible_agents, actions_of_valves(valves).tolist()))
        obs, rewards, terms, truncs, infos = env.step(actions)
        a0 = env.possible_agents[0]
        agents.learn_local(rewards[a0], np.array([obs[a] for a in env.possible_agents]), terms[a0], truncs[a0])
    successes_env += bool(infos[a0].get("success"))
env.close()

# the native master
with Simulation(get_task("conveying-local")) as sim:
    native = make_local_controller("soan", sim.layout)
    successes_native = sum(bool(sim.run(native, rng=np.random.default_rng(k), learn=True).success)
                           for k in range(episodes))

same = all(np.array_equal(getattr(agents.learners, t), getattr(native.learners, t)) for t in ("Q", "Qmax", "F"))
print(f"{episodes} episodes: {successes_env} successes through PettingZoo, {successes_native} natively; "
      f"same tables: {same}")
