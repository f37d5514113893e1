"""Train a Stable-Baselines3 DQN agent on dribbling, through the Gymnasium adapter.

DQN needs one discrete action: ``action_mode="discrete"`` numbers the 17 x 17 x 17 joint actions of
the three speed grids (vx, vy, vtheta) as one ``Discrete(4913)``, the centralized learner's action
set. The observation (rho mm, gamma and phi deg) is float32 in finite bounds (rho 0 to 600 mm), so
Gymnasium's ``RescaleObservation`` maps it to [-1, 1] for the network.

    pip install -e '.[adapters]' stable-baselines3     # SB3 brings PyTorch
    python examples/train_sb3_dqn.py --steps 5000

A few thousand steps is a smoke run (the paper's learners take about 2000 episodes of up to a few
hundred steps each); it prints the greedy policy's episodes before and after training.

It runs with one thread per process (:func:`one_thread_per_process`), as ``dribble``'s jobs do: a
128 x 128 network on the CPU gains nothing from more, and several runs side by side (seeds, a sweep)
would otherwise each start a pool of threads as large as the machine. An exported
``OMP_NUM_THREADS`` (and the other variables of ``THREAD_VARS``) wins.
"""
from __future__ import annotations

import os

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")
if __name__ == "__main__":  # before numpy (imported below) sizes its BLAS thread pool
    for _var in THREAD_VARS:
        os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

from dribble.adapters.gym import DribbleEnv  # noqa: E402


def one_thread_per_process() -> int:
    """One thread per process unless the user exported another count: the variables of ``THREAD_VARS``
    (read by BLAS, OpenMP and numba when they load, and inherited by child processes such as SB3's
    ``SubprocVecEnv`` workers) and PyTorch's intra-op threads. Returns the count PyTorch uses."""
    for var in THREAD_VARS:
        os.environ.setdefault(var, "1")
    import torch

    torch.set_num_threads(int(os.environ["OMP_NUM_THREADS"]))
    return torch.get_num_threads()


def make_env(noise: float = 0.05, time_limit: float = 60.0) -> gymnasium.Env:
    """The kinematic simulator with one joint discrete action and observations rescaled to [-1, 1].

    ``time_limit`` (s) keeps a smoke run's episodes short; the paper's is 1000 s."""
    env = DribbleEnv(simulator="kinematic", simulator_config={"noise": noise, "time_limit": time_limit},
                     action_mode="discrete")
    # float32 bounds, as the observation's: float ones would make a float64 Box, cast back with a warning
    return gymnasium.wrappers.RescaleObservation(env, min_obs=np.float32(-1.0), max_obs=np.float32(1.0))


def evaluate(model, env: gymnasium.Env, episodes: int, seed: int) -> dict[str, float]:
    """Greedy episodes: mean return, steps and share of goals."""
    returns, steps, goals = [], [], 0
    for e in range(episodes):
        obs, _ = env.reset(seed=seed + e)
        total, n, done = 0.0, 0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total, n, done = total + reward, n + 1, terminated or truncated
        returns.append(total)
        steps.append(n)
        goals += info["termination"] == "goal"
    return {"return": float(np.mean(returns)), "steps": float(np.mean(steps)), "goals": goals / episodes}


def main(argv: list[str] | None = None) -> dict[str, dict[str, float]]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="environment steps of training (default 5000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=3, help="greedy episodes before and after training")
    parser.add_argument("--save", type=Path, default=None, help="write the trained model here (a .zip)")
    args = parser.parse_args(argv)

    threads = one_thread_per_process()  # before SB3 builds the network
    from stable_baselines3 import DQN

    env = make_env()
    model = DQN("MlpPolicy", env, learning_rate=1e-3, buffer_size=50_000, learning_starts=500,
                batch_size=64, train_freq=4, target_update_interval=500, exploration_fraction=0.5,
                exploration_final_eps=0.05, policy_kwargs={"net_arch": [128, 128]}, seed=args.seed, verbose=0,
                device="cpu")
    before = evaluate(model, make_env(), args.episodes, seed=1000)
    model.learn(total_timesteps=args.steps)
    after = evaluate(model, make_env(), args.episodes, seed=1000)
    print(f"torch threads: {threads}")
    for name, r in (("before", before), ("after", after)):
        print(f"{name} {args.steps} steps: return {r['return']:9.1f}  steps {r['steps']:6.1f}  goals {r['goals']:.0%}")
    if args.save:
        model.save(args.save)
    return {"before": before, "after": after}


if __name__ == "__main__":
    main()
