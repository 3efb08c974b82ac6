"""Tiny tasks for learning tests that finish in seconds (not paper tasks).

``uidil/PointGoal-v0``: a point in the plane starts uniformly in [-1, 1]^2 and moves by
0.1 * action per step (actions in [-1, 1]^2); the reward is minus its distance to the origin;
episodes last 50 steps. An untrained policy scores about -40; the scripted expert about -10.

``uidil/CueRecall-v0``: a task only a policy that sees the past can do. A cue c in {-1, +1} is shown at the
first step only; ``delay`` steps later (9 by default: 10 steps an episode) the action must point its way. The
observation is (cue shown, t / delay): (c, 0) at t = 0, then (0, t / delay); the action a is in [-1, 1]; the
reward is c * a at the last step t = delay (0 before), and the episode then ends. The demonstrator holds
a = c throughout (return 1); a policy of the current observation alone cannot tell c at the last step, so over
episodes of both cues its return is about 0.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uidil.data.demos import Demonstrations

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


CUE_TASK_ID = "uidil/CueRecall-v0"
CUE_DELAY = 9


class CueRecallEnv(gym.Env):
    """``uidil/CueRecall-v0`` (the module's doc): the cue at the first step, the answer ``delay`` steps later."""

    metadata = {"render_modes": []}

    def __init__(self, delay: int = CUE_DELAY) -> None:
        if isinstance(delay, bool) or not isinstance(delay, int) or delay < 1:
            raise ValueError(f"delay must be a whole number >= 1, got {delay!r}")
        self.delay = delay
        self.observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.cue, self.t = 1.0, 0

    def _obs(self) -> np.ndarray:
        return np.array([self.cue if self.t == 0 else 0.0, min(self.t, self.delay) / self.delay], np.float32)

    def reset(self, *, seed: int | None = None, options=None):
        super().reset(seed=seed)
        self.cue, self.t = float(self.np_random.choice([-1.0, 1.0])), 0
        return self._obs(), {}

    def step(self, action):
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        answer = self.t == self.delay
        self.t += 1
        return self._obs(), (self.cue * a if answer else 0.0), answer, False, {}


def register() -> None:
    if TASK_ID not in gym.registry:
        # gymnasium types entry_point as a callable of **kwargs: Any, which an Env with named arguments is not
        gym.register(id=TASK_ID, entry_point=PointGoalEnv, max_episode_steps=HORIZON)  # type: ignore[arg-type]
    if CUE_TASK_ID not in gym.registry:  # it ends itself after the answer: no time limit of its own
        gym.register(id=CUE_TASK_ID, entry_point=CueRecallEnv)  # type: ignore[arg-type]


def cue_demos(
    episodes: int, noise: float = 0.0, seed: int = 0, delay: int = CUE_DELAY, name: str | None = None
) -> Demonstrations:
    """Demonstrations of ``uidil/CueRecall-v0``: the demonstrator holds a = c (the cue) from the first step to the
    answer, with Gaussian action noise ``noise`` (a labelled single source); episode ``i`` is reset with seed
    ``seed * 1000 + i``."""
    register()
    env = gym.make(CUE_TASK_ID, delay=delay)
    rng = np.random.default_rng(seed)
    obs_l, act_l, nxt_l, rew_l, term_l = [], [], [], [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed * 1000 + ep)
        cue, done = float(obs[0]), False
        while not done:
            act = np.array([cue + noise * rng.standard_normal()], np.float32)
            nxt, r, term, trunc, _ = env.step(act)
            obs_l.append(obs)
            act_l.append(act)
            nxt_l.append(nxt)
            rew_l.append(r)
            term_l.append(term)
            obs, done = nxt, term or trunc
    env.close()
    n = len(obs_l)
    return _one_source(obs_l, act_l, nxt_l, rew_l, term_l, [False] * n, name or f"cue-noise{noise}", CUE_TASK_ID)


def scripted_demos(episodes: int, noise: float = 0.0, seed: int = 0, name: str | None = None) -> Demonstrations:
    """Demonstrations of the expert with Gaussian action noise ``noise`` (a labelled single source)."""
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
    return _one_source(obs_l, act_l, nxt_l, rew_l, [False] * n, trunc_l, name or f"expert-noise{noise}", TASK_ID)


def _one_source(obs, act, nxt, rew, term, trunc, name: str, task: str) -> Demonstrations:
    """Recorded steps (lists, one entry a step, episodes in order) as a labelled single-source set."""
    n = len(obs)
    return Demonstrations(
        observations=np.array(obs, np.float32),
        actions=np.array(act, np.float32),
        next_observations=np.array(nxt, np.float32),
        next_known=np.ones(n, bool),
        terminated=np.array(term, bool),
        truncated=np.array(trunc, bool),
        rewards=np.array(rew, np.float32),
        source=np.zeros(n, np.int64),
        source_names=(name,),
        task=task,
    )
