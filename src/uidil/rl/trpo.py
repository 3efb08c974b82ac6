"""Trust-region policy optimisation (Schulman et al. 2015) with the UID paper's settings.

Appendix: batch 5,000 transitions, gamma 0.995, GAE lambda 0.97, max KL 0.01, two 100-unit tanh
layers for policy and value, value function fitted with Adam 3e-4 for 3 epochs.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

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
    #: with more than one torch thread for the updates (one run using the machine's cores), fit the value
    #: function in a second thread beside the policy step, each on one torch thread (the same numbers as
    #: --torch-threads 1, in less time); False: one after the other on every thread
    overlap_value_fit: bool = True
    #: the policy's std in the trust region: "tied" (the KL's old log-std is the live parameter, so the KL and
    #: the Fisher products see the mean only and the std moves by the damped gradient; every result so far)
    #: or "full" (the old log-std frozen, the KL of both moments as in Schulman et al. 2015)
    kl_std: str = "tied"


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

    def update(self, batch: Rollout, aux: Callable[[], torch.Tensor] | None = None) -> dict[str, float]:
        """One TRPO update; ``aux``: a term of the policy's parameters to maximise beside the surrogate, e.g.
        :class:`uidil.rl.bc_term.BCTerm`'s (None: TRPO as it is)."""
        cfg = self.cfg
        obs, act, adv, ret = update_inputs(self.value, batch, cfg)
        threads = torch.get_num_threads()

        def fit_v() -> float:
            return fit_value(self.value, self.value_opt, obs, ret, cfg.value_epochs, cfg.value_minibatch, self.gen)

        if not (cfg.overlap_value_fit and threads > 1 and obs.device.type == "cpu"):
            metrics = self.policy_step(obs, act, adv, aux)
            return {**metrics, "value/loss": fit_v()}
        # The policy step and the value fit read the same batch and write disjoint parameters (the fit has its
        # own generator): with more than one core for the updates, fit the value in a second thread beside
        # the policy step, each on one torch thread (torch's operators release the GIL). The result is bit
        # for bit that of the two in sequence on one thread (tests/test_rl.py), i.e. of --torch-threads 1.
        out: dict[str, Any] = {}

        def fit() -> None:
            torch.set_num_threads(1)
            try:
                out["v_loss"] = fit_v()
            except BaseException as exc:  # re-raised in the caller's thread
                out["error"] = exc

        torch.set_num_threads(1)
        worker = threading.Thread(target=fit, name="trpo-value-fit")
        worker.start()
        try:
            metrics = self.policy_step(obs, act, adv, aux)
        finally:
            worker.join()
            torch.set_num_threads(threads)
        if "error" in out:
            raise out["error"]
        return {**metrics, "value/loss": out["v_loss"]}

    def policy_step(
        self, obs: torch.Tensor, act: torch.Tensor, adv: torch.Tensor, aux: Callable[[], torch.Tensor] | None = None
    ) -> dict[str, float]:
        """The natural-gradient step on the surrogate (plus ``aux()`` where given: its gradient joins the
        surrogate's and the line search asks the sum to improve) within the KL trust region (conjugate gradient,
        line search)."""
        cfg = self.cfg
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        params = [p for p in self.policy.parameters()]
        # one forward pass gives the old distribution and the surrogate to differentiate
        mean, log_std = self.policy(obs)
        mean_old = mean.detach()
        # the policy returns its log-std parameter itself: as "old" it is the live parameter (kl_std "tied",
        # this project's TRPO so far: the KL and its curvature see the mean only) or a frozen copy ("full")
        log_std_old = log_std.detach().clone() if cfg.kl_std == "full" else log_std
        with torch.no_grad():
            logp_old = gaussian_log_prob(mean_old, log_std_old, act)

        def surrogate(mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
            # E[pi(a|s) / pi_old(a|s) * A] (+ c H[pi])
            surr = (torch.exp(gaussian_log_prob(mean, log_std, act) - logp_old) * adv).mean()
            if cfg.entropy_coef:
                surr = surr + cfg.entropy_coef * gaussian_entropy(mean, log_std).mean()
            return surr

        def mean_kl(sub: slice = slice(None)) -> torch.Tensor:
            mean, log_std = self.policy(obs[sub])
            return gaussian_kl(mean_old[sub], log_std_old, mean, log_std).mean()

        loss = surrogate(mean, log_std)
        if aux is not None:
            loss = loss + aux()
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
                mean, log_std = self.policy(obs)  # one forward pass for the surrogate and the KL
                new_loss = float(surrogate(mean, log_std) + (aux() if aux is not None else 0.0))
                kl_val = float(gaussian_kl(mean_old, log_std_old, mean, log_std).mean())
                if kl_val <= 1.5 * cfg.max_kl and new_loss - old_loss > 0:
                    accepted = True
                    break
                frac *= 0.5
            if not accepted:
                set_flat_params(self.policy, old)
                kl_val = 0.0
        return {
            "policy/kl": kl_val,
            "policy/improvement": float(new_loss - old_loss) if accepted else 0.0,
            "policy/expected_improvement": expected,
            "policy/step_accepted": float(accepted),
            "policy/std": float(torch.exp(self.policy.log_std.detach()).mean()),
        }

    def state_dict(self) -> dict:
        return {"value_opt": self.value_opt.state_dict(), "gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.value_opt.load_state_dict(state["value_opt"])
        self.gen.set_state(state["gen"])
