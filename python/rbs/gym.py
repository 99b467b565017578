"""Gymnasium registration, when gymnasium is importable (it is not a Debian package):

    import rbs, gymnasium
    rbs.gym.register()
    env = gymnasium.make("rbs/highway-v0")      # rbs/<task>-v0 for every task in rbs.TASKS
"""


def register():
    """Registers rbs/<task>-v0 for every task; returns the ids. Raises ImportError when
    gymnasium is missing."""
    import gymnasium
    ids = []
    from . import TASKS
    for task in TASKS:
        env_id = f"rbs/{task}-v0"
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="rbs.gym:_make", kwargs={"task": task})
        ids.append(env_id)
    return ids


def _make(task, **kwargs):
    import gymnasium
    from . import Env

    class GymEnv(gymnasium.Env):
        def __init__(self):
            self.env = Env(task, **kwargs)
            self.observation_space = gymnasium.spaces.Box(
                self.env.observation_space.low, self.env.observation_space.high,
                dtype="float32")
            self.action_space = gymnasium.spaces.Discrete(self.env.action_space.n)

        def reset(self, seed=None, options=None):
            super().reset(seed=seed)
            return self.env.reset(seed=seed)

        def step(self, action):
            return self.env.step(int(action))

        def action_masks(self):
            return self.env.action_masks()

    return GymEnv()
