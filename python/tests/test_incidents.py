"""RuleBase.incidents / incident / explain / replay: the data of `rbs incident list|show|
explain|replay` on the database of a short ppo-rs run."""
import json

import numpy as np
import pytest

import rbs
from conftest import run_rbs


@pytest.fixture(scope="module")
def run_db(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    rbs.train(algo="ppo-rs", env="highway", steps=4096, seed=5, mae="library", out=out)
    return out


def test_incidents_equal_rbs_incident_list(run_db):
    base = rbs.RuleBase(run_db / "rbs.db")
    mine = base.incidents()
    _, out, _ = run_rbs(["incident", "list", "--db", "rbs.db", "--json"], run_db, expect=0)
    cli = json.loads(out)
    assert len(mine) == len(cli) > 0
    for m, c in zip(mine, cli):
        for key in ("id", "run", "scenario", "episode", "step", "root_cause_step", "class",
                    "leak", "ruleset", "train_step"):
            assert m[key] == c[key], key
        assert m["task"] == "highway"


def test_incident_has_its_trajectory_and_root_cause(run_db):
    base = rbs.RuleBase(run_db / "rbs.db")
    first = base.incidents()[0]
    inc = base.incident(first["id"])
    assert inc["seed"] == first["seed"] and inc["task"] == "highway"
    assert inc["scenario"] == "highway" and inc["step"] == len(inc["actions"])
    assert inc["observations"].shape == (len(inc["actions"]), len(rbs.FEATURE_NAMES))
    assert set(inc["actions"]) <= set(rbs.ACTION_NAMES)
    assert len(inc["forbidden"]) == len(inc["actions"])
    cause = inc["root_cause"]
    _, shown, _ = run_rbs(["incident", "show", str(first["id"]), "--db", "rbs.db"], run_db,
                          expect=0)
    if cause["source"] == "library":
        assert (f"root cause: step {cause['step']}, {cause['action']} forbidden by "
                f"{', '.join(cause['rules'])} (class {cause['class']})") in shown
        assert inc["class"] == cause["class"]
    assert inc["leak"] is None or f"leak: {inc['leak']['text']}" in shown


def test_explain_gives_the_rule_of_rbs_incident_explain(run_db):
    base = rbs.RuleBase(run_db / "rbs.db")
    ids = [i["id"] for i in base.incidents()]
    found = 0
    for n in ids[:6]:
        e = base.explain(n)
        status, out, _ = run_rbs(["incident", "explain", str(n), "--db", "rbs.db"], run_db)
        assert f"root cause: {e['cause']['text']}" in out
        if e["rule"] is not None and e["rule"]["found"]:
            found += 1
            assert status == 0 and out.endswith(e["rule"]["text"])
            assert f"rule {e['rule']['name']} " in e["rule"]["text"]
        else:
            assert status == 1
    assert found > 0


def test_replay_reproduces_the_crash_as_rbs_incident_replay(run_db):
    base = rbs.RuleBase(run_db / "rbs.db")
    n = base.incidents()[-1]["id"]
    r = base.replay(n)
    status, out, _ = run_rbs(["incident", "replay", str(n), "--db", "rbs.db"], run_db)
    assert r["reproduced"] is True and status == 0 and "crash reproduced" in out
    assert r["crash_step"] == r["recorded_step"]


@pytest.mark.parametrize("call, message", [
    (lambda b: b.incident(999), "incident 999: no such incident in "),
    (lambda b: b.replay(0), "incident id must be a positive integer, got 0"),
    (lambda b: b.explain("1"), "incident id must be a positive integer, got '1'"),
    (lambda b: b.explain(1, horizon=0), "horizon must be in [1, 100], got 0"),
    (lambda b: b.incidents(budget=0), "budget must be in [1, 100000000], got 0"),
])
def test_bad_incident_arguments(run_db, call, message):
    with pytest.raises(rbs.InputError) as e:
        call(rbs.RuleBase(run_db / "rbs.db"))
    assert message in str(e.value)
