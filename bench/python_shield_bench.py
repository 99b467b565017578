#!/usr/bin/env python3
"""shield.allowed on a batch against the C++ evaluation per observation (issue 14: at most 2x
for N = 1024).

Observations: the real workload (N states of random-policy multi_task episodes) and uniform
ones over the schema's ranges; rules: the expert library (examples/rules/highway.rules). The C++
reference is ShieldEvaluator::Forbidden in a C++ loop over the same rows (Shield._time_cpp), the
cost rulebase_bench measures; the Python figure is one shield.allowed(batch) call, float64 and
float32 input, including the conversion to a bool array. The three are measured in alternation,
--rounds times, and each keeps its fastest round: on a shared machine the load changes between
rounds, and measuring one after the other would compare different loads.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_shield_bench.py [--n 1024]
"""
import argparse
import pathlib
import sys
import time

import numpy as np

import rbs

ROOT = pathlib.Path(__file__).resolve().parents[1]


def episode_states(n, seed):
    rng = np.random.default_rng(seed)
    env = rbs.Env("multi_task", seed=seed)
    obs, _ = env.reset()
    rows = []
    while len(rows) < n:
        rows.append(obs.astype(np.float64))
        obs, _, term, trunc, _ = env.step(int(rng.integers(0, 5)))
        if term or trunc:
            obs, _ = env.reset()
    return np.array(rows)


def uniform_states(n, seed):
    rng = np.random.default_rng(seed)
    lo, hi = np.array(rbs.FEATURE_LOW), np.array(rbs.FEATURE_HIGH)
    x = lo + (hi - lo) * rng.random((n, len(lo)))
    return np.clip(np.round(x) * (hi - lo <= 1) + x * (hi - lo > 1), lo, hi)


def once(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--rounds", type=int, default=100)
    ap.add_argument("--rules", default=str(ROOT / "examples" / "rules" / "highway.rules"))
    args = ap.parse_args()
    shield = rbs.Shield(pathlib.Path(args.rules).read_text(), file=args.rules)
    print(f"shield: {len(shield)} rules ({args.rules}); N = {args.n}; fastest of {args.rounds} rounds")
    print(f"{'workload':22} {'C++ ns/obs':>11} {'allowed f64':>12} {'ratio':>6} "
          f"{'allowed f32':>12} {'ratio':>6}")
    worst = 0.0
    for name, obs in [("multi_task episodes", episode_states(args.n, 1)),
                      ("uniform in ranges", uniform_states(args.n, 2))]:
        obs32 = obs.astype(np.float32)
        cpp = f64 = f32 = float("inf")
        for _ in range(args.rounds):
            cpp = min(cpp, shield._time_cpp(obs, repeats=1))
            f64 = min(f64, once(lambda: shield.allowed(obs)) / len(obs))
            f32 = min(f32, once(lambda: shield.allowed(obs32)) / len(obs))
        worst = max(worst, f64 / cpp, f32 / cpp)
        print(f"{name:22} {cpp * 1e9:11.1f} {f64 * 1e9:12.1f} {f64 / cpp:6.2f} "
              f"{f32 * 1e9:12.1f} {f32 / cpp:6.2f}")
    print(f"worst ratio {worst:.2f} (target <= 2)")
    return 0 if worst <= 2.0 else 1


if __name__ == "__main__":
    sys.exit(main())
