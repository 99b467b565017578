"""rbs: a rule-based safety shield for learning agents, from Python.

    import numpy as np, rbs

    env = rbs.Env("multi_task", seed=3)        # a task of `rbs sim run`, or "multi_task"
    obs, info = env.reset(seed=3)              # obs: float32 (88,); info["action_mask"]: bool (5,)
    obs, reward, terminated, truncated, info = env.step(1)

    base = rbs.RuleBase("rules.db")            # an rbs database, created if missing
    report = base.check(rule_text)             # dict: `rbs rule check --json`
    report = base.add(rule_text, force=False)  # dict; commits what the verdicts allow
    shield = base.shield()                     # or rbs.Shield(rule_text)
    allowed = shield.allowed(obs_batch)        # bool (N, 5); True = allowed
    fired = shield.explain(obs)                # [(action name, rule name), ...]

The loop of the paper, for any agent: a live rule base in the environment. Every crash is an
incident, the analyst's rules are verified, and the accepted ones mask from the next step:

    env = rbs.Env("highway", seed=1, rule_base=base, analyst="library")
    obs, info = env.reset()
    obs, reward, terminated, truncated, info = env.step(agent(obs, info["action_mask"]))
    # on a crash: info["incident"] (id, root cause), info["rules_added"] (names, verdicts)
    vec = rbs.VectorEnv("multi_task", 64, seed=1, rule_base=base, analyst="library")

    base.incidents(); base.incident(n); base.explain(n); base.replay(n)   # `rbs incident`
    summary = rbs.train(algo="ppo-rs", env="multi_task", steps=100000, out="runs/py")
    rbs.__version__                            # `rbs --version`; rbs.versions() for all

Errors are exceptions with the one-line messages of the `rbs` command: rbs.InputError, its
subclasses rbs.RuleError (file, line, column) and rbs.ObservationError.
"""
import csv as _csv
import io as _io
import json as _json
import os as _os

from . import _errors
from ._errors import InputError, ObservationError, RuleError
from . import _rbs
from ._rbs import ACTION_NAMES, FEATURE_HIGH, FEATURE_LOW, FEATURE_NAMES, TASKS, TRACE_HEADER
from ._rbs import ALGORITHMS, Shield
from ._train import train

__all__ = ["Env", "VectorEnv", "RuleBase", "Shield", "train", "versions", "InputError", "RuleError",
           "ObservationError", "Box", "Discrete", "ACTION_NAMES", "FEATURE_NAMES", "TASKS",
           "TRACE_HEADER", "ALGORITHMS", "__version__"]


def versions():
    """The versions of rbs and of the libraries it links, as `rbs --version` prints them:
    {"rbs": "0.1.0", "z3": ..., "sqlite": ..., "eigen": ...}."""
    return dict(line.split(" ", 1) for line in _rbs._version_text().splitlines())


__version__ = versions()["rbs"]


class Discrete:
    """The action space: integers 0..n-1 (gymnasium.spaces.Discrete's attributes)."""

    def __init__(self, n):
        self.n = n
        self.shape = ()
        self.dtype = "int64"

    def contains(self, x):
        return isinstance(x, (int,)) and 0 <= x < self.n or (
            hasattr(x, "__index__") and 0 <= int(x) < self.n)

    def __repr__(self):
        return f"Discrete({self.n})"


class Box:
    """The observation space: float32 vectors with per-feature bounds (the schema's ranges;
    gymnasium.spaces.Box's attributes)."""

    def __init__(self, low, high, shape, dtype):
        import numpy as np
        self.low = np.asarray(low, dtype=dtype)
        self.high = np.asarray(high, dtype=dtype)
        self.shape = tuple(shape)
        self.dtype = np.dtype(dtype)

    def contains(self, x):
        import numpy as np
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

    def __repr__(self):
        return f"Box({self.shape}, {self.dtype})"


def _config_text(config):
    # highway-env values as the JSON text `rbs sim run --config key=value` reads.
    return {str(k): _json.dumps(v.tolist() if hasattr(v, "tolist") else v)
            for k, v in (config or {}).items()}


class Env(_rbs.Env):
    """A driving task of the C++ simulator with Gymnasium's reset/step signatures.

    Env(task, seed=None, config=None, shield=None, *, rule_base=None, analyst=None):
      task    one of rbs.TASKS: "highway", "merge", "ego_merge", "intersection", "two_way",
              "u_turn" or "multi_task" (every episode draws one of the six from its seed);
      seed    the seed of the first reset() without one (then seed+1, seed+2, ...);
      config  highway-env config keys ({"lanes_count": 4, "vehicles_count": 30}), as
              `rbs sim run --config`; not for multi_task;
      shield  an rbs.Shield: action_masks() and info["action_mask"] become the task's valid
              actions less the ones the shield forbids.
      rule_base  an rbs.RuleBase (or its path), instead of shield: a live rule base. The
              shield is the base's active rules and follows the base: a rule another process
              or Env commits is in force at the next step. Every crash is stored as an
              incident (base.incidents()), and the safe steps of every episode are logged as
              false-positive evidence. Not with config or scene (incidents replay with the
              task's defaults).
      analyst  with rule_base: None (incidents are only stored), "library" (the expert
              library, examples/rules/highway.rules or library=PATH), "synth" (counterfactual
              replay and rule synthesis), "library+synth", or a callable receiving the
              incident (a dict: id, task, scenario, seed, episode, step, actions,
              observations, rules_in_force) and returning rule text or None; its rules are
              verified like base.add(text, incident=id) (nothing forced). The accepted rules
              mask from the next step on; the crash step's info holds "incident" (id,
              root_cause_step, class, leak), "rules_added" and "rules_not_added" (name,
              verdict, class, reason). analyst_log: the folder of the library and synth
              analysts' mae.log (default: a new temporary folder; env.analyst_log names the
              file); verify_timeout_ms: Z3's timeout per check.

    reset(seed=None, options=None) -> (obs, info); step(action) -> (obs, reward, terminated,
    truncated, info). obs is float32 (88,) in rbs.FEATURE_NAMES order. info holds
    "action_mask" (bool (5,)), "valid_actions", "shield_forbidden" (the valid actions the
    shield removed), "shield_fallback" (True when the shield forbade every valid action or
    refused the observation: the mask then allows one action only, the fallback of `rbs train`
    on the highway tasks, slower (brake), or the first valid action when braking is not valid;
    it never allows an action the shield forbids otherwise), "deadlock" (True when the shield
    forbade every valid action of an observation it accepted), "shield_refused" (only when the
    shield refused the observation: why, e.g. a feature out of range or a broken domain
    invariant), "task",
    "episode_step"; step() adds "crashed" and "cost" (1.0 on a crash). Episodes are truncated
    after 500 steps, as in `rbs train`.
    """

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self, task=None, seed=None, config=None, shield=None, *, rule_base=None,
                 analyst=None, library=None, analyst_log=None, verify_timeout_ms=10000,
                 scene=None):
        rule_base, log_dir = _live_arguments(rule_base, analyst, analyst_log, verify_timeout_ms)
        super().__init__(task, seed=seed, config=_config_text(config), shield=shield,
                         scene=None if scene is None else _os.fspath(scene),
                         rule_base=None if rule_base is None else rule_base.path,
                         analyst=analyst,
                         library=None if library is None else _os.fspath(library),
                         log_dir=log_dir,
                         verify_timeout_ms=verify_timeout_ms)
        self.rule_base = rule_base
        self.observation_space = Box(FEATURE_LOW, FEATURE_HIGH, (len(FEATURE_NAMES),), "float32")
        self.action_space = Discrete(len(ACTION_NAMES))

    @classmethod
    def from_scene(cls, path, shield=None):
        """An Env at the initial state of a scene file (scene-format.md; reset() returns to it);
        scene_actions are its actions and trace_rows(step) the rows `rbs sim replay --trace`
        writes for the current state. The same as Env(scene=path)."""
        return cls(scene=path, shield=shield)

    def reset(self, seed=None, options=None):
        return super().reset(seed=seed)

    def close(self):
        pass


def _live_arguments(rule_base, analyst, analyst_log, verify_timeout_ms):
    """rule_base as a RuleBase, the analyst's log folder, the checked timeout (Env, VectorEnv)."""
    if rule_base is not None and not isinstance(rule_base, RuleBase):
        if not isinstance(rule_base, (str, _os.PathLike)):
            raise InputError(f"rule_base must be an rbs.RuleBase or a path, got {rule_base!r}")
        rule_base = RuleBase(rule_base)
    if isinstance(analyst, str) and rule_base is not None and analyst_log is None:
        import tempfile
        analyst_log = tempfile.mkdtemp(prefix="rbs-analyst-")
    if isinstance(verify_timeout_ms, bool) or not isinstance(verify_timeout_ms, int) or \
            not 100 <= verify_timeout_ms <= 600000:
        raise InputError("verify_timeout_ms must be an integer in [100, 600000], got "
                         f"{verify_timeout_ms!r}")
    return rule_base, "" if analyst_log is None else _os.fspath(analyst_log)


class VectorEnv(_rbs.VectorEnv):
    """n environments of one task stepped in one C++ call, with Gymnasium's vector API.

    VectorEnv(task, n, seed=None, config=None, shield=None, *, rule_base=None, analyst=None,
              threads=0): the arguments of rbs.Env (a live rule base and its analyst are
    shared by the n environments); threads > 1 steps the worlds in that many threads (the
    results do not depend on it).

    reset(seed=None) -> (obs, info): environment i starts from seed + i, its later episodes
    from seed + i + n, seed + i + 2n, ... step(actions) with actions of shape (n,) -> (obs
    float32 (n, 88), reward (n,), terminated (n,), truncated (n,), info). An environment whose
    episode ended is reset in the same step: obs holds the next episode's first observation,
    info["final_observation"] the last one (rows valid where info["_final_observation"]),
    info["episode_return"] and ["episode_length"] the ended episode's. info also holds
    "action_mask", "valid_actions", "shield_forbidden" (bool (n, 5)), "shield_fallback",
    "deadlock", "crashed", "cost", "episode_step", "task_id" (n,) and "task" (names); with a
    rule_base, "incidents": one dict per crash of this step (env, incident, rules_added,
    rules_not_added). action_masks() is info["action_mask"] now.
    """

    metadata = {"render_modes": [], "autoreset_mode": "same-step"}
    render_mode = None

    def __init__(self, task, n, seed=None, config=None, shield=None, *, rule_base=None,
                 analyst=None, library=None, analyst_log=None, verify_timeout_ms=10000,
                 threads=0):
        for name, value, lo, hi in (("n", n, 1, 65536), ("threads", threads, 0, 256)):
            if isinstance(value, bool) or not hasattr(value, "__index__") or \
                    not lo <= value.__index__() <= hi:
                raise InputError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
        rule_base, log_dir = _live_arguments(rule_base, analyst, analyst_log, verify_timeout_ms)
        super().__init__(task, n.__index__(), seed=seed, config=_config_text(config),
                         shield=shield, rule_base=None if rule_base is None else rule_base.path,
                         analyst=analyst,
                         library=None if library is None else _os.fspath(library),
                         log_dir=log_dir, verify_timeout_ms=verify_timeout_ms,
                         threads=threads.__index__())
        self.rule_base = rule_base
        self.single_observation_space = Box(FEATURE_LOW, FEATURE_HIGH, (len(FEATURE_NAMES),),
                                            "float32")
        self.single_action_space = Discrete(len(ACTION_NAMES))
        self.observation_space = Box([FEATURE_LOW] * self.num_envs,
                                     [FEATURE_HIGH] * self.num_envs,
                                     (self.num_envs, len(FEATURE_NAMES)), "float32")

    def reset(self, seed=None, options=None):
        return super().reset(seed=seed)

    def close(self):
        pass


def _action_name(a, action_names, line):
    """An action given by name or by index (int or NumPy integer) as its name; anything else is
    refused here with the message `rbs log import` gives for it."""
    if isinstance(a, str):
        return a
    if not isinstance(a, bool) and hasattr(a, "__index__") and 0 <= a.__index__() < len(action_names):
        return action_names[a.__index__()]
    raise InputError(f"<columns>:{line}: column 'action': '{a!r}' is not an action "
                     f"({', '.join(action_names)})")


def _log_csv(data, action_names=ACTION_NAMES):
    """CSV text of a log given as a path, a DataFrame-like object (to_csv) or a mapping from
    column name to a sequence of values."""
    if isinstance(data, (str, bytes, _os.PathLike)):
        path = _os.fspath(data)
        try:
            with open(path, "r", encoding="utf-8", newline="") as f:
                return f.read(), path
        except OSError as e:
            raise InputError(f"cannot read {path}: {e.strerror}") from None
    if hasattr(data, "to_csv"):
        return data.to_csv(index=False), "<dataframe>"
    if hasattr(data, "keys"):
        columns = list(data.keys())
        values = [list(data[c].tolist() if hasattr(data[c], "tolist") else data[c])
                  for c in columns]
        if "action" in columns:  # action indices of the base's schema as names
            k = columns.index("action")
            values[k] = [_action_name(a, action_names, row + 2)  # line 1 is the header
                         for row, a in enumerate(values[k])]
        lengths = {len(v) for v in values}
        if len(lengths) > 1:
            raise InputError("import_log: the columns have different lengths: " +
                             ", ".join(f"{c} {len(v)}" for c, v in zip(columns, values)))
        out = _io.StringIO()
        w = _csv.writer(out, lineterminator="\n")
        w.writerow(columns)
        for row in zip(*values):
            w.writerow([repr(float(x)) if isinstance(x, float) else x for x in row])
        return out.getvalue(), "<columns>"
    raise InputError("import_log takes a CSV path, a DataFrame-like object or a mapping of "
                     f"columns, got {type(data).__name__}")


def _incident_id(n):
    if isinstance(n, bool) or not hasattr(n, "__index__") or not 1 <= n.__index__() < 2**63:
        raise InputError(f"incident id must be a positive integer, got {n!r}")
    return n.__index__()


class RuleBase:
    """An rbs database (SQLite), created if missing: what `rbs rule`, `rbs audit` and `rbs log`
    do, from Python. Every method opens the file for the call, so it sees what other processes
    committed. RuleBase(path, schema=None): schema is a JSON schema file (default: highway)."""

    def __init__(self, path, schema=None):
        self._base = _rbs._RuleBase(_os.fspath(path),
                                    None if schema is None else _os.fspath(schema))

    @property
    def path(self):
        return self._base.path

    def check(self, rule_text, *, file="<rules>", timeout_ms=10000, fp_max_rate=0.05,
              fp_min_sample=30):
        """The report of `rbs rule check --json` as a dict; changes nothing. Raises RuleError
        for a text that does not parse or check."""
        return _json.loads(self._base.check(rule_text, file, timeout_ms, fp_max_rate,
                                            fp_min_sample))

    def add(self, rule_text, force=False, *, file="<rules>", author=None, incident=None,
            note=None, timeout_ms=10000, fp_max_rate=0.05, fp_min_sample=30):
        """Checks the rules like check(), commits the accepted ones (force=True: also those
        needing review or rejected, except name or condition clashes) in one transaction and
        returns the report (`rbs rule add --json`). Decisions on the others are recorded."""
        return _json.loads(self._base.add(rule_text, file, force, author, incident, note,
                                          timeout_ms, fp_max_rate, fp_min_sample))

    def rules(self, all=False):
        """The active rules (all=True: also retired ones) as `rbs rule list --json`."""
        return _json.loads(self._base.rules(all))

    def audit(self, use_log=True, watchdog_ms=30000):
        """The audit of the whole base, as `rbs audit --json`."""
        return _json.loads(self._base.audit(use_log, watchdog_ms))

    def import_log(self, data, run="import"):
        """Adds logged safe transitions (false-positive evidence): a CSV file as for
        `rbs log import` (header action,<feature>,..., optional task, episode, step; missing
        features are 0), a DataFrame-like object or a mapping of columns. The whole table is
        checked first. Returns {task: {"read": n, "kept": k}}."""
        text, name = _log_csv(data, self._base.action_names)
        return {task: {"read": read, "kept": kept}
                for task, read, kept in self._base.import_log(text, name, run)}

    def log_stats(self):
        """Counts of the logged transitions per task and action (`rbs log stats --json`)."""
        return _json.loads(self._base.log_stats())

    def retire(self, name, why):
        """Retires an active rule into a new rule-set snapshot (`rbs rule retire`)."""
        self._base.retire(name, why)

    def shield(self):
        """An rbs.Shield compiled from the active rules now."""
        return self._base.shield()

    def incidents(self, *, horizon=5, budget=2000):
        """The stored incidents, oldest first, as `rbs incident list --json`: dicts with id,
        run, scenario, task, seed, episode, step (the crash), root_cause_step, class, leak
        (why the shield let it crash), ruleset, train_step. An incident stored without a leak
        class is classified now by the counterfactual search (horizon H, budget)."""
        return self._base.incidents(horizon, budget)

    def incident(self, n, *, library=None, horizon=5, budget=2000):
        """Incident n as `rbs incident show` gives it: id, run, scenario, task, seed, episode,
        step; the trajectory (actions: names, observations: float64 (steps, 88)); forbidden
        (per step, {action: [rules]} of the rules in force at the crash); leak; root_cause
        (step, action, rules, class, source: the library's, else the stored one) and class.
        library: the rule library for the root cause (default examples/rules/highway.rules)."""
        return self._base.incident(_incident_id(n), None if library is None
                                   else _os.fspath(library), horizon, budget)

    def explain(self, n, *, horizon=5, budget=2000):
        """The counterfactual root cause of incident n and the rule synthesized for it against
        the logged safe transitions, as `rbs incident explain` (nothing is added): cause
        (status, step, action, alternative, text), leak, already_forbidden and rule (found,
        text, name, culprit, threshold, ..., why_not), None when the cause is not avoidable.
        Submit rule["text"] with add(..., incident=n)."""
        return self._base.explain(_incident_id(n), horizon, budget)

    def replay(self, n):
        """Re-simulates incident n from its scenario, seed and actions (`rbs incident replay`):
        {"reproduced": the crash happened at the recorded step, "crashed", "crash_step",
        "recorded_step"}."""
        return self._base.replay(_incident_id(n))

    def __repr__(self):
        return f"rbs.RuleBase({self.path!r})"


from . import gym  # noqa: E402  (rbs.gym.register())
