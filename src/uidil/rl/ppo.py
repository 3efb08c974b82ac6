"""Proximal policy optimisation (Schulman et al. 2017), clipped surrogate, for the same networks."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from uidil.nets import GaussianPolicy, ValueNet, adam, gaussian_entropy
from uidil.rl.common import Rollout, update_inputs


@dataclass
class PPOConfig:
    gamma: float = 0.995
    gae_lambda: float = 0.97
    lr: float = 3e-4
    epochs: int = 10
    minibatch: int = 250
    clip: float = 0.2
    value_coef: float = 0.5
    max_grad_norm: float = 0.5
    bootstrap_truncation: bool = True
    #: weight of the policy's entropy bonus (0: none)
    entropy_coef: float = 0.0


class PPO:
    """Generator learner: ``update(rollout) -> metrics``, rewards already set on the rollout."""

    def __init__(self, policy: GaussianPolicy, value: ValueNet, config: PPOConfig, seed: int = 0) -> None:
        self.policy, self.value, self.cfg = policy, value, config
        self.params = list(policy.parameters()) + list(value.v.parameters())
        self.opt = adam(self.params, lr=config.lr, eps=1e-5)
        self.gen = torch.Generator().manual_seed(seed)

    def update(self, batch: Rollout, aux: Callable[[], torch.Tensor] | None = None) -> dict[str, float]:
        """``epochs`` passes of clipped-surrogate minibatch steps; ``aux``: a term of the policy's parameters to
        maximise beside the surrogate at every minibatch step, e.g. :class:`uidil.rl.bc_term.BCTerm`'s."""
        cfg = self.cfg
        obs, act, adv_all, ret = update_inputs(self.value, batch, cfg)
        logp_old = torch.as_tensor(batch.flat("log_probs"), device=obs.device)
        n = len(obs)
        clip_frac = kl = pl = vl = 0.0
        for _ in range(cfg.epochs):
            perm = torch.randperm(n, generator=self.gen).to(obs.device)
            for i in range(0, n, cfg.minibatch):
                idx = perm[i : i + cfg.minibatch]
                adv = adv_all[idx]
                adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                logratio = self.policy.log_prob(obs[idx], act[idx]) - logp_old[idx]
                ratio = torch.exp(logratio)
                # -E[min(r A, clip(r, 1 - eps, 1 + eps) A)]
                policy_loss = -torch.min(ratio * adv, torch.clamp(ratio, 1 - cfg.clip, 1 + cfg.clip) * adv).mean()
                value_loss = (self.value(obs[idx]) - ret[idx]).pow(2).mean()
                loss = policy_loss + cfg.value_coef * value_loss
                if cfg.entropy_coef:
                    mean, log_std = self.policy(obs[idx])
                    loss = loss - cfg.entropy_coef * gaussian_entropy(mean, log_std).mean()
                if aux is not None:
                    loss = loss - aux()
                self.opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(self.params, cfg.max_grad_norm)
                self.opt.step()
                with torch.no_grad():
                    clip_frac = float(((ratio - 1).abs() > cfg.clip).float().mean())
                    kl = float(((ratio - 1) - logratio).mean())
                pl, vl = float(policy_loss.detach()), float(value_loss.detach())
        return {
            "policy/loss": pl,
            "policy/kl": kl,
            "policy/clip_frac": clip_frac,
            "value/loss": vl,
            "policy/std": float(torch.exp(self.policy.log_std.detach()).mean()),
        }

    def state_dict(self) -> dict:
        return {"opt": self.opt.state_dict(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.opt.load_state_dict(state["opt"])
        self.gen.set_state(state["gen"])
