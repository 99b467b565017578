"""rbs.Shield: allowed() equal to `rbs shield eval --json`, explain(), bad observations."""
import json
import math
import threading

import numpy as np
import pytest

import rbs
from conftest import LIBRARY, random_observations, run_rbs, write_obs_csv


@pytest.fixture(scope="module")
def library_shield():
    return rbs.Shield(LIBRARY.read_text(), file=str(LIBRARY))


@pytest.fixture(scope="module")
def observations():
    return random_observations(10000, seed=14)


def test_allowed_equals_rbs_shield_eval_on_10000_observations(library_shield, observations,
                                                              tmp_path):
    write_obs_csv(tmp_path / "obs.csv", observations)
    _, out, _ = run_rbs(["shield", "eval", tmp_path / "obs.csv", "--rules", LIBRARY, "--json"],
                        tmp_path, expect=0)
    cli = json.loads(out)
    assert len(cli) == 10000
    allowed = library_shield.allowed(observations)
    assert allowed.shape == (10000, 5) and allowed.dtype == np.bool_
    names = rbs.ACTION_NAMES
    python_forbidden = [[names[a] for a in range(5) if not row[a]] for row in allowed]
    assert python_forbidden == [r["forbidden"] for r in cli]
    # The simulated half satisfies every domain invariant; the uniform half almost never does
    # (a one-hot task, unit headings): both refuse it, every action forbidden.
    assert not any("refused" in r for r in cli[:5000])
    assert sum(1 for r in cli[5000:] if r.get("refused", "").startswith("domain invariant broken: ")) > 4900
    # On the rows judged, the rules fire on a real share (the comparison is not all-allowed).
    judged = [r for r in cli if "refused" not in r]
    assert sum(1 for r in judged if r["forbidden"]) > 500
    assert sum(1 for r in judged if len(r["forbidden"]) < 5) > 500
    # float32 input: the same answers as the float64 of the same values.
    as32 = observations.astype(np.float32)
    assert np.array_equal(library_shield.allowed(as32), library_shield.allowed(as32.astype(np.float64)))
    # explain() names the rules `rbs shield eval` reports as fired.
    for i in range(0, 10000, 37):
        if "refused" in cli[i]:
            with pytest.raises(rbs.ObservationError, match="^domain invariant broken: "):
                library_shield.explain(observations[i])
            continue
        fired = library_shield.explain(observations[i])
        assert sorted({rule for _, rule in fired}) == cli[i]["fired"]
        assert sorted({a for a, _ in fired}, key=names.index) == cli[i]["forbidden"]


def test_one_observation_gives_one_row(library_shield, observations):
    one = library_shield.allowed(observations[3])
    assert one.shape == (5,)
    assert one.tolist() == library_shield.allowed(observations[3:4])[0].tolist()


def test_explain_lists_action_and_rule():
    shield = rbs.Shield("rule fast: forbid faster when ego.vx > 10\n"
                        "rule both: forbid idle, slower when ego.vx > 20\n")
    obs = np.zeros(88)
    obs[0] = 1.0   # ego.present
    obs[5] = 1.0   # ego.cos_h
    obs[3] = 25.0  # ego.vx
    obs[82] = 1.0  # task_highway (exactly one task flag is 1, a domain invariant)
    assert rbs.FEATURE_NAMES[3] == "ego.vx"
    assert shield.explain(obs) == [("idle", "both"), ("faster", "fast"), ("slower", "both")]
    obs[3] = 15.0
    assert shield.explain(obs) == [("faster", "fast")]
    assert shield.allowed(obs).tolist() == [True, True, True, False, True]
    obs[3] = 5.0
    assert shield.explain(obs) == []
    assert shield.rules == ["fast", "both"] and len(shield) == 2


def test_bad_observations_fail_safe(library_shield, observations):
    batch = observations[:4].copy()
    batch[1, 1] = math.nan
    batch[3, 3] = 1e6  # ego.vx outside [-40, 40]
    allowed = library_shield.allowed(batch)
    assert allowed[1].tolist() == [False] * 5 and allowed[3].tolist() == [False] * 5
    assert allowed[0].tolist() == library_shield.allowed(observations[0]).tolist()
    assert library_shield.refused(batch).tolist() == [False, True, False, True]
    with pytest.raises(rbs.ObservationError) as e:
        library_shield.allowed(batch, strict=True)
    assert str(e.value) == "row 1: feature 'ego.x' is nan, outside its range [-1000, 20000]"
    with pytest.raises(rbs.ObservationError) as e:
        library_shield.explain(batch[3])
    assert str(e.value) == ("feature 'ego.vx' is 1000000, outside its range [-40, 40]; the "
                            "shield refuses it and forbids every action")


def test_bad_shapes_raise(library_shield):
    with pytest.raises(rbs.ObservationError, match=r"^observations must have 88 features per row "
                                                   r"\(the schema's\), got 87$"):
        library_shield.allowed(np.zeros((2, 87)))
    with pytest.raises(rbs.ObservationError, match="got 3 dimensions"):
        library_shield.allowed(np.zeros((2, 2, 88)))
    with pytest.raises(rbs.ObservationError, match=r"^explain\(\) takes one observation"):
        library_shield.explain(np.zeros((2, 88)))


def test_rule_error_carries_file_line_and_column(tmp_path):
    text = "rule ok: forbid idle when ego.vx > 1\nrule a: forbid fastr when ego.cosh > 1\n"
    (tmp_path / "bad.rules").write_text(text)
    _, _, err = run_rbs(["rule", "check", "bad.rules", "--db", "x.db"], tmp_path, expect=2)
    with pytest.raises(rbs.RuleError) as e:
        rbs.Shield(text, file="bad.rules")
    assert str(e.value) == err.splitlines()[0]
    assert e.value.file == "bad.rules" and e.value.line == 2 and e.value.column == 16
    assert str(e.value).startswith("bad.rules:2:16: error: ")
    assert len(e.value.diagnostics) == len(err.splitlines())
    assert isinstance(e.value, rbs.InputError)


def test_rules_the_shield_cannot_evaluate_in_doubles_raise_rule_error():
    # A constant past the double range used to raise RuntimeError (BigRational: non-finite
    # double); an overflowing value or a comparison rounding decides was accepted.
    for when, says in [("ego.vx > 1e390", "is past the double range"),
                       ("(ego.vx * 1e200) * 1e200 > 1", "overflows double"),
                       ("(ego.vx + 1e20) - 1e20 > 10", "is decided by rounding")]:
        with pytest.raises(rbs.RuleError) as e:
            rbs.Shield("rule a: forbid faster when " + when + "\n", file="r.rules")
        assert says in str(e.value)
        assert str(e.value).startswith("r.rules:1:")


def test_allowed_releases_the_gil(library_shield, observations):
    # Threads evaluating at once give the same answers as one thread.
    expected = library_shield.allowed(observations)
    results = [None] * 4

    def work(k):
        results[k] = library_shield.allowed(observations)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert all(np.array_equal(r, expected) for r in results)
