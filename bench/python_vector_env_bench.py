#!/usr/bin/env python3
"""rbs.VectorEnv against N rbs.Env stepped from a Python loop (issue 27: at least 10x for N = 64),
for N = 1, 8, 64, on multi_task (or --task) with the expert library as the shield (the real workload: every
step is masked) and without a shield.

Both sides take the same random valid action per environment (drawn from the previous step's
mask with one NumPy call per step for the whole batch, so the action choice costs the same on
both sides) and auto-reset ended episodes. The steps/s count environment steps. The two are
measured in alternation, --rounds times, and each keeps its fastest round (a shared machine's
load changes between rounds).

    PYTHONPATH=build/python /usr/bin/python3 bench/python_vector_env_bench.py [--steps 20000]
"""
import argparse
import pathlib
import time

import numpy as np

import rbs

ROOT = pathlib.Path(__file__).resolve().parents[1]


def pick(masks, rng):
    """One allowed action per row of `masks` (N, 5), uniformly."""
    u = rng.random(masks.shape) * masks
    return u.argmax(axis=1)


def run_envs(task, n, steps, shield, threads_unused, seed):
    envs = [rbs.Env(task, seed=seed + i, shield=shield) for i in range(n)]
    masks = np.array([e.reset()[1]["action_mask"] for e in envs])
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    done = 0
    while done < steps:
        actions = pick(masks, rng)
        for i, e in enumerate(envs):
            _, _, term, trunc, info = e.step(int(actions[i]))
            if term or trunc:
                _, info = e.reset()
            masks[i] = info["action_mask"]
        done += n
    return done / (time.perf_counter() - start)


def run_vector(task, n, steps, shield, threads, seed):
    env = rbs.VectorEnv(task, n, seed=seed, shield=shield, threads=threads)
    _, info = env.reset()
    masks = info["action_mask"]
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    done = 0
    while done < steps:
        _, _, _, _, info = env.step(pick(masks, rng))
        masks = info["action_mask"]
        done += n
    return done / (time.perf_counter() - start)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000, help="environment steps per measurement")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2, help="VectorEnv threads (second column)")
    ap.add_argument("--task", default="multi_task", choices=rbs.TASKS)
    args = ap.parse_args()
    library = rbs.Shield((ROOT / "examples" / "rules" / "highway.rules").read_text())
    print(f"{args.task}, {args.steps} steps per measurement, best of {args.rounds} rounds")
    print(f"{'shield':8} {'N':>4} {'N x Env':>12} {'VectorEnv':>12} {'threads=' + str(args.threads):>12}"
          f" {'ratio':>7} {'ratio, thr':>10}")
    for name, shield in (("library", library), ("none", None)):
        for n in (1, 8, 64):
            best = {"envs": 0.0, "vector": 0.0, "threads": 0.0}
            for r in range(args.rounds):
                best["envs"] = max(best["envs"], run_envs(args.task, n, args.steps, shield, 0, 10 + r))
                best["vector"] = max(best["vector"], run_vector(args.task, n, args.steps, shield, 0, 10 + r))
                best["threads"] = max(best["threads"],
                                      run_vector(args.task, n, args.steps, shield, args.threads, 10 + r))
            print(f"{name:8} {n:4} {best['envs']:12.0f} {best['vector']:12.0f} "
                  f"{best['threads']:12.0f} {best['vector'] / best['envs']:7.1f} "
                  f"{best['threads'] / best['envs']:10.1f}")


if __name__ == "__main__":
    main()
