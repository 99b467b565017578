"""rbs.RuleBase: check, add, rules, audit, import_log, log_stats, retire, shield: each equal to
what the `rbs` command prints with --json on the same database."""
import json

import numpy as np
import pytest

import rbs
from conftest import run_rbs

FAST = "rule fast: forbid faster when ego.vx > 39\n"
SLOW = "rule slow: forbid slower when ego.vx < -39\n"
VACUOUS = "rule vac: forbid slower when ego.vx > 5 and ego.vx < 3\n"
T = ["--timeout-ms", "2000"]


def untimed(doc):
    """The report without its timings (the "ms" of each check differ between two runs)."""
    if isinstance(doc, dict):
        return {k: untimed(v) for k, v in doc.items() if k != "ms"}
    if isinstance(doc, list):
        return [untimed(v) for v in doc]
    return doc


def cli_json(args, cwd, expect=None):
    _, out, _ = run_rbs(args + ["--json"], cwd, expect=expect)
    return json.loads(out)


def test_creates_the_database(tmp_path):
    base = rbs.RuleBase(tmp_path / "new.db")
    assert (tmp_path / "new.db").exists() and base.path == str(tmp_path / "new.db")
    assert base.rules() == [] == cli_json(["rule", "list", "--db", "new.db"], tmp_path, expect=0)


def test_check_equals_rbs_rule_check_and_changes_nothing(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    (tmp_path / "a.rules").write_text(FAST + VACUOUS)
    report = base.check(FAST + VACUOUS, file="a.rules", timeout_ms=2000)
    cli = cli_json(["rule", "check", "a.rules", "--db", "r.db"] + T, tmp_path, expect=1)
    assert untimed(report) == untimed(cli)
    assert any("ms" in c for c in cli["rules"][0]["checks"].values())
    verdicts = {r["name"]: r["verdict"] for r in report["rules"]}
    assert verdicts["fast"] == "accept" and verdicts["vac"] != "accept"
    assert base.rules() == []


def test_add_commits_what_the_verdicts_allow_and_rules_lists_them(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    report = base.add(FAST + VACUOUS, timeout_ms=2000)
    assert [r["verdict"] == "accept" for r in report["rules"]] == [True, False]
    names = [r["name"] for r in base.rules()]
    assert names == ["fast"]
    assert base.rules() == cli_json(["rule", "list", "--db", "r.db"], tmp_path, expect=0)
    # force also commits the vacuous one; the same rule again is a duplicate.
    base.add(VACUOUS, force=True, author="tester", timeout_ms=2000)
    assert sorted(r["name"] for r in base.rules()) == ["fast", "vac"]
    assert [r["author"] for r in base.rules() if r["name"] == "vac"] == ["tester"]
    again = base.add(FAST, force=True, timeout_ms=2000)
    assert again["rules"][0]["verdict"] == "reject"
    assert "duplicate" in again["rules"][0]["reasons"][0]
    assert len(base.rules()) == 2
    base.retire("vac", "vacuous")
    assert [r["name"] for r in base.rules()] == ["fast"]
    everything = base.rules(all=True)
    assert [r.get("retired_why") for r in everything if r["name"] == "vac"] == ["vacuous"]
    assert everything == cli_json(["rule", "list", "--all", "--db", "r.db"], tmp_path, expect=0)


def test_shield_is_compiled_from_the_active_rules(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    base.add(FAST + SLOW, timeout_ms=2000)
    shield = base.shield()
    assert sorted(shield.rules) == ["fast", "slow"]
    obs = np.zeros((2, 88))
    obs[:, 0] = 1.0
    obs[:, 5] = 1.0
    obs[0, 3] = 39.5
    obs[1, 3] = -39.5
    obs[1, 5] = -1.0  # heading back: the ego moves forward (the `forward` invariant)
    obs[:, 82] = 1.0  # task_highway (exactly one task flag is 1)
    assert shield.allowed(obs).tolist() == [[True, True, True, False, True],
                                            [True, True, True, True, False]]


def test_audit_equals_rbs_audit(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    base.add(FAST + SLOW, timeout_ms=2000)
    audit = base.audit()
    code, out, _ = run_rbs(["audit", "--db", "r.db", "--json"], tmp_path)
    assert code in (0, 1)
    assert untimed(audit) == untimed(json.loads(out))
    assert sorted(r["name"] for r in audit["rules"]) == ["fast", "slow"]


def log_rows():
    names = rbs.FEATURE_NAMES
    return {"action": ["faster", "faster", "idle"], "task": ["highway", "highway", "merge"],
            names[0]: [1, 1, 1], names[5]: [1.0, 1.0, 1.0], names[3]: [39.5, 20.0, 10.0]}


def test_import_log_from_a_file_and_from_columns_equals_rbs_log(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    cols = log_rows()
    header = list(cols)
    lines = [",".join(header)] + [",".join(str(cols[h][i]) for h in header) for i in range(3)]
    (tmp_path / "log.csv").write_text("\n".join(lines) + "\n")
    assert base.import_log(tmp_path / "log.csv") == {"highway": {"read": 2, "kept": 2},
                                                     "merge": {"read": 1, "kept": 1}}
    cols["action"] = [3, 3, 1]  # action indices work too
    assert base.import_log(cols, run="columns") == {"highway": {"read": 2, "kept": 2},
                                                    "merge": {"read": 1, "kept": 1}}
    stats = base.log_stats()
    assert stats == cli_json(["log", "stats", "--db", "r.db"], tmp_path, expect=0)
    assert {t["task"]: t["stored"] for t in stats["tasks"]} == {"highway": 4, "merge": 2}
    # The log is false-positive evidence: FAST forbids faster on 2 of the 4 logged fasters.
    report = base.check(FAST, timeout_ms=2000, fp_min_sample=1)
    fp = report["rules"][0]["checks"]["false_positives"]
    assert fp["result"] != "pass"


class FakeFrame:
    """A DataFrame-like object: only to_csv(index=False)."""

    def __init__(self, text):
        self.text = text

    def to_csv(self, index=True):
        assert index is False
        return self.text


def test_audit_watchdog_and_import_log_actions_are_checked_like_the_cli(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    # rbs audit --watchdog-ms takes at least 100: below it every check would end unknown.
    with pytest.raises(rbs.InputError, match=r"^watchdog_ms must be in \[100, 3600000\], got 0$"):
        base.audit(watchdog_ms=0)
    cols = {"action": [True], "ego.present": [1], "ego.vx": [3.0]}
    with pytest.raises(rbs.InputError, match=r"^<columns>:2: column 'action': 'True' is not an "
                                             r"action \(lane_left, idle"):
        base.import_log(cols)
    cols["action"] = [np.int64(3)]  # NumPy integers are indices too, as Python ints
    assert base.import_log(cols) == {"imported": {"read": 1, "kept": 1}}
    cols["action"] = [7]
    with pytest.raises(rbs.InputError, match=r"^<columns>:2: column 'action': '7' is not an action"):
        base.import_log(cols)
    assert base.log_stats()["tasks"][0]["stored"] == 1  # only the good import


def test_import_log_takes_a_dataframe_like(tmp_path):
    base = rbs.RuleBase(tmp_path / "r.db")
    frame = FakeFrame("action,ego.present,ego.vx\nfaster,1,3\nidle,1,4\n")
    assert base.import_log(frame) == {"imported": {"read": 2, "kept": 2}}  # no task column


def test_bad_input_raises_the_commands_messages(tmp_path, monkeypatch):
    base = rbs.RuleBase(tmp_path / "r.db")
    (tmp_path / "bad.csv").write_text("action,ego.vx\nfly,3\n")
    _, _, err = run_rbs(["log", "import", "bad.csv", "--db", "r.db"], tmp_path, expect=2)
    with pytest.raises(rbs.InputError) as e:
        base.import_log(tmp_path / "bad.csv")
    assert str(e.value) == err.strip().replace("error: bad.csv", "error: " + str(tmp_path / "bad.csv"))[7:]
    with pytest.raises(rbs.RuleError) as e:
        base.check("rule a: forbid fastr when ego.vx > 1\n", file="x.rules")
    assert (e.value.file, e.value.line, e.value.column) == ("x.rules", 1, 16)
    with pytest.raises(rbs.InputError, match=r"^<rules> holds no rules"):
        base.add("# nothing\n")
    with pytest.raises(rbs.InputError, match=r"^timeout_ms must be in \[10, 3600000\], got 1$"):
        base.check(FAST, timeout_ms=1)
    with pytest.raises(rbs.InputError, match="no such incident"):
        base.add(FAST, incident=42)
    with pytest.raises(rbs.InputError, match="no rule named|not active|no active rule"):
        base.retire("nope", "why")
    (tmp_path / "foreign.db").write_text("not a database" * 100)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(rbs.InputError) as e:
        rbs.RuleBase("foreign.db")
    _, _, err = run_rbs(["rule", "list", "--db", "foreign.db"], tmp_path, expect=2)
    assert "error: --db: " + str(e.value) == err.strip()
    with pytest.raises(rbs.InputError, match="import_log takes"):
        base.import_log(3)
