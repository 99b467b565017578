"""The examples of examples/python/ run and do what they say."""
import os
import subprocess
import sys

import pytest

from conftest import SOURCE_DIR

EXAMPLES = SOURCE_DIR / "examples" / "python"


def run(script, *args, cwd):
    p = subprocess.run([sys.executable, str(EXAMPLES / script)] + list(args), cwd=cwd,
                       capture_output=True, text=True, timeout=240, env=dict(os.environ))
    assert p.returncode == 0, (p.stdout, p.stderr)
    return p.stdout


def test_random_agent_with_the_shield(tmp_path):
    out = run("random_agent.py", "--episodes", "3", "--task", "highway", cwd=tmp_path)
    lines = out.splitlines()
    assert lines[0].startswith("3 episodes of highway")
    plain = int(lines[1].split(":")[1].split()[0])
    shielded = int(lines[2].split(":")[1].split()[0])
    assert shielded <= plain


def test_masked_ppo_never_takes_a_forbidden_action(tmp_path):
    out = run("masked_ppo.py", "--steps", "1024", "--rollout", "512", cwd=tmp_path)
    assert "steps   1024" in out
    assert out.rstrip().endswith("0 actions taken that the shield forbade")


def test_submit_rule_prints_the_report(tmp_path):
    out = run("submit_rule.py", "--db", "r.db", "--add", cwd=tmp_path)
    assert out.startswith("close_ahead.faster (forbid faster): accept\n")
    assert "  vacuous " in out and "1 active rules in r.db" in out
    out = run("submit_rule.py", "--db", "r.db", cwd=tmp_path)
    assert out.startswith("close_ahead.faster (forbid faster): reject\n")
    assert "reason: duplicate" in out


def test_torch_masked_ppo_learns_rules_from_its_crashes(tmp_path):
    pytest.importorskip("torch")
    out = run("torch_masked_ppo.py", "--steps", "8192", "--envs", "4", "--db", "r.db",
              cwd=tmp_path)
    lines = out.splitlines()
    assert lines[0].startswith("multi_task, 8192 steps, ") and "analyst library" in lines[0]
    first, last = (float(x.split()[0]) for x in lines[1].split("fifth ")[1:])
    assert lines[1].startswith("crash rate: first fifth ") and last < first
    added = int(lines[3].split(": ")[1])
    assert added > 0 and len(lines) == 5 + added
    assert lines[-1] == "0 actions taken that the shield forbade"
    import rbs
    assert len(rbs.RuleBase(tmp_path / "r.db").rules()) == added
