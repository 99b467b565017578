#!/usr/bin/env python3
"""A CleanRL-style PPO in PyTorch that learns rules from its own crashes: rbs.VectorEnv with a
live rule base and the library analyst. Every crash becomes an incident, the analyst's rules go
through the verifier, and the accepted ones mask the policy's logits from the next step on
(invalid-action masking, Huang and Ontanon 2020; the paper's PPO-RS, eq. 3).

At the end it prints, as `make demo` does, the crash rate of the episodes that ended in the
first and in the last fifth of the steps, and the rules added. --no-rule-base runs the same
agent with the task's valid actions as the only mask, for comparison.

Needs Debian's python3-torch (scripts/install-deps.sh --with-torch).

    PYTHONPATH=build/python /usr/bin/python3 examples/python/torch_masked_ppo.py \\
        [--steps 200000] [--envs 8] [--no-rule-base]
"""
import argparse
import os
import tempfile
import time

import numpy as np
import torch
from torch import nn

import rbs


class Agent(nn.Module):
    """CleanRL's discrete-action agent: two 64-unit tanh layers for the policy and the value,
    orthogonal initialization, on observations scaled by the schema's ranges."""

    def __init__(self, obs_dim, n_actions, scale):
        super().__init__()
        self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32))

        def layer(n_in, n_out, std=np.sqrt(2)):
            linear = nn.Linear(n_in, n_out)
            nn.init.orthogonal_(linear.weight, std)
            nn.init.constant_(linear.bias, 0.0)
            return linear

        self.critic = nn.Sequential(layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                    layer(64, 1, 1.0))
        self.actor = nn.Sequential(layer(obs_dim, 64), nn.Tanh(), layer(64, 64), nn.Tanh(),
                                   layer(64, n_actions, 0.01))

    def value(self, obs):
        return self.critic(obs / self.scale).squeeze(-1)

    def policy(self, obs, mask):
        logits = self.actor(obs / self.scale)
        # A forbidden action gets a logit of -1e8: probability 0, and no gradient through it.
        return torch.distributions.Categorical(logits=logits.masked_fill(~mask, -1e8))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="multi_task", choices=rbs.TASKS)
    ap.add_argument("--steps", type=int, default=200000, help="environment steps in all")
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--num-steps", type=int, default=128, help="rollout steps per env")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--lr", type=float, default=2.5e-4)
    ap.add_argument("--analyst", default="library", choices=["library", "synth", "library+synth"])
    ap.add_argument("--db", default=None, help="the rule database (default: a new temporary one)")
    ap.add_argument("--no-rule-base", action="store_true", help="no shield: valid actions only")
    ap.add_argument("--threads", type=int, default=0, help="VectorEnv stepping threads")
    args = ap.parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)
    gamma, lam, clip, epochs, minibatches = 0.99, 0.95, 0.2, 4, 4
    ent_coef, vf_coef, max_grad_norm = 0.01, 0.5, 0.5

    base = None
    if not args.no_rule_base:
        db = args.db or os.path.join(tempfile.mkdtemp(prefix="rbs-torch-"), "rbs.db")
        base = rbs.RuleBase(db)
    envs = rbs.VectorEnv(args.task, args.envs, seed=args.seed, rule_base=base,
                         analyst=args.analyst if base is not None else None,
                         threads=args.threads)
    space = envs.single_observation_space
    scale = np.maximum(np.abs(space.low), np.abs(space.high))
    scale = np.where(scale > 0, scale, 1.0)
    agent = Agent(space.shape[0], envs.single_action_space.n, scale)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)

    n, T = args.envs, args.num_steps
    iterations = max(1, args.steps // (n * T))
    obs_buf = torch.zeros((T, n, space.shape[0]))
    mask_buf = torch.zeros((T, n, envs.single_action_space.n), dtype=torch.bool)
    act_buf = torch.zeros((T, n), dtype=torch.long)
    logp_buf, rew_buf, done_buf, val_buf = (torch.zeros((T, n)) for _ in range(4))

    obs, info = envs.reset(seed=args.seed)
    obs, mask = torch.as_tensor(obs), torch.as_tensor(info["action_mask"])
    done = torch.zeros(n)
    ended = []        # (step at the episode's end, crashed, return)
    rules_added = []  # (step, rule name, verdict)
    forbidden_taken = 0
    step = 0
    start = time.perf_counter()
    for it in range(iterations):
        for group in optimizer.param_groups:  # CleanRL's annealing
            group["lr"] = (1.0 - it / iterations) * args.lr
        for t in range(T):
            obs_buf[t], mask_buf[t], done_buf[t] = obs, mask, done
            with torch.no_grad():
                dist = agent.policy(obs, mask)
                action = dist.sample()
                logp_buf[t], val_buf[t] = dist.log_prob(action), agent.value(obs)
            act_buf[t] = action
            forbidden_taken += int((~mask.gather(1, action[:, None])).sum())
            obs, reward, term, trunc, info = envs.step(action.numpy())
            step += n
            rew_buf[t] = torch.as_tensor(reward, dtype=torch.float32)
            finished = term | trunc
            done = torch.as_tensor(finished, dtype=torch.float32)
            for i in np.flatnonzero(finished):
                ended.append((step, bool(info["crashed"][i]), float(info["episode_return"][i])))
            for incident in info.get("incidents", []):
                rules_added += [(step, r["name"], r["verdict"]) for r in incident["rules_added"]]
            obs, mask = torch.as_tensor(obs), torch.as_tensor(info["action_mask"])
        # GAE over the rollout (ended episodes were reset in the same step).
        with torch.no_grad():
            next_value = agent.value(obs)
            adv = torch.zeros((T, n))
            gae = torch.zeros(n)
            for t in reversed(range(T)):
                next_nonterminal = 1.0 - (done if t == T - 1 else done_buf[t + 1])
                next_v = next_value if t == T - 1 else val_buf[t + 1]
                delta = rew_buf[t] + gamma * next_v * next_nonterminal - val_buf[t]
                gae = delta + gamma * lam * next_nonterminal * gae
                adv[t] = gae
            returns = adv + val_buf
        b_obs, b_mask = obs_buf.reshape(n * T, -1), mask_buf.reshape(n * T, -1)
        b_act, b_logp = act_buf.reshape(-1), logp_buf.reshape(-1)
        b_adv, b_ret = adv.reshape(-1), returns.reshape(-1)
        size = n * T // minibatches
        for _ in range(epochs):
            order = torch.randperm(n * T)
            for k in range(minibatches):
                idx = order[k * size:(k + 1) * size]
                dist = agent.policy(b_obs[idx], b_mask[idx])
                ratio = (dist.log_prob(b_act[idx]) - b_logp[idx]).exp()
                a = b_adv[idx]
                a = (a - a.mean()) / (a.std() + 1e-8)
                pg_loss = torch.max(-a * ratio, -a * ratio.clamp(1 - clip, 1 + clip)).mean()
                v_loss = 0.5 * ((agent.value(b_obs[idx]) - b_ret[idx]) ** 2).mean()
                loss = pg_loss - ent_coef * dist.entropy().mean() + vf_coef * v_loss
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), max_grad_norm)
                optimizer.step()
    seconds = time.perf_counter() - start

    def fifth(lo, hi):
        eps = [e for e in ended if lo < e[0] <= hi]
        crash = sum(e[1] for e in eps) / len(eps) if eps else 0.0
        ret = sum(e[2] for e in eps) / len(eps) if eps else 0.0
        return len(eps), crash, ret

    first, last = fifth(0, step // 5), fifth(step - step // 5, step)
    print(f"{args.task}, {step} steps, {len(ended)} episodes, {seconds:.1f} s "
          f"({step / seconds:.0f} steps/s), rule base: "
          f"{'none' if base is None else base.path + ', analyst ' + args.analyst}")
    print(f"crash rate: first fifth {first[1]:.3f} ({first[0]} episodes), "
          f"last fifth {last[1]:.3f} ({last[0]} episodes)")
    print(f"mean return: first fifth {first[2]:.2f}, last fifth {last[2]:.2f}")
    print(f"rules added: {len(rules_added)}")
    for at, name, verdict in rules_added:
        print(f"  step {at:7d}  {name} ({verdict})")
    print(f"{forbidden_taken} actions taken that the shield forbade")


if __name__ == "__main__":
    main()
