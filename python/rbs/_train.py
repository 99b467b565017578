"""rbs.train: the training run of `rbs train` (one call into the C++ library's loop)."""
import os as _os

from ._errors import InputError
from . import _rbs

_MAES = ("library", "synth", "library+synth", "none")
_ENVS = tuple(_rbs.TASKS) + ("cartpole",)  # loop::EnvChoices()


def _choice(name, value, choices):
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
    return value


def _int(name, value, lo, hi, allow_none=False):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not hasattr(value, "__index__") or not lo <= value.__index__() <= hi:
        raise InputError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return value.__index__()


def _path(name, value):
    if value is None:
        return ""
    if not isinstance(value, (str, _os.PathLike)):
        raise InputError(f"{name} must be a path, got {value!r}")
    return _os.fspath(value)


def _setting(key, value):
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (int, str)) or hasattr(value, "__index__"):
        return str(value)
    raise InputError(f"config[{key!r}] must be a number, a bool or a string, got {value!r}")


def _config_text(config):
    """config as the "key = value" lines of a config file; a path is read by the library."""
    if config is None:
        return "", ""
    if isinstance(config, (str, _os.PathLike)):
        return _os.fspath(config), ""
    if not hasattr(config, "items"):
        raise InputError(f"config must be a dict of PPO settings or a config file path, "
                         f"got {type(config).__name__}")
    lines = []
    for key, value in config.items():
        if not isinstance(key, str) or not key or "=" in key or "\n" in key:
            raise InputError(f"config keys must be setting names, got {key!r}")
        text = _setting(key, value)
        if "\n" in text or "#" in text:
            raise InputError(f"config[{key!r}] must be one line without '#', got {value!r}")
        lines.append(f"{key} = {text}\n")
    return "", "".join(lines)


def _value(text):
    for parse in (int, float):
        try:
            return parse(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text, text)


def read_run(out):
    """The figures of a run's run.txt ("key = value" lines) as a dict, numbers as numbers."""
    path = _os.path.join(out, "run.txt")
    summary = {}
    with open(path, encoding="utf-8") as f:
        for line in f:
            key, sep, value = line.rstrip("\n").partition(" = ")
            if sep:
                summary[key] = _value(value)
    summary["out"] = out
    return summary


def train(algo="ppo", env="multi_task", steps=None, seed=None, *, envs=None,
          mae="library+synth", db=None, out="runs/latest", config=None, agents=1,
          shield="shared", progress=None, library=None, preset=None, fallback=None, rules=None,
          force_rules=False, synth_horizon=5, synth_budget=2000, synth_max_rules=60,
          deadlock_entry=True, review="force", verify_timeout_ms=10000):
    """Trains an agent as `rbs train` does (the same C++ run, not a second implementation) and
    returns its summary: the fields of <out>/run.txt as a dict (numbers as numbers, plus
    "out"). With agents=K > 1: {"agents": [summary of agent k, ...], "mode": "shared" |
    "individual" | "none", "rules_in_shared_base": n, "seconds": s, "out": out}.

      algo      one of rbs.ALGORITHMS: "ppo", "ppo-rs" (the rule shield), "ppo-car",
                "ppo-lag", "cpo", "shield-ppo-tabular", "shield-ppo"
      env       "multi_task", one of rbs.TASKS, or "cartpole"
      steps     environment steps over all envs (default 300000, or the config's total_steps)
      seed      run seed (default 1, or the config's seed); envs: vectorized environments (4)
      mae       ppo-rs: the mistake analyst, "library", "synth", "library+synth", "none", or a
                callable as rbs.Env(analyst=f) takes (incident dict -> rule text or None),
                called from the training thread with the GIL
      db        ppo-rs: the rule database (default <out>/rbs.db); an rbs.RuleBase or a path
      out       output directory: episodes.csv, progress.csv, config.txt, run.txt, policy.bin
      config    PPO settings, a dict ({"learning_rate": 3e-4, "num_steps": 256}) or a config
                file path (the keys of <out>/config.txt)
      agents    agents trained in parallel threads (agent k uses seed + k, <out>/agent-<k>/);
                shield: "shared" (one rule base) or "individual"
      progress  a callable receiving a dict after every PPO iteration (steps, total_steps,
                episodes, catastrophes, crash_rate, rules, steps_per_second, last, ...);
                with agents > 1 every 250 ms. Called in the calling thread.
    The other keywords are `rbs train`'s flags of the same names (library: the rule library,
    default examples/rules/highway.rules; rules: a .rules file submitted before training).

    The run releases the GIL. Ctrl-C (or an exception raised by `progress`) stops it after the
    current PPO iteration: its files are written as for a finished run, run.txt says
    "stopped = true", and the KeyboardInterrupt (or the exception) is raised. Bad arguments
    raise rbs.InputError naming the value; nothing is written then.
    """
    algo = _choice("algo", algo, tuple(_rbs.ALGORITHMS))
    env = _choice("env", env, _ENVS)
    steps = _int("steps", steps, 1, 2**63 - 1, allow_none=True)
    seed = _int("seed", seed, 0, 2**64 - 1, allow_none=True)
    envs = _int("envs", envs, 1, 4096, allow_none=True)
    if mae == "human":
        raise InputError("mae='human' reads rules from the terminal; use `rbs train --mae human`")
    if not callable(mae):
        mae = _choice("mae", mae, _MAES)
    agents = _int("agents", agents, 1, 256)
    shield = _choice("shield", shield, ("shared", "individual"))
    preset = _choice("preset", "none" if preset is None else preset, ("none", "authors"))
    review = _choice("review", review, ("force", "skip"))
    synth_horizon = _int("synth_horizon", synth_horizon, 1, 100)
    synth_budget = _int("synth_budget", synth_budget, 1, 100000000)
    synth_max_rules = _int("synth_max_rules", synth_max_rules, 0, 100000)
    verify_timeout_ms = _int("verify_timeout_ms", verify_timeout_ms, 100, 600000)
    if progress is not None and not callable(progress):
        raise InputError(f"progress must be a callable or None, got {progress!r}")
    if force_rules and rules is None:
        raise InputError("force_rules=True needs rules=FILE (it forces that file's rules)")
    if fallback is not None:
        fallback = _choice("fallback", fallback,
                           ("declared", "fixed_action", "uniform_valid", "policy_valid"))
    db_path = db.path if hasattr(db, "path") and not isinstance(db, (str, _os.PathLike)) else db
    out = _path("out", out)
    if not out:
        raise InputError("out must be a directory path, got ''")
    config_file, config_text = _config_text(config)
    given = {"algo": algo, "env": env, "steps": steps, "seed": seed, "envs": envs}
    command = "rbs.train(" + ", ".join(f"{k}={v!r}" for k, v in given.items() if v is not None)
    command += f", out={out!r})"
    dirs, mode, shared_rules, seconds = _rbs._train(
        algo, "" if preset == "none" else preset, env, steps, seed, envs,
        _path("db", db_path), mae, _path("library", library), out, config_file, config_text,
        fallback, _path("rules", rules), bool(force_rules), synth_horizon, synth_budget,
        synth_max_rules, bool(deadlock_entry), review, verify_timeout_ms, agents, shield,
        command, progress)
    if agents == 1:
        return read_run(dirs[0])
    return {"agents": [read_run(d) for d in dirs], "mode": mode,
            "rules_in_shared_base": shared_rules, "seconds": seconds, "out": out}
