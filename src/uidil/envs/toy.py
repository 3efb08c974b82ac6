"""A tiny task for learning tests that finish in seconds (not a paper task).

``uidil/PointGoal-v0``: a point in the plane starts uniformly in [-1, 1]^2 and moves by
0.1 * action per step (actions in [-1, 1]^2); the reward is minus its distance to the origin;
episodes last 50 steps. An untrained policy scores about -40; the scripted expert about -10.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

TASK_ID = "uidil/PointGoal-v0"
HORIZON = 50


class PointGoalEnv(gym.Env):
    metadata = {"render_modes": []}

    def __init__(self, speed: float = 0.1) -> None:
        self.speed = speed
        self.observation_space = spaces.Box(-np.inf, np.inf, (2,), np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.x = np.zeros(2)

    def reset(self, *, seed: int | None = None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1.0, 1.0, 2)
        return self.x.copy(), {}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.x = self.x + self.speed * a
        return self.x.copy(), -float(np.linalg.norm(self.x)), False, False, {}


def expert_action(obs: np.ndarray, speed: float = 0.1) -> np.ndarray:
    """Head straight for the origin, as fast as allowed."""
    return np.clip(-np.asarray(obs) / speed, -1.0, 1.0)


def register() -> None:
    if TASK_ID not in gym.registry:
        # gymnasium types entry_point as a callable of **kwargs: Any, which an Env with named arguments is not
        gym.register(id=TASK_ID, entry_point=PointGoalEnv, max_episode_steps=HORIZON)  # type: ignore[arg-type]


def scripted_demos(episodes: int, noise: float = 0.0, seed: int = 0, name: str | None = None):
    """Demonstrations of the expert with Gaussian action noise ``noise`` (a labelled single source)."""
    from uidil.data import Demonstrations

    register()
    env = gym.make(TASK_ID)
    rng = np.random.default_rng(seed)
    obs_l, act_l, nxt_l, rew_l, trunc_l = [], [], [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed * 1000 + ep)
        for _ in range(HORIZON):
            act = expert_action(obs) + noise * rng.standard_normal(2)
            nxt, r, term, trunc, _ = env.step(act)
            obs_l.append(obs)
            act_l.append(act)
            nxt_l.append(nxt)
            rew_l.append(r)
            trunc_l.append(trunc)
            obs = nxt
    n = len(obs_l)
    return Demonstrations(
        observations=np.array(obs_l, np.float32),
        actions=np.array(act_l, np.float32),
        next_observations=np.array(nxt_l, np.float32),
        next_known=np.ones(n, bool),
        terminated=np.zeros(n, bool),
        truncated=np.array(trunc_l, bool),
        rewards=np.array(rew_l, np.float32),
        source=np.zeros(n, np.int64),
        source_names=(name or f"expert-noise{noise}",),
        task=TASK_ID,
    )
