"""PPO (Stable-Baselines3) on an AirJet task, against random valves, the dynamic vector field and the paper's
Q-learning, all on the same evaluation starts.

    pip install -e '.[sb3]'      # stable-baselines3 (with torch) and moviepy; on a CPU-only machine install
                                 # torch's CPU wheel first (pip install torch --index-url .../whl/cpu)
    python examples/sb3_ppo.py --steps 100000 --seeds 1 2 3 --out out/sb3

For each seed it trains PPO (``MlpPolicy``, SB3's defaults, ``--n-envs`` copies of the environment made by
``make_vec_env``) for ``--steps`` environment steps, then evaluates it greedily (``deterministic=True``) and as
the stochastic policy it learned, on ``--eval-episodes`` starts: ``reset(seed=10000 + j)``, the same for every
policy.  Beside it, on those starts: uniformly random valves, the task's classical controller (the closed-loop
dynamic vector field where the task has one, else the static programmable field) and, where the paper trains
one for the task (stabilization, conveying), its tabular Q-learning (the task's paper training,
``co_sim.TrainConfig.paper``, one run per seed).  A return is the episode's sum of rewards over at most 1000
steps (the spec's ``max_episode_steps``): eq. (12) gives +1 a step held in the band and -1 on leaving the strip
(stabilization: at most 1000); eq. (13) gives up to 10 on crossing the north border at the target and -3 on
leaving by another (conveying: one reward, at the end).  Everything is written to OUT/results.json and
summarized (median and range over seeds and starts) on standard output.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

from airjet_ctrl.controller import actions_of_valves
from co_sim import GYM_IDS, TrainConfig, get_task, make_controller, train  # GYM_IDS: the ids, registered

EVAL_SEED = 10_000  #: evaluation start j is reset(seed=EVAL_SEED + j): never a training seed of PPO's


def episode_return(env: gym.Env, seed: int, act) -> float:
    """The sum of rewards of one episode from reset(seed=seed), ``act(obs) -> action`` choosing each step."""
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        total += reward
        done = terminated or truncated
    return total


def evaluate(env_id: str, act_of_start, n: int) -> list[float]:
    """Returns on the n evaluation starts; ``act_of_start(env, j)`` gives the episode's ``act``."""
    env = gym.make(env_id)
    try:
        return [episode_return(env, EVAL_SEED + j, act_of_start(env, j)) for j in range(n)]
    finally:
        env.close()


def controller_act(env: gym.Env, kind: str, policy: str | None = None):
    """``act`` of one of AirJet's controllers on the environment's own plant (its Simulation)."""
    controller = make_controller(kind, env.unwrapped.simulation, policy)
    controller.reset(np.random.default_rng(0))
    return lambda obs: actions_of_valves(controller.act(obs))


def train_ppo(env_id: str, seed: int, steps: int, n_envs: int) -> tuple[PPO, float]:
    venv = make_vec_env(env_id, n_envs=n_envs, seed=seed)
    model = PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t0
    venv.close()
    return model, wall


def summary(returns: list[float]) -> str:
    r = np.asarray(returns)
    return f"median {np.median(r):7.1f}  [{r.min():7.1f}, {r.max():7.1f}]  mean {r.mean():7.1f} +/- {r.std():5.1f}"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="AirJet/Stabilization-v0", choices=sorted(GYM_IDS))
    parser.add_argument("--steps", type=int, default=100_000, help="PPO's environment steps per seed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--n-envs", type=int, default=4, help="copies of the environment PPO steps")
    parser.add_argument("--out", type=Path, default=Path("out/sb3"))
    args = parser.parse_args(argv)
    task = get_task(GYM_IDS[args.env])
    args.out.mkdir(parents=True, exist_ok=True)
    results: dict = {"env": args.env, "steps": args.steps, "seeds": args.seeds, "n_envs": args.n_envs,
                     "eval_starts": [EVAL_SEED + j for j in range(args.eval_episodes)], "ppo": {}, "baselines": {}}
    for seed in args.seeds:
        model, wall = train_ppo(args.env, seed, args.steps, args.n_envs)
        model.save(args.out / f"ppo_seed{seed}")
        runs = {}
        for name, deterministic in (("greedy", True), ("stochastic", False)):
            model.set_random_seed(seed)
            runs[name] = evaluate(args.env, lambda env, j, d=deterministic: (
                lambda obs: model.predict(obs, deterministic=d)[0]), args.eval_episodes)
        results["ppo"][seed] = {"wall_s": wall, **runs}
        print(f"PPO seed {seed}: {args.steps} steps in {wall:.0f} s; greedy {summary(runs['greedy'])}; "
              f"stochastic {summary(runs['stochastic'])}", flush=True)
    base = results["baselines"]
    base["random valves"] = evaluate(args.env, lambda env, j: (
        lambda obs, rng=np.random.default_rng(j): rng.integers(0, 3, env.action_space.shape)), args.eval_episodes)
    kind = next((k for k in ("dvf", "pvf") if k in task.classical), None)  # the closed loop where there is one
    if kind is not None:
        name = {"dvf": "dynamic vector field", "pvf": "static vector field"}[kind]
        base[name] = evaluate(args.env, lambda env, j: controller_act(env, kind), args.eval_episodes)
    if task.paper_training is not None:
        base["paper q-learning"], walls = [], []
        for seed in args.seeds:
            out = args.out / f"q_seed{seed}"
            walls.append(train(task, TrainConfig.paper(task.name, seed=seed), out, progress=False).wall_seconds)
            base["paper q-learning"] += evaluate(args.env, lambda env, j, p=str(out / "policy.npz"): controller_act(
                env, "learned", p), args.eval_episodes)
        base["paper q-learning wall_s"] = walls
    for name, returns in base.items():
        if isinstance(returns, list):
            print(f"{name:>22}: {summary(returns)}")
    for name in ("greedy", "stochastic"):
        print(f"{'PPO ' + name:>22}: {summary([r for s in args.seeds for r in results['ppo'][s][name]])}")
    (args.out / "results.json").write_text(json.dumps(results, indent=1))
    return results


if __name__ == "__main__":
    main()
