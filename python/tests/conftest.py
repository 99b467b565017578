"""Shared fixtures of the Python tests. ctest sets RBS_BIN (the rbs binary of the same build)
and PYTHONPATH (the build tree's python/); RBS_SOURCE_DIR defaults to this checkout."""
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

SOURCE_DIR = pathlib.Path(os.environ.get("RBS_SOURCE_DIR",
                                         pathlib.Path(__file__).resolve().parents[2]))
LIBRARY = SOURCE_DIR / "examples" / "rules" / "highway.rules"
SCENES = sorted((SOURCE_DIR / "examples" / "scenes").glob("*.json"))


def rbs_bin():
    path = os.environ.get("RBS_BIN")
    if not path:
        pytest.skip("RBS_BIN is not set (ctest sets it to the build's rbs binary)")
    return path


def run_rbs(args, cwd, expect=None):
    """Runs the rbs binary; returns (exit status, stdout, stderr)."""
    p = subprocess.run([rbs_bin()] + [str(a) for a in args], cwd=cwd, capture_output=True,
                       text=True, timeout=300)
    if expect is not None:
        assert p.returncode == expect, (args, p.returncode, p.stdout, p.stderr)
    return p.returncode, p.stdout, p.stderr


@pytest.fixture
def rbs_cli():
    return run_rbs


def schema_features():
    with open(SOURCE_DIR / "examples" / "schemas" / "highway.json") as f:
        return json.load(f)["features"]


def random_observations(n, seed):
    """n observations: half from random-action episodes of every task (rules fire there), half
    uniform over the schema's ranges (booleans 0/1), all inside the ranges."""
    import rbs
    rng = np.random.default_rng(seed)
    feats = schema_features()
    lo = np.array([f["lo"] for f in feats], dtype=np.float64)
    hi = np.array([f["hi"] for f in feats], dtype=np.float64)
    is_bool = np.array([f["type"] == "bool" for f in feats])
    rows = []
    env = rbs.Env("multi_task", seed=seed)
    obs, _ = env.reset()
    while len(rows) < n // 2:
        rows.append(obs.astype(np.float64))
        obs, _, term, trunc, _ = env.step(int(rng.integers(0, 5)))
        if term or trunc:
            obs, _ = env.reset()
    uniform = lo + (hi - lo) * rng.random((n - len(rows), len(feats)))
    uniform[:, is_bool] = rng.integers(0, 2, size=(len(uniform), int(is_bool.sum())))
    # Near the origin too, where the library's distance rules decide.
    near = rng.random(len(uniform)) < 0.5
    small = np.clip(rng.normal(0.0, 15.0, size=uniform.shape), lo, hi)
    uniform[near] = np.where(is_bool, uniform[near], small[near])
    return np.vstack([np.array(rows), uniform])


def write_obs_csv(path, obs):
    import rbs
    with open(path, "w") as f:
        f.write(",".join(rbs.FEATURE_NAMES) + "\n")
        for row in obs:
            f.write(",".join(repr(float(x)) for x in row) + "\n")
