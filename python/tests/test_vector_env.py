"""rbs.VectorEnv: n worlds per C++ call, equal to n rbs.Env stepped one by one (same seeds, same
masks), the same with threads, same-step auto-reset, a shared live rule base, and bad input."""
import numpy as np
import pytest

import rbs
from conftest import LIBRARY

FASTER = rbs.ACTION_NAMES.index("faster")


def pick(masks, rng):
    return (rng.random(masks.shape) * masks).argmax(axis=1)


@pytest.mark.parametrize("threads", [0, 3])
def test_equals_n_single_envs_with_the_documented_seeds(threads):
    n, seed, steps = 3, 11, 120
    shield = rbs.Shield(LIBRARY.read_text())
    vec = rbs.VectorEnv("multi_task", n, seed=seed, shield=shield, threads=threads)
    singles = [rbs.Env("multi_task", shield=shield) for _ in range(n)]
    next_seed = [seed + i for i in range(n)]
    obs, info = vec.reset()
    ref = []
    for i, e in enumerate(singles):
        ref.append(e.reset(seed=next_seed[i]))
        next_seed[i] += n
    assert np.array_equal(obs, np.array([o for o, _ in ref]))
    assert np.array_equal(info["action_mask"], np.array([i["action_mask"] for _, i in ref]))
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(steps):
        actions = pick(info["action_mask"], rng)
        obs, reward, term, trunc, info = vec.step(actions)
        for i, e in enumerate(singles):
            o, r, te, tr, inf = e.step(int(actions[i]))
            assert r == reward[i] and te == term[i] and tr == trunc[i]
            assert inf["crashed"] == info["crashed"][i]
            if te or tr:
                ended += 1
                assert info["_final_observation"][i]
                assert np.array_equal(info["final_observation"][i], o)
                o, inf = e.reset(seed=next_seed[i])
                next_seed[i] += n
            assert np.array_equal(obs[i], o)
            assert np.array_equal(info["action_mask"][i], inf["action_mask"])
            assert info["task"][i] == inf["task"]
    assert ended > 0
    assert np.array_equal(vec.action_masks(), info["action_mask"])


def test_episode_return_and_length_of_ended_episodes():
    vec = rbs.VectorEnv("highway", 2, seed=3)
    vec.reset()
    total, length = np.zeros(2), np.zeros(2, dtype=int)
    for _ in range(40):
        _, reward, term, trunc, info = vec.step(np.full(2, FASTER))
        total += reward
        length += 1
        for i in np.flatnonzero(term | trunc):
            assert info["episode_length"][i] == length[i]
            assert info["episode_return"][i] == pytest.approx(total[i])
            total[i], length[i] = 0, 0


def test_a_shared_live_rule_base_learns_from_every_environment(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    vec = rbs.VectorEnv("highway", 4, seed=3, rule_base=base, analyst="library",
                        analyst_log=tmp_path)
    _, info = vec.reset()
    incidents = []
    for _ in range(30):
        masks = info["action_mask"]
        actions = np.where(masks[:, FASTER], FASTER, masks.argmax(axis=1))
        _, _, _, _, info = vec.step(actions)
        incidents += info["incidents"]
    assert incidents and all(d["env"] in range(4) for d in incidents)
    assert [d["incident"]["id"] for d in incidents] == list(range(1, len(incidents) + 1))
    added = {r["name"] for d in incidents for r in d["rules_added"]}
    assert "rear_end.faster" in added
    assert added == {r["name"] for r in base.rules()} and len(vec.shield) == len(added)
    assert len(base.incidents()) == len(incidents)


@pytest.mark.parametrize("make, message", [
    (lambda: rbs.VectorEnv("highway", 0), "n must be an integer in [1, 65536], got 0"),
    (lambda: rbs.VectorEnv("highway", 2, threads=-1), "threads must be an integer in [0, 256]"),
    (lambda: rbs.VectorEnv("hiway", 2), 'task must be one of multi_task'),
    (lambda: rbs.VectorEnv("highway", 2, analyst="library"), "an analyst needs a rule_base"),
])
def test_bad_construction(make, message):
    with pytest.raises(rbs.InputError) as e:
        make()
    assert message in str(e.value)


@pytest.mark.parametrize("actions, message", [
    ([1, 2, 3], "actions must be integers of shape (2,), got [1, 2, 3]"),
    ([1.5, 2], "actions must be integers of shape (2,)"),
    ([1, 7], "actions[1] must be in [0, 4], got 7"),
    ([-1, 0], "actions[0] must be in [0, 4], got -1"),
])
def test_bad_actions(actions, message):
    vec = rbs.VectorEnv("highway", 2, seed=1)
    with pytest.raises(rbs.InputError, match="call reset"):
        vec.step([0, 0])
    vec.reset()
    with pytest.raises(rbs.InputError) as e:
        vec.step(actions)
    assert message in str(e.value)


def test_a_failing_python_analyst_leaves_the_environments_usable(tmp_path):
    calls = []

    def broken(incident):
        calls.append(incident["id"])
        if len(calls) == 1:
            raise RuntimeError("analyst failed")
        return None

    vec = rbs.VectorEnv("highway", 4, seed=3, rule_base=tmp_path / "r.db", analyst=broken)
    vec.reset()
    with pytest.raises(RuntimeError, match="analyst failed"):
        for _ in range(30):
            vec.step(np.full(4, FASTER))
    crashes = 0
    for _ in range(30):  # the ended episodes were reset; stepping goes on
        _, _, _, _, info = vec.step(np.full(4, FASTER))
        crashes += len(info["incidents"])
    assert crashes > 0 and len(calls) > crashes
    # Every crash was stored, the failed analysis's too.
    assert len(vec.rule_base.incidents()) == len(calls)
