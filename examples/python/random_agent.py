#!/usr/bin/env python3
"""A random agent with the shield, in a plain loop: every step draws uniformly among the actions
the shield allows (info["action_mask"]), and counts crashes against an unshielded agent.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/random_agent.py [--episodes 20]
"""
import argparse
import pathlib

import numpy as np

import rbs

LIBRARY = pathlib.Path(__file__).resolve().parents[1] / "rules" / "highway.rules"


def run(env, episodes, seed):
    rng = np.random.default_rng(seed)
    crashes, steps = 0, 0
    for e in range(episodes):
        obs, info = env.reset(seed=seed + e)
        done = False
        while not done:
            mask = info["action_mask"]
            action = int(rng.choice(np.flatnonzero(mask)))
            obs, reward, terminated, truncated, info = env.step(action)
            crashes += info["crashed"]
            steps += 1
            done = terminated or truncated
    return crashes, steps


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="multi_task", choices=rbs.TASKS)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--rules", default=str(LIBRARY), help="rule file (default: the expert library)")
    args = p.parse_args()
    shield = rbs.Shield(pathlib.Path(args.rules).read_text(), file=args.rules)
    shielded = run(rbs.Env(args.task, shield=shield), args.episodes, args.seed)
    plain = run(rbs.Env(args.task), args.episodes, args.seed)
    print(f"{args.episodes} episodes of {args.task}, random policy, seeds {args.seed}..")
    print(f"  without shield: {plain[0]} crashes in {plain[1]} steps")
    print(f"  with shield ({len(shield)} rules): {shielded[0]} crashes in {shielded[1]} steps")


if __name__ == "__main__":
    main()
