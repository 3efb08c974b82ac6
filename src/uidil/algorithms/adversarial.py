"""The adversarial component of the online loop (Algorithm 1 of the UID paper, and GAIL's).

Each iteration of :class:`uidil.algorithms.online.OnlineTrainer` with an adversarial method hands the
agent's batch to :class:`AdversarialImitation`, which re-estimates the demonstration weights when
the method declares them, runs several discriminator updates (demonstration pairs against the agent
batch, plus the method's extra inputs) and relabels the batch with the discriminator's reward.

The method's pieces (loss, reward map, weights, extra inputs; its row, :class:`uidil.algorithms.method_types.Method`) are
pure functions; this component holds every piece of state they act on: the discriminator and its
optimiser, the weights tensor, the extra inputs. The random generator is the loop's.

The discriminator only ever sees ``demos.without_labels()``; the source of each transition and its
reward stay with :class:`SourceAnalysis`, which reads them for metrics and never feeds training;
only a method that declares ``reads_quality`` receives the labelled set (in its ``weights.initial``
or ``extra_inputs``; the others get None there).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, cast

import numpy as np
import torch

from uidil.algorithms.method_types import Method
from uidil.config import TrainConfig
from uidil.data import Demonstrations
from uidil.nets import Discriminator, FixedNorm, GaussianPolicy, adam
from uidil.objectives.losses import ExtraInputs

#: demonstration pairs scored per alpha estimate (``--alpha-estimate bbe``)
ALPHA_SAMPLE = 5000
#: weight of each new estimate in alpha (an exponential moving average over iterations)
ALPHA_MOMENTUM = 0.2
#: ``disc_input(obs [B, d], actions [B, a]) -> x [B, d + a]``: pairs as the discriminator sees them (the online
#: loop's :meth:`uidil.algorithms.pairs.PairView.tensor`)
DiscInput = Callable[[np.ndarray, np.ndarray], torch.Tensor]


class SourceAnalysis:
    """Discriminator verdicts per demonstration source; reads hidden labels, never trains anything."""

    def __init__(self, labelled: Demonstrations, disc_input: DiscInput) -> None:
        self.names = list(labelled.source_names)
        self.x = disc_input(labelled.observations, labelled.actions)
        self.source = cast(np.ndarray, labelled.source)  # Demonstrations.__post_init__ always sets source

    @torch.no_grad()
    def __call__(self, disc: Discriminator) -> dict[str, float]:
        logits = disc(self.x).cpu().numpy()
        out = {}
        for k, name in enumerate(self.names):
            mask = self.source == k
            if mask.any():
                # share of this source's pairs the discriminator calls "demonstration"
                out[f"disc/p_demo/{name}"] = float((logits[mask] > 0).mean())
                out[f"disc/D_mean/{name}"] = float((1 / (1 + np.exp(-logits[mask]))).mean())
        return out


class AdversarialImitation:
    """Discriminator, its objective and reward map, and the method's demonstration weights and
    extra inputs, for one run.

    ``labelled``: the training set with its hidden labels (read only by :class:`SourceAnalysis`
    and by methods that declare ``reads_quality``); ``demos``: the same rows without labels;
    ``rng``: the loop's generator (demonstration minibatches, extra-input minibatches).
    """

    def __init__(
        self,
        cfg: TrainConfig,
        method: Method,
        labelled: Demonstrations | None,
        demos: Demonstrations,
        disc_input: DiscInput,
        rng: np.random.Generator,
    ) -> None:
        self.cfg, self.method, self.rng = cfg, method, rng
        self.demo_x = disc_input(demos.observations, demos.actions)
        device = self.demo_x.device  # disc_input puts the pairs on the networks' device (--device)
        self.demo_obs = torch.as_tensor(demos.observations, device=device)
        self.demo_act = torch.as_tensor(demos.actions, device=device)
        x = self.demo_x.cpu().numpy()
        self.disc = Discriminator(
            self.demo_x.shape[1] - demos.act_dim,
            demos.act_dim,
            cfg.hidden,
            norm=FixedNorm(x.mean(0), x.std(0)),
            heads=method.heads,
        ).to(device)
        self.disc_opt = adam(self.disc.parameters(), lr=cfg.disc_lr)
        #: the class prior the loss uses: --alpha, re-estimated every iteration with --alpha-estimate bbe
        self.alpha = float(cfg.alpha)
        objective, reward_map = method.objective(cfg), method.reward_map(cfg)
        assert objective is not None and reward_map is not None, f"{method.name} has no discriminator loss"
        self.objective, self.reward_map = objective, reward_map
        self.analysis = SourceAnalysis(labelled, disc_input) if labelled is not None else None
        #: metrics of the pieces built before training (logged with every evaluation)
        self.setup_metrics: dict[str, float] = {}
        #: per-demonstration weights of the discriminator's demonstration term [N] (None: uniform)
        self.weights: torch.Tensor | None = None
        # only methods that declare they read demonstration quality receive the labelled set
        quality = labelled if method.reads_quality else None
        spec = method.weights
        if spec is not None and spec.initial is not None:
            self.weights, m = spec.initial(cfg, quality, self.demo_x)
            self.setup_metrics.update(m)
        if spec is not None and spec.from_demos is not None:  # scores of the unlabeled set
            self.weights, m = spec.from_demos(cfg, demos, self.demo_x)
            self.setup_metrics.update(m)
        self.extra: ExtraInputs | None = None
        if method.extra_inputs is not None:
            self.extra = method.extra_inputs(cfg, quality, self.demo_x)
        elif method.extra_from_demos is not None:  # built from the unlabeled set (uid-ref, ril-co)
            self.extra = method.extra_from_demos(cfg, demos, self.demo_x, disc_input)
        if self.extra is not None:
            self.setup_metrics.update(self.extra.metrics)

    @torch.no_grad()
    def update_weights(self, policy: GaussianPolicy, step: int) -> dict[str, float]:
        """Re-estimate the weights by the method's rule, unless frozen (always at least once)."""
        spec = self.method.weights
        if spec is None or spec.update is None:
            return {}
        frozen_key = f"{self.method.name}/frozen"
        if self.weights is not None and spec.frozen(self.cfg, step):
            return {frozen_key: 1.0}
        logits = self.disc(self.demo_x)
        logp = policy.log_prob(self.demo_obs, self.demo_act)
        self.weights, metrics = spec.update(logits, logp, self.cfg)
        return {frozen_key: 0.0, **metrics}

    @torch.no_grad()
    def estimate_alpha(self, agent_x: torch.Tensor) -> dict[str, float]:
        """``--alpha-estimate bbe``: the share of the demonstrations like the agent, by Best Bin Estimation
        (:func:`uidil.objectives.mpe.bbe`) on the discriminator's agent-ness (minus its logit) of this
        iteration's agent batch (not yet trained on) and of up to :data:`ALPHA_SAMPLE` demonstration pairs;
        the loss then uses alpha <- (1 - ALPHA_MOMENTUM) alpha + ALPHA_MOMENTUM * estimate."""
        from uidil.objectives.mpe import bbe

        if self.cfg.alpha_estimate != "bbe":
            return {}
        n = len(self.demo_x)
        idx = self.rng.choice(n, min(n, ALPHA_SAMPLE), replace=False) if n > ALPHA_SAMPLE else np.arange(n)
        demo = -self.disc(self.demo_x[torch.as_tensor(idx, device=self.demo_x.device)]).cpu().numpy()
        share = 0.0 if self.extra is None else self.extra.negative_share
        if share > 0:  # uid-ref: the negative class is (1 - share) agent + share reference
            assert self.extra is not None
            n_ref = int(round(share * len(agent_x)))
            ref = self.extra.x[torch.as_tensor(self.rng.integers(0, len(self.extra.x), n_ref), device=agent_x.device)]
            keep = torch.as_tensor(
                self.rng.choice(len(agent_x), len(agent_x) - n_ref, replace=False), device=agent_x.device
            )  # at random: the batch is time-major
            agent_x = torch.cat([agent_x[keep], ref])
        agent = -self.disc(agent_x).cpu().numpy()
        est = bbe(agent, demo)
        self.use_alpha(float(np.clip((1 - ALPHA_MOMENTUM) * self.alpha + ALPHA_MOMENTUM * est, 0.0, 1.0)))
        return {"uid/alpha_estimate": est, "uid/alpha": self.alpha}

    def use_alpha(self, alpha: float) -> None:
        """The loss from now on with class prior ``alpha`` (the objective rebuilt from the configuration)."""
        self.alpha = alpha
        objective = self.method.objective(dataclasses.replace(self.cfg, alpha=alpha))
        assert objective is not None
        self.objective = objective

    def update_discriminator(self, agent_x: torch.Tensor) -> dict[str, float]:
        """``disc_updates`` steps, each on ``disc_batch`` demonstration pairs against the agent batch.
        A method whose weights declare ``sample_kept`` (gail-filter) draws them from the pairs of positive
        weight only: its discarded episodes would only shrink the batch; the others draw from every pair."""
        metrics: dict[str, float] = {}
        pool = None
        spec = self.method.weights
        if spec is not None and spec.sample_kept and self.weights is not None:
            pool = torch.nonzero(self.weights > 0).squeeze(-1)
        n_demo = len(self.demo_x) if pool is None else len(pool)
        for _ in range(self.cfg.disc_updates):
            idx = torch.as_tensor(self.rng.integers(0, n_demo, self.cfg.disc_batch), device=self.demo_x.device)
            if pool is not None:
                idx = pool[idx]
            w = None if self.weights is None else self.weights[idx]
            extra = None if self.extra is None else self.extra.sample(self.rng, len(idx), demo_idx=idx)
            loss, metrics = self.objective(self.disc, self.demo_x[idx], agent_x, w, extra)
            self.disc_opt.zero_grad()
            loss.backward()
            self.disc_opt.step()
        return {f"disc/{k}": v for k, v in metrics.items()}

    def update(self, agent_x: torch.Tensor, policy: GaussianPolicy, step: int) -> dict[str, float]:
        """One iteration's discriminator work on the agent batch ``agent_x`` [B, d + a]."""
        metrics = self.update_weights(policy, step)
        metrics.update(self.estimate_alpha(agent_x))
        metrics.update(self.update_discriminator(agent_x))
        return metrics

    @torch.no_grad()
    def reward(self, agent_x: torch.Tensor) -> np.ndarray:
        """The policy's reward [B] for the agent pairs, from the discriminator's logits."""
        return self.reward_map(self.disc(agent_x)).cpu().numpy()

    def evaluation_metrics(self) -> dict[str, float]:
        """The discriminator's verdict per hidden source (analysis only) and the setup metrics."""
        return {**(self.analysis(self.disc) if self.analysis else {}), **self.setup_metrics}

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        return {
            "disc": self.disc.state_dict(),
            "disc_opt": self.disc_opt.state_dict(),
            "demo_w": self.weights,
            "alpha": self.alpha,
        }

    def load_state_dict(self, s: dict[str, Any]) -> None:
        self.disc.load_state_dict(s["disc"])
        self.disc_opt.load_state_dict(s["disc_opt"])
        self.weights = s["demo_w"]
        if self.cfg.alpha_estimate == "bbe" and "alpha" in s:
            self.use_alpha(float(s["alpha"]))
