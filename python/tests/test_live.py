"""rbs.Env(rule_base=..., analyst=...): a live rule base in the environment. Crashes become
incidents, the analyst's rules are verified and mask from the next episode on, rules another
process commits are in force at the next step, and a Python callable can be the analyst."""
import gc

import numpy as np
import pytest

import rbs
from conftest import run_rbs

FASTER = rbs.ACTION_NAMES.index("faster")


def drive(env, seed, actions=None):
    """One episode from `seed`: `actions` in order, else faster whenever allowed (the first
    allowed action otherwise). Returns (actions taken, infos after each reset/step)."""
    obs, info = env.reset(seed=seed)
    taken, infos = [], [info]
    for t in range(500):
        if actions is not None and t == len(actions):
            break
        m = info["action_mask"]
        a = actions[t] if actions is not None else (
            FASTER if m[FASTER] else int(np.flatnonzero(m)[0]))
        taken.append(a)
        obs, _, term, trunc, info = env.step(a)
        infos.append(info)
        if term or trunc:
            break
    return taken, infos


def test_a_crash_with_the_library_analyst_adds_a_rule_that_forbids_it_next_time(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    env = rbs.Env("highway", seed=3, rule_base=base, analyst="library",
                  analyst_log=tmp_path)
    assert len(env.shield) == 0
    actions, infos = drive(env, 3)
    last = infos[-1]
    assert last["crashed"] and actions[-1] == FASTER
    incident = last["incident"]
    assert incident["id"] == 1 and incident["class"] == "rear_end"
    added = [r["name"] for r in last["rules_added"]]
    assert "rear_end.faster" in added
    assert all(r["verdict"] in ("accept", "forced") for r in last["rules_added"])
    # The rules are in the base and in the Env's shield; the same episode again: at the root
    # cause step the action that crashed is no longer allowed.
    assert set(added) <= {r["name"] for r in base.rules()} and len(env.shield) == len(added)
    k = incident["root_cause_step"]
    _, again = drive(env, 3, actions[:k])
    assert not again[-1]["action_mask"][actions[k]]
    assert (tmp_path / "mae.log").exists() and env.analyst_log == str(tmp_path / "mae.log")
    # The incident is stored as `rbs incident` shows it, and replays.
    stored = base.incident(incident["id"])
    assert stored["task"] == "highway" and stored["seed"] == 3
    assert stored["actions"] == [rbs.ACTION_NAMES[a] for a in actions]
    assert base.replay(incident["id"])["reproduced"]


def test_a_rule_committed_by_another_process_is_in_force_at_the_next_step(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    env = rbs.Env("highway", seed=1, rule_base=base)
    obs, info = env.reset()
    assert info["action_mask"][FASTER]
    (tmp_path / "f.rules").write_text("rule no_faster: forbid faster when ego.vx > -100\n")
    run_rbs(["rule", "add", "f.rules", "--db", "r.db", "--force"], tmp_path, expect=0)
    obs, _, _, _, info = env.step(rbs.ACTION_NAMES.index("idle"))
    assert not info["action_mask"][FASTER] and not env.action_masks()[FASTER]
    assert env.shield.rules == ["no_faster"]


def test_incidents_without_an_analyst_and_the_safe_log(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    env = rbs.Env("highway", seed=3, rule_base=base)
    _, infos = drive(env, 3)
    assert infos[-1]["crashed"] and infos[-1]["incident"]["id"] == 1
    assert infos[-1]["rules_added"] == [] and base.rules() == []
    drive(env, 4, [rbs.ACTION_NAMES.index("slower")] * 20)  # abandoned by the next reset
    env.reset(seed=5)
    del env
    gc.collect()
    assert [i["id"] for i in base.incidents()] == [1]
    stats = base.log_stats()
    assert stats["tasks"][0]["task"] == "highway" and stats["tasks"][0]["stored"] > 0


def test_a_python_callable_is_the_analyst_and_its_rules_are_verified(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    seen = []

    def analyst(incident):
        seen.append(incident)
        if len(seen) == 1:
            return ("rule py.fast: forbid faster when ego.vx > 0\n  class rear_end\n"
                    "rule py.empty: forbid idle when ego.vx > 5 and ego.vx < 3\n")
        return None

    env = rbs.Env("highway", seed=3, rule_base=base, analyst=analyst)
    actions, infos = drive(env, 3)
    inc = seen[0]
    assert inc["id"] == infos[-1]["incident"]["id"] == 1
    assert inc["task"] == "highway" and inc["seed"] == 3 and inc["step"] == len(actions)
    assert inc["observations"].shape == (len(actions), len(rbs.FEATURE_NAMES))
    assert inc["actions"] == [rbs.ACTION_NAMES[a] for a in actions]
    assert [r["name"] for r in infos[-1]["rules_added"]] == ["py.fast"]
    assert [(r["name"], r["verdict"]) for r in infos[-1]["rules_not_added"]] == \
        [("py.empty", "reject")]
    assert [r["name"] for r in base.rules()] == ["py.fast"]
    _, again = drive(env, 3, [])
    assert not again[0]["action_mask"][FASTER]


@pytest.mark.parametrize("answer, error, message", [
    ("rule bad: forbid faster when ego.nope > 1\n", rbs.RuleError, "<analyst, incident 1>:1:"),
    (5, rbs.InputError, "the analyst must return rule text (a str) or None, got 5"),
])
def test_a_bad_analyst_answer_is_an_error_at_the_crash(tmp_path, answer, error, message):
    env = rbs.Env("highway", seed=3, rule_base=tmp_path / "r.db", analyst=lambda i: answer)
    with pytest.raises(error) as e:
        drive(env, 3)
    assert message in str(e.value)
    with pytest.raises(rbs.InputError, match="the episode has ended"):
        env.step(1)
    env.reset(seed=3)  # the Env is usable again


@pytest.mark.parametrize("kwargs, message", [
    ({"analyst": "library"}, "an analyst needs a rule_base"),
    ({"rule_base": "DB", "analyst": "oracle"}, 'analyst must be None, "library", "synth", '
                                              '"library+synth" or a callable; got "oracle"'),
    ({"rule_base": "DB", "analyst": 3}, "or a callable; got 3"),
    ({"rule_base": "DB", "config": {"lanes_count": 3}}, "it takes no config or scene"),
    ({"rule_base": "DB", "shield": "SHIELD"}, "give shield or rule_base, not both"),
    ({"rule_base": 7}, "rule_base must be an rbs.RuleBase or a path, got 7"),
    ({"rule_base": "DB", "verify_timeout_ms": 5}, "verify_timeout_ms must be an integer in"),
])
def test_bad_live_arguments(tmp_path, kwargs, message):
    kwargs = {k: (str(tmp_path / "r.db") if v == "DB" else
                  rbs.Shield("rule a: forbid idle when ego.vx > 30\n") if v == "SHIELD" else v)
              for k, v in kwargs.items()}
    with pytest.raises(rbs.InputError) as e:
        rbs.Env("highway", seed=1, **kwargs)
    assert message in str(e.value)
