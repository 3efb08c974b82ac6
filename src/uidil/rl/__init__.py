"""Generator learners behind one interface: ``learner.update(rollout) -> metrics``, found by name in
:data:`GENERATORS` (``--learner``), each with the run settings its configuration takes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uidil.rl.common import Rollout, compute_gae
from uidil.rl.ppo import PPO, PPOConfig
from uidil.rl.trpo import TRPO, TRPOConfig


@dataclass(frozen=True)
class Generator:
    """One ``--learner``: its class, its configuration's class, and ``settings``: each configuration field with
    the run setting (:class:`uidil.config.TrainConfig` field) it is read from; the configuration's other fields
    keep their defaults."""

    learner: type
    config: type
    settings: tuple[tuple[str, str], ...]

    def build(self, policy: Any, value: Any, run_cfg: Any, seed: int) -> TRPO | PPO:
        """The learner of ``policy`` and ``value`` with ``run_cfg``'s settings."""
        config = self.config(**{field: getattr(run_cfg, setting) for field, setting in self.settings})
        return self.learner(policy, value, config, seed=seed)


_SHARED = (
    ("gamma", "gamma"),
    ("gae_lambda", "gae_lambda"),
    ("bootstrap_truncation", "bootstrap_truncation"),
    ("entropy_coef", "entropy_coef"),
)
#: ``--learner`` name -> :class:`Generator` (the names are :data:`uidil.config.LEARNER_NAMES`)
GENERATORS: dict[str, Generator] = {
    "trpo": Generator(TRPO, TRPOConfig, (*_SHARED, ("max_kl", "max_kl"), ("kl_std", "trpo_kl_std"))),
    "ppo": Generator(PPO, PPOConfig, _SHARED),
}
LEARNERS = tuple(GENERATORS)

__all__ = ["GENERATORS", "LEARNERS", "PPO", "PPOConfig", "Generator", "Rollout", "TRPO", "TRPOConfig", "compute_gae"]
