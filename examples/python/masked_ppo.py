#!/usr/bin/env python3
"""A short CleanRL-style PPO with invalid-action masking (Huang and Ontanon 2020), in NumPy:
the policy's logits of the actions the shield forbids are set to -inf before sampling and in
the update (shield.allowed on the whole rollout batch at once), as PPO-RS does (paper eq. 3).

The policy and value are linear in the normalized observation, which keeps the gradients
explicit and the example short; it learns to drive faster on the highway task within a few
thousand steps. PyTorch users mask the same way: logits.masked_fill(~torch.from_numpy(allowed),
-inf).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/masked_ppo.py [--steps 4096]
"""
import argparse
import pathlib

import numpy as np

import rbs

LIBRARY = pathlib.Path(__file__).resolve().parents[1] / "rules" / "highway.rules"


def masked_softmax(logits, allowed):
    z = np.where(allowed, logits, -np.inf)
    z = z - z.max(axis=-1, keepdims=True)
    p = np.exp(z)
    return p / p.sum(axis=-1, keepdims=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="highway", choices=rbs.TASKS)
    ap.add_argument("--steps", type=int, default=4096)
    ap.add_argument("--rollout", type=int, default=512)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--lr", type=float, default=0.01)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    shield = rbs.Shield(LIBRARY.read_text(), file=str(LIBRARY))
    env = rbs.Env(args.task, seed=args.seed)
    scale = np.maximum(np.abs(env.observation_space.low), np.abs(env.observation_space.high))
    scale = np.where(scale > 0, scale, 1.0) / 4.0
    dim, n_act = len(rbs.FEATURE_NAMES) + 1, len(rbs.ACTION_NAMES)
    W = np.zeros((dim, n_act))   # policy
    V = np.zeros(dim)            # value
    gamma, lam, clip, epochs, minibatch = 0.99, 0.95, 0.2, 4, 128

    obs, info = env.reset()
    episode_return, returns, crashes, forbidden_taken, done_steps = 0.0, [], 0, 0, 0
    while done_steps < args.steps:
        T = args.rollout
        X = np.zeros((T, dim)); raw = np.zeros((T, dim - 1)); A = np.zeros(T, dtype=int)
        R = np.zeros(T); D = np.zeros(T); LP = np.zeros(T); valid = np.zeros((T, n_act), bool)
        for t in range(T):
            raw[t] = obs
            X[t] = np.append(obs / scale, 1.0)
            valid[t] = info["valid_actions"]
            allowed = shield.allowed(obs) & valid[t]
            if not allowed.any():          # the shield leaves nothing: the valid actions
                allowed = valid[t]
            p = masked_softmax(X[t] @ W, allowed)
            A[t] = rng.choice(n_act, p=p)
            LP[t] = np.log(p[A[t]])
            forbidden_taken += not shield.allowed(obs)[A[t]] and shield.allowed(obs).any()
            obs, R[t], term, trunc, info = env.step(int(A[t]))
            crashes += info["crashed"]
            episode_return += R[t]
            D[t] = term or trunc
            if D[t]:
                returns.append(episode_return)
                episode_return = 0.0
                obs, info = env.reset()
        done_steps += T
        # The shield's masks of the whole rollout in one call.
        allowed = shield.allowed(raw) & valid
        allowed[~allowed.any(axis=1)] = valid[~allowed.any(axis=1)]
        values = X @ V
        last = np.append(obs / scale, 1.0) @ V
        adv = np.zeros(T); gae = 0.0
        for t in reversed(range(T)):
            nxt = last if t == T - 1 else values[t + 1]
            delta = R[t] + gamma * nxt * (1 - D[t]) - values[t]
            gae = delta + gamma * lam * (1 - D[t]) * gae
            adv[t] = gae
        target = adv + values
        for _ in range(epochs):
            order = rng.permutation(T)
            for start in range(0, T, minibatch):
                b = order[start:start + minibatch]
                a_n = (adv[b] - adv[b].mean()) / (adv[b].std() + 1e-8)
                p = masked_softmax(X[b] @ W, allowed[b])
                ratio = np.exp(np.log(p[np.arange(len(b)), A[b]]) - LP[b])
                # d/dlogits of min(ratio*a, clip(ratio)*a): zero where the clipped term binds.
                active = ~(((ratio > 1 + clip) & (a_n > 0)) | ((ratio < 1 - clip) & (a_n < 0)))
                g = -p
                g[np.arange(len(b)), A[b]] += 1.0          # dlogp/dlogits (masked: p = 0)
                g *= (active * a_n * ratio)[:, None]
                W += args.lr * X[b].T @ g / len(b)
                V += args.lr * X[b].T @ (target[b] - X[b] @ V) / len(b)
        recent = np.mean(returns[-10:]) if returns else float("nan")
        print(f"steps {done_steps:6d}  episodes {len(returns):4d}  mean return (last 10) "
              f"{recent:7.2f}  crashes {crashes}")
    print(f"done: {len(returns)} episodes, {crashes} crashes, "
          f"{forbidden_taken} actions taken that the shield forbade")
    return 0 if forbidden_taken == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
