"""Trust-region policy optimisation (Schulman et al. 2015) with the UID paper's settings.

Appendix: batch 5,000 transitions, gamma 0.995, GAE lambda 0.97, max KL 0.01, two 100-unit tanh
layers for policy and value, value function fitted with Adam 3e-4 for 3 epochs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from uidil.nets import GaussianPolicy, ValueNet, adam, gaussian_entropy, gaussian_kl, gaussian_log_prob
from uidil.rl.common import Rollout, fit_value, update_inputs


@dataclass
class TRPOConfig:
    gamma: float = 0.995
    gae_lambda: float = 0.97
    max_kl: float = 0.01
    cg_iters: int = 10
    cg_damping: float = 0.1
    line_search_steps: int = 10
    value_lr: float = 3e-4
    value_epochs: int = 3
    value_minibatch: int = 256
    #: Fisher-vector products on every k-th sample of the batch (OpenAI baselines' TRPO uses 5):
    #: the curvature estimate needs far fewer samples than the gradient, and CG dominates the cost.
    fvp_subsample: int = 5
    bootstrap_truncation: bool = True
    #: weight of the policy's entropy in the surrogate (0: none, the paper; the UID authors' code: 1e-4)
    entropy_coef: float = 0.0


def flat_params(module: nn.Module) -> torch.Tensor:
    return torch.cat([p.data.reshape(-1) for p in module.parameters()])


def set_flat_params(module: nn.Module, flat: torch.Tensor) -> None:
    i = 0
    for p in module.parameters():
        n = p.numel()
        p.data.copy_(flat[i : i + n].view_as(p))
        i += n


def conjugate_gradient(fvp, b: torch.Tensor, iters: int, tol: float = 1e-10) -> torch.Tensor:
    """Solve F x = b for x with F available only as a product ``fvp(v) = F v``."""
    x = torch.zeros_like(b)
    r, p = b.clone(), b.clone()
    rr = r @ r
    for _ in range(iters):
        Fp = fvp(p)
        a = rr / (p @ Fp)
        x += a * p
        r -= a * Fp
        new_rr = r @ r
        if new_rr < tol:
            break
        p = r + (new_rr / rr) * p
        rr = new_rr
    return x


class TRPO:
    """Generator learner: ``update(rollout) -> metrics``, rewards already set on the rollout."""

    def __init__(self, policy: GaussianPolicy, value: ValueNet, config: TRPOConfig, seed: int = 0) -> None:
        self.policy, self.value, self.cfg = policy, value, config
        self.value_opt = adam(value.v.parameters(), lr=config.value_lr)
        self.gen = torch.Generator().manual_seed(seed)

    def update(self, batch: Rollout) -> dict[str, float]:
        cfg = self.cfg
        obs, act, adv, ret = update_inputs(self.value, batch, cfg)
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        params = [p for p in self.policy.parameters()]
        with torch.no_grad():
            mean_old, log_std_old = self.policy(obs)
            logp_old = gaussian_log_prob(mean_old, log_std_old, act)

        def surrogate() -> torch.Tensor:
            mean, log_std = self.policy(obs)
            # E[pi(a|s) / pi_old(a|s) * A] (+ c H[pi])
            surr = (torch.exp(gaussian_log_prob(mean, log_std, act) - logp_old) * adv).mean()
            if cfg.entropy_coef:
                surr = surr + cfg.entropy_coef * gaussian_entropy(mean, log_std).mean()
            return surr

        def mean_kl(sub: slice = slice(None)) -> torch.Tensor:
            mean, log_std = self.policy(obs[sub])
            return gaussian_kl(mean_old[sub], log_std_old, mean, log_std).mean()

        loss = surrogate()
        g = torch.cat([x.reshape(-1) for x in torch.autograd.grad(loss, params)])
        kl_grads = torch.autograd.grad(mean_kl(slice(None, None, cfg.fvp_subsample)), params, create_graph=True)
        flat_kl_grad = torch.cat([x.reshape(-1) for x in kl_grads])

        def fvp(v: torch.Tensor) -> torch.Tensor:
            hv = torch.autograd.grad(flat_kl_grad @ v, params, retain_graph=True)
            return torch.cat([x.reshape(-1) for x in hv]) + cfg.cg_damping * v

        step_dir = conjugate_gradient(fvp, g, cfg.cg_iters)
        shs = 0.5 * (step_dir @ fvp(step_dir))
        step = step_dir * torch.sqrt(cfg.max_kl / (shs + 1e-12))
        expected = float(g @ step)
        old = flat_params(self.policy)
        old_loss = float(loss.detach())
        accepted, kl_val, frac = False, 0.0, 1.0
        with torch.no_grad():
            for _ in range(cfg.line_search_steps):
                set_flat_params(self.policy, old + frac * step)
                new_loss, kl_val = float(surrogate()), float(mean_kl())
                if kl_val <= 1.5 * cfg.max_kl and new_loss - old_loss > 0:
                    accepted = True
                    break
                frac *= 0.5
            if not accepted:
                set_flat_params(self.policy, old)
                kl_val = 0.0
        v_loss = fit_value(self.value, self.value_opt, obs, ret, cfg.value_epochs, cfg.value_minibatch, self.gen)
        return {
            "policy/kl": kl_val,
            "policy/improvement": float(new_loss - old_loss) if accepted else 0.0,
            "policy/expected_improvement": expected,
            "policy/step_accepted": float(accepted),
            "policy/std": float(torch.exp(self.policy.log_std.detach()).mean()),
            "value/loss": v_loss,
        }

    def state_dict(self) -> dict:
        return {"value_opt": self.value_opt.state_dict(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.value_opt.load_state_dict(state["value_opt"])
        self.gen.set_state(state["gen"])
