"""A behavioural-cloning term kept in the policy objective of an RL learner (issue 38 item 4), as DAPG
(Rajeswaran et al., RSS 2018) and "GAIL + BC" (Jena et al., 2020) keep what cloning found while the agent learns
from its own reward:

    J(theta) = L_PG(theta) + lambda_k * E_{(s, a) ~ D}[log pi_theta(a | s)],    lambda_k = lambda_0 * decay^k

at learner iteration k (DAPG's lambda_0 lambda_1^k, without its advantage scaling). ``BCTerm`` draws a fixed
minibatch of demonstration pairs per iteration from its own generator, so the learner's other random draws are the
same with or without it, and ``weight 0`` is exactly the learner without it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from uidil.errors import UidError
from uidil.nets import GaussianPolicy, gaussian_log_prob


def bc_weight(iteration: int, weight: float, decay: float) -> float:
    """lambda_k = lambda_0 * decay^k: the BC term's weight at learner iteration ``k`` (``decay`` in (0, 1])."""
    return float(weight) * float(decay) ** int(iteration)


def bc_objective(mean: Tensor, log_std: Tensor, act: Tensor, weight: float) -> Tensor:
    """lambda * E[log pi(a | s)] over demonstration pairs: ``mean`` [B, A] and ``log_std`` [A] of the policy at the
    pairs' states, ``act`` [B, A] their actions. A quantity to maximise, added to the learner's surrogate."""
    return weight * gaussian_log_prob(mean, log_std, act).mean()


class BCTerm:
    """The term for one run: ``term(iteration)`` gives a function of the current policy parameters (what the
    learner maximises beside its surrogate: :func:`bc_objective` on this iteration's minibatch at weight
    lambda_k), or None once lambda_k is below ``floor`` (the term then costs nothing)."""

    def __init__(
        self,
        policy: GaussianPolicy,
        obs: np.ndarray,
        act: np.ndarray,
        weight: float,
        decay: float,
        batch: int = 1024,
        seed: int = 0,
        floor: float = 1e-6,
    ) -> None:
        if weight < 0 or not 0 < decay <= 1:
            raise UidError(f"the BC term needs a weight >= 0 and a decay in (0, 1], got {weight} and {decay}")
        if len(obs) == 0 or len(obs) != len(act):
            raise UidError(f"the BC term needs demonstration pairs, got {len(obs)} observations, {len(act)} actions")
        self.policy, self.weight, self.decay, self.batch, self.floor = policy, weight, decay, int(batch), floor
        self.obs = torch.as_tensor(np.asarray(obs, np.float32))
        self.act = torch.as_tensor(np.asarray(act, np.float32))
        self.gen = torch.Generator().manual_seed(int(seed) + 7919)

    def __call__(self, iteration: int) -> Callable[[], Tensor] | None:
        w = bc_weight(iteration, self.weight, self.decay)
        if w < self.floor:
            return None
        n = len(self.obs)
        idx = torch.randint(n, (min(self.batch, n),), generator=self.gen) if n > self.batch else torch.arange(n)
        device = self.policy.log_std.device  # --device: the networks may live on a GPU
        obs, act = self.obs[idx].to(device), self.act[idx].to(device)

        def term() -> Tensor:
            mean, log_std = self.policy(obs)
            return bc_objective(mean, log_std, act, w)

        return term

    def state_dict(self) -> dict:
        return {"gen": self.gen.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self.gen.set_state(state["gen"])
