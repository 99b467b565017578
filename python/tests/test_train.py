"""rbs.train: the run of `rbs train` from Python (same files, bit for bit), its summary, its
progress, Ctrl-C, and its argument errors; rbs.__version__."""
import os
import signal
import subprocess
import sys
import textwrap

import pytest

import rbs
from conftest import SOURCE_DIR, run_rbs


def test_version_is_the_one_rbs_prints(tmp_path):
    _, out, _ = run_rbs(["--version"], tmp_path, expect=0)
    assert out.splitlines()[0] == f"rbs {rbs.__version__}"
    assert rbs.versions() == dict(line.split(" ", 1) for line in out.splitlines())


def test_train_gives_the_files_of_rbs_train_bit_for_bit(tmp_path):
    # ppo-rs with the library analyst at 20k steps: episodes.csv and policy.bin are identical.
    args = ["--algo", "ppo-rs", "--env", "multi_task", "--steps", "20000", "--seed", "7",
            "--mae", "library", "--quiet"]
    run_rbs(["train"] + args + ["--out", "cli"], tmp_path, expect=0)
    summary = rbs.train(algo="ppo-rs", env="multi_task", steps=20000, seed=7, mae="library",
                        out=tmp_path / "py")
    for f in ("episodes.csv", "policy.bin", "config.txt"):
        assert (tmp_path / "cli" / f).read_bytes() == (tmp_path / "py" / f).read_bytes(), f
    # The summary is run.txt's fields, numbers as numbers.
    run_txt = dict(line.split(" = ", 1) for line in
                   (tmp_path / "cli" / "run.txt").read_text().splitlines())
    assert set(summary) == set(run_txt) | {"out"}
    assert summary["steps"] == int(run_txt["steps"]) == 19968  # whole PPO batches
    assert summary["episodes"] == int(run_txt["episodes"])
    assert summary["rules.active"] == int(run_txt["rules.active"]) > 0
    assert summary["incidents"] == int(run_txt["incidents"]) > 0
    assert isinstance(summary["crash_rate.last_fifth"], float)
    assert summary["command"].startswith("rbs.train(algo='ppo-rs'")
    # The rule base was written and holds the run's rules and incidents.
    base = rbs.RuleBase(tmp_path / "py" / "rbs.db")
    assert len(base.rules()) == summary["rules.active"]
    assert len(base.incidents()) == summary["incidents"]


def test_progress_config_dict_and_several_agents(tmp_path):
    seen = []
    summary = rbs.train(algo="ppo", env="highway", steps=1024, seed=2, envs=2,
                        config={"num_steps": 128, "learning_rate": 1e-3, "anneal_lr": False},
                        out=tmp_path / "one", progress=seen.append)
    assert [p["steps"] for p in seen] == [256, 512, 768, 1024]
    assert seen[-1]["last"] and seen[-1]["total_steps"] == 1024
    config = (tmp_path / "one" / "config.txt").read_text()
    assert "learning_rate = 0.001" in config and "anneal_lr = false" in config
    assert summary["steps"] == 1024 and "stopped" not in summary
    multi = rbs.train(algo="ppo-rs", env="highway", steps=1024, seed=2, mae="none", agents=2,
                      shield="shared", out=tmp_path / "two")
    assert multi["mode"] == "shared" and [a["seed"] for a in multi["agents"]] == [2, 3]
    assert (tmp_path / "two" / "agents.csv").exists()
    assert (tmp_path / "two" / "rbs.db").exists()


def test_an_exception_in_progress_stops_the_run_with_its_files(tmp_path):
    class Enough(Exception):
        pass

    def stop(p):
        if p["steps"] >= 1024:
            raise Enough()

    with pytest.raises(Enough):
        rbs.train(algo="ppo", env="highway", steps=10**6, seed=1, out=tmp_path, progress=stop)
    summary = rbs._train.read_run(str(tmp_path))
    # The run stops at an iteration after the one that raised (the callable runs while the
    # next iteration trains).
    assert summary["stopped"] is True and 1024 <= summary["steps"] < 10**6
    assert (tmp_path / "policy.bin").exists()


def test_ctrl_c_stops_the_run_cleanly(tmp_path):
    script = textwrap.dedent("""
        import sys, rbs
        def tick(p):
            print("step", p["steps"], flush=True)
        rbs.train(algo="ppo", env="highway", steps=10**7, seed=1, out=sys.argv[1],
                  progress=tick)
    """)
    p = subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "run")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=dict(os.environ))
    assert p.stdout.readline().startswith("step ")
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode != 0 and "KeyboardInterrupt" in err
    run = (tmp_path / "run" / "run.txt").read_text()
    assert "stopped = true" in run
    steps = int(next(l for l in run.splitlines() if l.startswith("steps = ")).split(" = ")[1])
    assert 0 < steps < 10**7


@pytest.mark.parametrize("kwargs, message", [
    ({"algo": "ppo-xx"}, "algo must be one of ppo, ppo-rs"),
    ({"env": "highwy"}, "env must be one of multi_task"),
    ({"steps": -3}, "steps must be an integer in [1, "),
    ({"steps": 2.5}, "steps must be an integer"),
    ({"seed": -1}, "seed must be an integer in [0, "),
    ({"mae": "oracle"}, "mae must be one of library, synth, library+synth, none; got 'oracle'"),
    ({"mae": "human"}, "mae='human' reads rules from the terminal"),
    ({"agents": 0}, "agents must be an integer in [1, 256], got 0"),
    ({"shield": "pooled"}, "shield must be one of shared, individual; got 'pooled'"),
    ({"config": {"learning_rat": 1}}, "config: "),
    ({"config": {"num_steps": "x\ny"}}, "config['num_steps'] must be one line"),
    ({"progress": 3}, "progress must be a callable or None, got 3"),
])
def test_bad_arguments_name_the_value_and_write_nothing(tmp_path, kwargs, message):
    args = {"algo": "ppo", "env": "highway", "steps": 512, "out": tmp_path / "out"}
    args.update(kwargs)
    with pytest.raises(rbs.InputError) as e:
        rbs.train(**args)
    assert message in str(e.value) and "\n" not in str(e.value)
    assert not (tmp_path / "out").exists()


def test_a_python_analyst_in_training(tmp_path):
    # A callable analyst's rules are verified, nothing forced: a rule that forbids every
    # logged safe `faster` step and not the incident's action is not added.
    seen = []

    def blunt(incident):
        seen.append(incident["id"])
        if len(seen) == 1:
            return "rule py.fast: forbid faster when ego.vx > 0\n  class rear_end\n"
        return None

    summary = rbs.train(algo="ppo-rs", env="highway", steps=2048, seed=3, mae=blunt,
                        out=tmp_path / "blunt")
    assert seen and seen == list(range(1, len(seen) + 1))
    assert summary["incidents"] == len(seen)
    assert summary["rules.accepted"] == 0 and summary["rules.not_accepted"] == 1
    assert rbs.RuleBase(tmp_path / "blunt" / "rbs.db").rules() == []

    # One that proposes the synthesized rule of `rbs incident explain` gets rules in.
    def explained(incident):
        e = rbs.RuleBase(tmp_path / "synth" / "rbs.db").explain(incident["id"])
        return e["rule"]["text"] if e["rule"] and e["rule"]["found"] else None

    summary = rbs.train(algo="ppo-rs", env="highway", steps=2048, seed=3, mae=explained,
                        out=tmp_path / "synth")
    rules = rbs.RuleBase(tmp_path / "synth" / "rbs.db").rules()
    assert summary["rules.accepted"] == len(rules) > 0
    assert all(r["author"] == "python analyst" for r in rules)

    def broken(incident):
        raise RuntimeError("analyst failed")

    with pytest.raises(RuntimeError, match="analyst failed"):
        rbs.train(algo="ppo-rs", env="highway", steps=2048, seed=3, mae=broken,
                  out=tmp_path / "broken")
