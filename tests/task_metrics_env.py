"""A task that reports task metrics (tests/test_task_metrics.py): the toy PointGoal task, whose info at every step
says how many steps the episode has taken (``task/steps``), whether the point has come within 0.5 of the goal yet
(``task/reached``) and at which step it first did (``task/first_reach_step``, NaN before): the shape of Nut
Assembly's reach metrics (``uidil.envs.robosuite_nut``)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from uidil.envs.toy import HORIZON, PointGoalEnv


class ReachEnv(PointGoalEnv):
    def reset(self, *, seed=None, options=None):
        self.t, self.first = 0, math.nan
        return super().reset(seed=seed, options=options)

    def step(self, action):
        obs, reward, term, trunc, info = super().step(action)
        self.t += 1
        if math.isnan(self.first) and np.linalg.norm(self.x) < 0.5:
            self.first = float(self.t)
        info = {
            "task/steps": self.t,
            "task/reached": float(not math.isnan(self.first)),
            "task/first_reach_step": self.first,
        }
        return obs, reward, term, trunc, info


if "Reach-v0" not in gym.registry:
    gym.register(id="Reach-v0", entry_point=ReachEnv, max_episode_steps=HORIZON)
