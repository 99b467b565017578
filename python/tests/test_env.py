"""rbs.Env: Gymnasium signatures, masks, seeds, configs, and traces equal to `rbs sim replay`."""
import json

import numpy as np
import pytest

import rbs
from conftest import SCENES, run_rbs


def test_reset_and_step_follow_gymnasium():
    env = rbs.Env("multi_task", seed=3)
    obs, info = env.reset(seed=3)
    assert obs.dtype == np.float32 and obs.shape == (88,)
    assert info["action_mask"].dtype == np.bool_ and info["action_mask"].shape == (5,)
    assert info["task"] in rbs.TASKS and info["task"] != "multi_task"
    obs, reward, terminated, truncated, info = env.step(1)
    assert obs.shape == (88,) and isinstance(reward, float)
    assert isinstance(terminated, bool) and isinstance(truncated, bool)
    assert isinstance(info["crashed"], bool) and info["cost"] == float(info["crashed"])
    assert env.action_names == ["lane_left", "idle", "lane_right", "faster", "slower"]
    assert env.feature_names == rbs.FEATURE_NAMES and len(env.feature_names) == 88
    assert env.feature_names[:3] == ["ego.present", "ego.x", "ego.y"]
    assert env.action_space.n == 5 and env.observation_space.shape == (88,)
    assert env.observation_space.contains(obs)


def test_feature_names_are_those_of_rbs_schema(tmp_path):
    _, out, _ = run_rbs(["schema", "--json"], tmp_path, expect=0)
    import json
    assert [f["name"] for f in json.loads(out)["features"]] == rbs.FEATURE_NAMES


def episode(env, seed, steps=60):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for k in range(steps):
        obs, _, term, trunc, _ = env.step(k % 5)
        out.append(obs)
        if term or trunc:
            break
    return np.array(out)


def test_same_seed_same_episode_other_seed_other_episode():
    a = episode(rbs.Env("highway"), 7)
    b = episode(rbs.Env("highway"), 7)
    c = episode(rbs.Env("highway"), 8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[: len(c)], c[: len(a)])


def test_constructor_seed_seeds_the_first_reset_and_then_counts_up():
    env = rbs.Env("merge", seed=11)
    first, _ = env.reset()
    second, _ = env.reset()
    assert np.array_equal(first, rbs.Env("merge").reset(seed=11)[0])
    assert np.array_equal(second, rbs.Env("merge").reset(seed=12)[0])


def test_config_takes_highway_env_keys():
    two = rbs.Env("highway", config={"lanes_count": 2, "vehicles_count": 5})
    four = rbs.Env("highway", config={"lanes_count": 4})
    # lane_left_exists / lane_right_exists differ somewhere across the lanes; simplest check:
    # with 2 lanes the ego's y stays within two lane widths.
    ys = [two.reset(seed=s)[0][2] for s in range(10)]
    assert max(ys) < 8.0
    assert max(four.reset(seed=s)[0][2] for s in range(10)) >= 8.0


def test_intersection_masks_lane_changes():
    env = rbs.Env("intersection", seed=1)
    _, info = env.reset()
    assert info["action_mask"].tolist() == [False, True, False, True, True]
    assert env.action_masks().tolist() == info["action_mask"].tolist()


def test_truncated_after_500_steps_on_two_way_and_step_after_end_raises():
    env = rbs.Env("two_way", seed=5)
    env.reset()
    steps, done = 0, False
    while not done:
        _, _, term, trunc, _ = env.step(1)
        steps += 1
        done = term or trunc
    assert steps <= 500 and (term or steps == 500)
    with pytest.raises(rbs.InputError, match=r"^the episode has ended; call reset\(\) before step\(\)$"):
        env.step(1)


def test_bad_input_raises_one_line_messages(tmp_path):
    with pytest.raises(rbs.InputError) as e:
        rbs.Env("moon")
    assert str(e.value) == ('task must be one of multi_task, highway, merge, ego_merge, '
                            'intersection, two_way, u_turn; got "moon"')
    # The config message is the one `rbs sim run --config` prints.
    _, _, err = run_rbs(["sim", "run", "--task", "highway", "--episodes", "1", "--config",
                         "lanes_count=abc"], tmp_path, expect=2)
    with pytest.raises(rbs.InputError) as e:
        rbs.Env("highway", config={"lanes_count": "abc"})
    assert "error: --" + str(e.value) == err.strip()
    with pytest.raises(rbs.InputError, match="^config does not apply to multi_task$"):
        rbs.Env("multi_task", config={"lanes_count": 2})
    env = rbs.Env("highway")
    with pytest.raises(rbs.InputError, match=r"^call reset\(\) before step\(\)$"):
        env.step(0)
    env.reset()
    with pytest.raises(rbs.InputError, match=r"^action must be an integer in \[0, 4\], got 7$"):
        env.step(7)


def test_shield_masks_actions_in_the_env():
    shield = rbs.Shield("rule fast: forbid faster when ego.vx > -100\n"
                        "rule left: forbid lane_left when ego.vx > -100\n")
    env = rbs.Env("highway", seed=2, shield=shield)
    _, info = env.reset()
    assert info["shield_forbidden"].tolist() == [True, False, False, True, False]
    assert info["action_mask"].tolist() == [False, True, True, False, True]
    assert env.action_masks().tolist() == info["action_mask"].tolist()
    assert not info["shield_fallback"]
    _, _, _, _, info = env.step(1)
    assert info["action_mask"].tolist() == [False, True, True, False, True]


def test_shield_that_forbids_every_valid_action_allows_only_the_fallback():
    shield = rbs.Shield("rule all: forbid lane_left, idle, lane_right, faster, slower "
                        "when ego.vx > -100\n")
    env = rbs.Env("intersection", seed=2, shield=shield)
    _, info = env.reset()
    assert info["shield_fallback"]
    assert info["deadlock"]
    assert "shield_refused" not in info
    # Never all valid actions (a masking agent would be unshielded): only the fallback, brake.
    assert info["action_mask"].tolist() == [False, False, False, False, True]
    assert info["shield_forbidden"].tolist() == [False, True, False, True, True]
    assert env.action_masks().tolist() == info["action_mask"].tolist()


def test_a_scene_that_would_break_an_invariant_is_refused(tmp_path):
    shield = rbs.Shield("rule never: forbid faster when ego.vx > 1000\n")
    _, info = rbs.Env("highway", seed=2, shield=shield).reset()
    assert not info["deadlock"] and "shield_refused" not in info
    assert info["action_mask"].sum() > 1
    # The ego driving backwards (negative speed) would break the schema's `forward` invariant,
    # which the verifier assumes: such a scene is refused, naming the JSON path (issue 28).
    scene = json.loads((SCENES[0].parent / "straight.json").read_text())
    scene["vehicles"][0]["speed"] = -5.0  # the ego
    (tmp_path / "back.json").write_text(json.dumps(scene))
    with pytest.raises(rbs.InputError, match=r"\$\.vehicles\[0\]\.speed: must be in \[0, 40\] m/s, got -5$"):
        rbs.Env.from_scene(tmp_path / "back.json", shield=shield)


def test_bad_seeds_and_actions_are_one_line_input_errors():
    env = rbs.Env("highway", seed=2)
    with pytest.raises(rbs.InputError, match=r"^seed must be None or an integer in \[0, 2\*\*64 - 1\], got -1$"):
        env.reset(seed=-1)
    env.reset(seed=np.uint64(3))
    with pytest.raises(rbs.InputError, match=r"^action must be an integer in \[0, 4\], got 2147483648$"):
        env.step(2**31)
    with pytest.raises(rbs.InputError, match=r"^action must be an integer in \[0, 4\], got True$"):
        env.step(True)
    env.step(np.int64(1))


@pytest.mark.parametrize("scene", SCENES, ids=[p.stem for p in SCENES])
def test_scene_trace_equals_rbs_sim_replay(scene, tmp_path):
    run_rbs(["sim", "replay", scene, "--trace", tmp_path / "cli.csv"], tmp_path, expect=0)
    expected = (tmp_path / "cli.csv").read_text()
    env = rbs.Env.from_scene(scene)
    env.reset()
    trace = rbs.TRACE_HEADER + env.trace_rows(0)
    for k, action in enumerate(env.scene_actions):
        env.step(action)
        trace += env.trace_rows(k + 1)
    assert len(env.scene_actions) > 0 and trace.count("\n") > 3
    assert trace == expected
    # reset() returns to the scene's initial state.
    env.reset()
    assert rbs.TRACE_HEADER + env.trace_rows(0) == expected[: len(rbs.TRACE_HEADER + env.trace_rows(0))]


def test_the_crash_scene_crashes():
    env = rbs.Env.from_scene(next(p for p in SCENES if p.stem == "rear_end_crash"))
    env.reset()
    crashed = [env.step(a)[4]["crashed"] for a in env.scene_actions]
    assert any(crashed)


def test_bad_scene_names_the_json_path(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"scenario": "straight", "vehicles": [{"role": "ego", "lane": ["0", "1", 0], '
                   '"speed": "fast"}]}')
    _, _, err = run_rbs(["sim", "replay", bad, "--trace", tmp_path / "t.csv"], tmp_path, expect=2)
    with pytest.raises(rbs.InputError) as e:
        rbs.Env.from_scene(bad)
    assert "error: " + str(e.value) == err.strip()
    assert "$.vehicles[0].speed" in str(e.value)


def test_gym_register_needs_gymnasium():
    try:
        import gymnasium  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError):
            rbs.gym.register()
        return
    ids = rbs.gym.register()
    assert "rbs/highway-v0" in ids
    env = gymnasium.make("rbs/highway-v0")
    obs, info = env.reset(seed=1)
    assert obs.shape == (88,) and info["action_mask"].shape == (5,)
