"""Tasks for the reward-channel test (tests/test_train.py): HalfCheetah-v5 behind a reward wrapper that passes
the reward through (``reward_channel:Same-v5``) or replaces it by a constant (``reward_channel:Constant-v5``).
Termination and observations are the task's own, so a method that reads no environment reward trains the same
policy on both, bit for bit."""

from __future__ import annotations

import gymnasium as gym


class _Reward(gym.RewardWrapper):
    def __init__(self, env: gym.Env, constant: float | None) -> None:
        super().__init__(env)
        self.constant = constant

    def reward(self, reward):
        return reward if self.constant is None else self.constant


def _same(**kwargs):
    return _Reward(gym.make("HalfCheetah-v5", **kwargs).unwrapped, None)


def _constant(**kwargs):
    return _Reward(gym.make("HalfCheetah-v5", **kwargs).unwrapped, 1.0)


for _id, _entry in (("Same-v5", _same), ("Constant-v5", _constant)):
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=1000)
