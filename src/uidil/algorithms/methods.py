"""The methods ``uid train --method`` knows.

An adversarial method is a composition of declared pieces, all of them pure functions of their
arguments; the online loop (:mod:`uidil.algorithms.online`, its adversarial component
:class:`uidil.algorithms.adversarial.AdversarialImitation`) owns every piece of state and calls them:

- ``loss(cfg)``: the discriminator's logit loss (:mod:`uidil.objectives`), lifted by ``on_logits``
  and wrapped by a gradient penalty in one place (:meth:`Method.objective`);
- ``reward(cfg)``: the map from discriminator logits to the policy's reward;
- ``weights``: per-demonstration weights of the loss's demonstration term (:class:`WeightsSpec`:
  2IWIL's fixed importance weights, WGAIL's re-estimated ones);
- ``extra_inputs(cfg, labelled, demo_x)``: further inputs of the loss built once from the labelled
  training set (IC-GAIL's confidence-labelled subset), sampled by the loop for every update.

A new loss is therefore one function in :mod:`uidil.objectives.losses` plus one row of
:data:`METHODS`; a new offline method, one ``fit(job)`` function plus one row.

This module is the row table, above the modules that implement the methods: each row holds its functions
themselves (an offline row's ``fit`` from :mod:`uidil.algorithms.offline`, a reward row's ``prepare`` from
:mod:`uidil.algorithms.reward_learning`, the adversarial pieces below), and those modules import only the row's
type, :mod:`uidil.algorithms.method_types`. Modules above look a method up here (:func:`get_method`) and ask its
row what they need (``tests/test_imports.py`` checks both: no import circle, no method name compared outside
the registry).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from uidil.algorithms.bc import effective_sample_fraction
from uidil.algorithms.confidence import confidence_weights, importance_weights, label_confidence
from uidil.algorithms.method_types import SETUP_ENV_STEPS, Method, RewardMap, WeightsSpec, gail_reward
from uidil.algorithms.offline import (
    SELECT_KINDS,
    fit_bc_filter_method,
    fit_bc_method,
    fit_bc_select_method,
    fit_bc_weight_method,
    fit_bcnd_method,
    fit_cobc_method,
)
from uidil.algorithms.reward_learning import bc_policy, prepare_drex, prepare_trex
from uidil.algorithms.rex import drex_rollouts
from uidil.algorithms.scoring import episode_weights, scores_for, top_episodes
from uidil.envs.registry import task_spec
from uidil.errors import UidError, unknown_name
from uidil.nets import NumpyActor
from uidil.objectives import get_divergence, uid_loss
from uidil.objectives.fdiv import bounded_critic
from uidil.objectives.icgail import icgail_logit_loss, icgail_prior
from uidil.objectives.losses import (
    ExtraInputs,
    Objective,
    fgan_loss,
    pu_gail_loss,
    uid_wail_authors_loss,
)
from uidil.objectives.rilco import ril_co_loss, ril_co_objective, ril_co_reward

if TYPE_CHECKING:
    from uidil.config import TrainConfig
    from uidil.data import Demonstrations


def score_weights(cfg: TrainConfig, demos: Demonstrations, demo_x: Tensor) -> tuple[Tensor, dict[str, float]]:
    """``gail-filter`` / ``gail-weight``: per-demonstration weights of GAIL's demonstration term from
    the unlabeled set's scores (:mod:`uidil.algorithms.scoring`): 1 on the best-scoring episodes holding
    ``keep_share`` of the transitions and 0 elsewhere (filter), or the episode weights of
    ``score_temperature`` (weight); rescaled to mean 1."""
    spec = task_spec(cfg.task, cfg.env_kwargs)
    scores = scores_for(cfg, demos, spec.action_low, spec.action_high)
    if cfg.method == "gail-filter":
        w = np.zeros(demos.n)
        w[top_episodes(demos, scores, cfg.keep_share)] = 1.0
        w /= w.mean()
    else:
        w = episode_weights(demos, scores, cfg.score_temperature)
    return (
        torch.as_tensor(w, dtype=torch.float32, device=demo_x.device),
        {"score/weight_ess": effective_sample_fraction(w), "score/kept_share": float((w > 0).mean())},
    )


#: uid-ref's reference: rollouts of the BC policy at D-REX's noise levels, less the noiseless one (which
#: is the whole mixture again, the fixed point the reference is there to move away from)
REFERENCE_NOISE = (0.25, 0.5, 0.75, 1.0)


def reference_inputs(cfg: TrainConfig, demos: Demonstrations, demo_x: Tensor, disc_input: Any) -> ExtraInputs:
    """``uid-ref``: the reference half of UID's negative class, built once without labels: behavioural
    cloning on the unlabeled demonstrations (as D-REX), ``drex_episodes`` rollouts of it at each epsilon of
    :data:`REFERENCE_NOISE` (epsilon-greedy uniform actions), their (s, a) pairs as the discriminator sees
    them. The rollouts' returns are logged (``ref/return_eps*``) and never read."""
    policy, _ = bc_policy(cfg, demos)
    r = drex_rollouts(
        NumpyActor(policy),
        cfg.task,
        REFERENCE_NOISE,
        cfg.drex_episodes,
        cfg.env_kwargs,
        seed=cfg.seed,
        use_actions=True,
    )
    rows = np.concatenate(r.trajectories)
    x = disc_input(rows[:, : demos.obs_dim], rows[:, demos.obs_dim :])
    metrics = {"ref/pairs": float(len(rows)), SETUP_ENV_STEPS: float(len(rows))}
    for eps in REFERENCE_NOISE:
        metrics[f"ref/return_eps{eps:g}"] = float(np.mean([g for e, g in zip(r.noise, r.returns) if e == eps]))
    return ExtraInputs(x=x, metrics=metrics, negative_share=float(cfg.ref_share))


#: RIL-Co: pseudo-label candidates drawn per demonstration pair of an update (the authors' 5)
RIL_CANDIDATES = 5


def ril_co_inputs(cfg: TrainConfig, demos: Demonstrations, demo_x: Tensor, disc_input: Any) -> ExtraInputs:
    """``ril-co``: a random split of the demonstration pairs into two halves (seeded by the run's seed),
    the half of each row passed with every demonstration batch (``half``), and the whole set as the
    pseudo-label candidates, :data:`RIL_CANDIDATES` per demonstration pair, with their halves (``half_extra``)."""
    n = len(demo_x)
    if n < 2:
        raise UidError("ril-co splits the demonstrations into two halves: it needs at least 2 pairs")
    perm = np.random.default_rng([cfg.seed, 2021]).permutation(n)
    half = np.ones(n, np.int64)
    half[perm[: n // 2]] = 0
    h = torch.as_tensor(half, device=demo_x.device)
    return ExtraInputs(
        x=demo_x,
        per_row={"half_extra": h},
        demo_rows={"half": h},
        batch_factor=RIL_CANDIDATES,
        metrics={"rilco/half_1_share": float((half == 0).mean())},
    )


def critic_bound(cfg: TrainConfig) -> float:
    """The WAIL-type critic's bound: ``cfg.critic_bound``, or the method's default (0: unbounded)."""
    default = get_method(cfg.method).default_critic_bound
    bound = default if cfg.critic_bound is None else float(cfg.critic_bound)
    if bound < 0 or bound != bound:
        raise UidError(f"--critic-bound must be >= 0 (0: an unbounded critic), got {cfg.critic_bound}")
    return bound


def _critic(cfg: TrainConfig):
    """The Wasserstein critic: T = bound * sigmoid(f), or T = f when unbounded; the reward is T."""
    bound = critic_bound(cfg)
    return bounded_critic(bound) if bound > 0 else get_divergence("wasserstein")


def _uid_wail_critic(cfg: TrainConfig):
    """UID-WAIL's critic: the authors' form's is always bounded (by 5 where the bound is 0), the paper's is WAIL's."""
    if cfg.wail_form == "authors":
        return bounded_critic(critic_bound(cfg) or 5.0)
    return _critic(cfg)


def _critic_reward(cfg: TrainConfig) -> RewardMap:
    return _critic(cfg).reward


def _uid_wail_reward(cfg: TrainConfig) -> RewardMap:
    return _uid_wail_critic(cfg).reward


def _wail_loss(cfg: TrainConfig):
    return fgan_loss(_critic(cfg))


def _uid_wail_loss(cfg: TrainConfig):
    if cfg.wail_form == "authors":
        return uid_wail_authors_loss(cfg.alpha, critic_bound(cfg) or 5.0)
    return uid_loss(cfg.alpha, correction_of(cfg), _critic(cfg))


def _is_js(cfg: TrainConfig) -> bool:
    return cfg.divergence == "js"


def _always(cfg: TrainConfig) -> bool:
    return True


# ---------------------------------------------------------------------------- WGAIL


@torch.no_grad()
def wgail_weights(logits_demo: Tensor, logp_demo: Tensor, cfg: TrainConfig) -> tuple[Tensor, dict[str, float]]:
    """WGAIL (Wang et al. 2021): w(s, a) = [(1/D(s, a) - 1) pi(a|s)]^(1/(beta + 1)) on the
    demonstrations, from the discriminator's logits ``logits_demo`` [N] and the policy's
    ``logp_demo`` = log pi(a|s) [N].

    WGAIL's D is the probability of "agent": at its optimum D = rho_theta / (rho_theta + rho_e), so
    1/D - 1 = rho_e / rho_theta, the density ratio that up-weights pairs the agent does not produce.
    This project's logits are high for demonstrations (sigmoid(z) = rho_e / (rho_e + rho_theta)), so
    WGAIL's D = sigmoid(-z) and 1/D - 1 = exp(+z): log w = (z + log pi(a|s)) / (beta + 1). The weights
    are normalised to mean 1 (only their ratios matter in the weighted discriminator loss).
    """
    # log[(1/D_agent - 1) pi(a|s)]^(1/(beta+1)), with 1/D_agent - 1 = exp(z)
    log_w = (logits_demo + logp_demo) / (cfg.wgail_beta + 1.0)
    w = torch.softmax(log_w, 0) * len(log_w)
    return w, {"wgail/w_max": float(w.max()), "wgail/w_min": float(w.min())}


def wgail_frozen(cfg: TrainConfig, step: int) -> bool:
    """WGAIL's weights are re-estimated every iteration until ``wgail_freeze`` of the budget."""
    return step >= cfg.wgail_freeze * cfg.steps


# ---------------------------------------------------------------------------- 2IWIL and IC-GAIL


def iwil_weights(cfg: TrainConfig, labelled: Demonstrations, demo_x: Tensor) -> tuple[Tensor, dict[str, float]]:
    """2IWIL (Wu et al. 2019): confidence of every demonstration (``conf_fraction`` labelled from the
    hidden labels, the rest predicted by the semi-conf classifier), as importance weights r / mean r
    of GAIL's demonstration term. ``demo_x`` [N, d]: the demonstrations as the discriminator sees them."""
    conf = confidence_weights(
        labelled, demo_x.cpu().numpy(), fraction=cfg.conf_fraction, seed=cfg.seed, steps=cfg.conf_steps
    )
    w = torch.as_tensor(importance_weights(conf), dtype=torch.float32, device=demo_x.device)
    return w, {"2iwil/confidence_mean": float(conf.mean())}


def icgail_inputs(cfg: TrainConfig, labelled: Demonstrations, demo_x: Tensor) -> ExtraInputs:
    """IC-GAIL (Wu et al. 2019): the ``conf_fraction`` of demonstrations with known confidence, which
    estimate the non-optimal part of the mixture the discriminator separates the demonstrations
    from, and the prior alpha = mean confidence (:func:`uidil.objectives.icgail.icgail_loss`)."""
    idx, conf, _ = label_confidence(labelled, fraction=cfg.conf_fraction, seed=cfg.seed)
    prior = icgail_prior(conf)
    return ExtraInputs(
        x=demo_x[idx],
        per_row={"confidence": torch.as_tensor(conf, dtype=torch.float32, device=demo_x.device)},
        constants={"prior": prior},
        metrics={"icgail/prior": float(prior)},
    )


#: what each clone architecture reads beside the cloning settings (``--bc-policy``, uidil.algorithms.sequence)
POLICY_READS: dict[str, tuple[str, ...]] = {"mlp": (), "rnn": ("bc_seq_len",), "chunk": ("bc_chunk", "bc_chunk_decay")}
#: what a clone of any architecture reads when the method lets ``--bc-policy`` choose it
ANY_POLICY_READS = ("bc_policy", *POLICY_READS["rnn"], *POLICY_READS["chunk"])
#: what every cloning method of a fixed architecture reads (bc-rnn, bc-chunk: plus their architecture's settings)
CLONE_STEPS_READS = ("bc_steps", "bc_holdout", "bc_ensemble", "bc_obs_noise", "bc_history")
#: what every cloning method that lets ``--bc-policy`` choose its architecture reads (bc, bc-filter, bc-weight;
#: bc-select reads its own set)
CLONE_READS = (*CLONE_STEPS_READS, *ANY_POLICY_READS)


def clone_policy(cfg: TrainConfig) -> str:
    """The architecture of ``cfg``'s clones (:meth:`Method.clone_policy`)."""
    return get_method(cfg.method).clone_policy(cfg)


def _ensemble_clones(cfg: TrainConfig) -> int:
    return int(cfg.bc_ensemble)


METHODS: dict[str, Method] = {
    "gail": Method(
        "gail",
        "Generative adversarial imitation: demonstrations vs agent, reward -log(1-D)",
        "Ho & Ermon, NeurIPS 2016",
        lambda cfg: fgan_loss("js"),
        gail_reward,
    ),
    "uid-gail": Method(
        "uid-gail",
        "UID, Jensen-Shannon: PU discriminator with agent prior alpha (eq. 8), reward -log(1-D)",
        "Wang, Du & Xu, AAAI 2023",
        lambda cfg: uid_loss(cfg.alpha, correction_of(cfg), "js"),
        gail_reward,
        reads=("alpha", "alpha_estimate", "correction"),
        diverges_uncorrected=_always,
    ),
    "uid-ref": Method(
        "uid-ref",
        "UID whose negative class is the agent mixed with a reference of bad behaviour "
        "(noise-injected BC rollouts, --ref-share), so that the game's fixed point moves from the "
        "whole mixture to its residual",
        "uidil, 2026 (docs/methods/uid-ref.md)",
        lambda cfg: uid_loss(cfg.alpha, correction_of(cfg), "js", cfg.ref_share),
        gail_reward,
        extra_from_demos=reference_inputs,
        reads=("alpha", "alpha_estimate", "correction", "ref_share", "drex_episodes", "bc_steps"),
    ),
    "ril-co": Method(
        "ril-co",
        "Robust imitation with co-pseudo-labelling: two classifiers with a symmetric loss, "
        "each taking the other's agent-like demonstrations as negatives",
        "Tangkaratt, Charoenphakdee & Sugiyama, AISTATS 2021",
        lambda cfg: ril_co_loss(cfg.ril_loss, cfg.ril_prior),
        lambda cfg: ril_co_reward(cfg.ril_loss),
        extra_from_demos=ril_co_inputs,
        heads=2,
        lift=ril_co_objective,
        reads=("ril_loss", "ril_prior"),
    ),
    "uid-f": Method(
        "uid-f",
        "UID for any f-divergence (Theorem 1; --divergence), reward f*(T)",
        "Wang, Du & Xu, AAAI 2023",
        lambda cfg: uid_loss(cfg.alpha, correction_of(cfg), cfg.divergence),
        lambda cfg: get_divergence(cfg.divergence).reward,
        reads=("alpha", "alpha_estimate", "correction", "divergence"),
        diverges_uncorrected=_is_js,
    ),
    "wail": Method(
        "wail",
        "Wasserstein adversarial imitation: 1-Lipschitz critic (gradient penalty), reward r(s,a)",
        "Xiao et al., arXiv 2019 (WGAN-GP critic: Gulrajani et al. 2017)",
        _wail_loss,
        _critic_reward,
        default_grad_penalty=10.0,
        default_critic_bound=5.0,
        reads=("critic_bound",),
    ),
    "uid-wail": Method(
        "uid-wail",
        "UID, Wasserstein / total variation (eq. 10): PU critic with gradient penalty, reward r(s,a)",
        "Wang, Du & Xu, AAAI 2023",
        _uid_wail_loss,
        _uid_wail_reward,
        default_grad_penalty=10.0,
        default_critic_bound=5.0,
        reads=("alpha", "alpha_estimate", "correction", "wail_form", "critic_bound"),
    ),
    "pu-gail": Method(
        "pu-gail",
        "Positive-unlabeled GAIL: demonstrations positive (prior eta), agent unlabeled, non-negative risk",
        "Xu & Denil, arXiv 2019 / CoRL 2020",
        lambda cfg: pu_gail_loss(cfg.pu_prior, correction_of(cfg)),
        gail_reward,
        default_correction="nnpu",
        reads=("pu_prior", "correction"),
    ),
    "wgail": Method(
        "wgail",
        "Weighted GAIL: demonstrations weighted by [(1/D-1) pi(a|s)]^(1/(beta+1)), frozen after 10% of training",
        "Wang, Xu, Du & Lee, ICML 2021",
        lambda cfg: fgan_loss("js"),
        gail_reward,
        weights=WeightsSpec(update=wgail_weights, frozen=wgail_frozen),
        reads=("wgail_beta", "wgail_freeze"),
    ),
    "2iwil": Method(
        "2iwil",
        "Importance-weighted GAIL: 20% of demonstrations labelled with confidence, a "
        "semi-supervised classifier for the rest",
        "Wu et al., ICML 2019",
        lambda cfg: fgan_loss("js"),
        gail_reward,
        reads_quality=True,
        weights=WeightsSpec(initial=iwil_weights),
        reads=("conf_fraction", "conf_steps"),
    ),
    "ic-gail": Method(
        "ic-gail",
        "Imitation with confidence: discriminator against a mixture of the agent and the non-optimal demonstrations",
        "Wu et al., ICML 2019",
        lambda cfg: icgail_logit_loss(),
        gail_reward,
        reads_quality=True,
        extra_inputs=icgail_inputs,
        reads=("conf_fraction",),
    ),
    "t-rex": Method(
        "t-rex",
        "Reward learned from demonstrations ranked by demonstrator quality (Bradley-Terry on snippet pairs), then RL",
        "Brown et al., ICML 2019",
        None,
        None,
        reads_quality=True,
        family="reward",
        prepare=prepare_trex,
        reads=("rex_pairs", "rex_snippet", "rex_iterations"),
    ),
    "rl": Method(
        "rl",
        "Reinforcement learning on the environment's own reward (experts: 'uid expert train')",
        "Schulman et al. 2015 (TRPO), 2017 (PPO)",
        None,
        None,
        family="rl",
    ),
    "bc": Method(
        "bc",
        "Behavioural cloning: maximum likelihood of the demonstrated actions",
        "Pomerleau 1991",
        None,
        None,
        family="offline",
        reads=CLONE_READS,
        fit=fit_bc_method,
        defaults=(("bc_holdout", 0.0),),
        clones=_ensemble_clones,
    ),
    "bc-rnn": Method(
        "bc-rnn",
        "Recurrent BC: an LSTM clone trained on windows of --bc-seq-len steps from a zero state, its state "
        "carried through each episode and set to zero every --bc-seq-len steps (robomimic's BC-RNN)",
        "Mandlekar et al., CoRL 2021 (robomimic)",
        None,
        None,
        family="offline",
        reads=(*CLONE_STEPS_READS, *POLICY_READS["rnn"]),
        fit=fit_bc_method,
        defaults=(("bc_holdout", 0.0),),
        clones=_ensemble_clones,
        policy="rnn",
    ),
    "bc-chunk": Method(
        "bc-chunk",
        "Action chunking: a clone of the next --bc-chunk actions from each observation, every step playing the "
        "exponentially weighted mean of all chunks' predictions for it (ACT's temporal ensembling, no CVAE)",
        "Zhao et al., RSS 2023 (ACT)",
        None,
        None,
        family="offline",
        reads=(*CLONE_STEPS_READS, *POLICY_READS["chunk"]),
        fit=fit_bc_method,
        defaults=(("bc_holdout", 0.0),),
        clones=_ensemble_clones,
        policy="chunk",
    ),
    "bcnd": Method(
        "bcnd",
        "BC from noisy demonstrations: an ensemble reweighted by its own action likelihood, iterated",
        "Sasaki & Yamashina, ICLR 2021",
        None,
        None,
        family="offline",
        reads=("bc_steps",),
        fit=fit_bcnd_method,
    ),
    "bc-filter": Method(
        "bc-filter",
        "BC on the best-scoring episodes (scores without labels, --scorer), keeping --keep-share of the transitions",
        "uidil, 2026 (docs/methods/bc-filter.md)",
        None,
        None,
        family="offline",
        fit=fit_bc_filter_method,
        reads=(
            *CLONE_READS,
            "scorer",
            "score_steps",
            "keep_share",
        ),
        defaults=(("bc_holdout", 0.2),),
    ),
    "bc-weight": Method(
        "bc-weight",
        "BC with every pair weighted by its episode's score (scores without labels, --scorer, --score-temperature)",
        "uidil, 2026 (docs/methods/bc-filter.md)",
        None,
        None,
        family="offline",
        fit=fit_bc_weight_method,
        reads=(
            *CLONE_READS,
            "scorer",
            "score_steps",
            "score_temperature",
        ),
        defaults=(("bc_holdout", 0.2),),
    ),
    "bc-select": Method(
        "bc-select",
        "BC clones of every kind (all pairs, score-weighted, best-scoring episodes), "
        "the one chosen whose rollouts' states lie nearest the best-scoring demonstrations' (no "
        "reward read)",
        "uidil, 2026 (docs/methods/bc-select.md)",
        None,
        None,
        family="offline",
        fit=fit_bc_select_method,
        reads=(
            "bc_steps",
            "bc_holdout",
            "bc_obs_noise",
            *ANY_POLICY_READS,
            "scorer",
            "score_steps",
            "keep_share",
            "score_temperature",
            "select_clones",
            "select_episodes",
        ),
        defaults=(("bc_holdout", 0.2),),
        clones=lambda cfg: len(SELECT_KINDS) * int(cfg.select_clones),
    ),
    "cobc": Method(
        "cobc",
        "Co-teaching BC: two clones, each trained on the pairs of every minibatch its peer finds easiest "
        "(small-loss selection, forget rate --cobc-forget); VILD's label-free baseline",
        "Tangkaratt et al., ICML 2020 (VILD's COBC; co-teaching: Han et al., NeurIPS 2018)",
        None,
        None,
        family="offline",
        fit=fit_cobc_method,
        reads=("bc_steps", "bc_holdout", "cobc_forget"),
        defaults=(("bc_holdout", 0.2),),
        clones=lambda cfg: 2,  # the pair of co-teaching clones
    ),
    "gail-filter": Method(
        "gail-filter",
        "GAIL whose demonstrations are the best-scoring episodes (scores without labels, --scorer, --keep-share)",
        "uidil, 2026 (docs/methods/gail-filter.md)",
        lambda cfg: fgan_loss("js"),
        gail_reward,
        weights=WeightsSpec(from_demos=score_weights, sample_kept=True),
        reads=("scorer", "score_steps", "keep_share"),
    ),
    "gail-weight": Method(
        "gail-weight",
        "GAIL with each demonstration weighted by its episode's score (scores "
        "without labels, --scorer, --score-temperature), 2IWIL's weighted loss",
        "uidil, 2026 (docs/methods/gail-filter.md)",
        lambda cfg: fgan_loss("js"),
        gail_reward,
        weights=WeightsSpec(from_demos=score_weights),
        reads=("scorer", "score_steps", "score_temperature"),
    ),
    "d-rex": Method(
        "d-rex",
        "Reward learned from BC rollouts ranked by their noise level, then RL",
        "Brown, Goo & Niekum, CoRL 2019",
        None,
        None,
        family="reward",
        prepare=prepare_drex,
        reads=("rex_pairs", "rex_snippet", "rex_iterations", "drex_episodes", "bc_steps"),
    ),
}


def get_method(name: str) -> Method:
    if name not in METHODS:
        raise unknown_name("method", name, METHODS)
    return METHODS[name]


def correction_of(cfg: TrainConfig) -> str:
    """``--correction`` of ``cfg``'s run, or its method's default."""
    return get_method(cfg.method).default_correction if cfg.correction is None else cfg.correction


def resolve_defaults(cfg: TrainConfig) -> TrainConfig:
    """``cfg`` with every method-dependent default (``None``) of a field its method reads written as
    the value the run uses, so that a run folder and a sweep plan record it: a later change of the
    defaults cannot change a stored run, resumed or reported."""
    method = get_method(cfg.method)
    read = method.fields_read(cfg.learner)
    values: dict[str, Any] = {}
    if "grad_penalty" in read and cfg.grad_penalty is None:
        values["grad_penalty"] = grad_penalty_weight(cfg)
    if "correction" in read and cfg.correction is None:
        values["correction"] = correction_of(cfg)
    if "critic_bound" in read and cfg.critic_bound is None:
        values["critic_bound"] = critic_bound(cfg)
    for name, value in method.defaults:
        if name in read and getattr(cfg, name) is None:
            values[name] = value
    return dataclasses.replace(cfg, **values) if values else cfg


def grad_penalty_weight(cfg: TrainConfig) -> float:
    """The gradient-penalty weight of ``cfg``'s run: ``--grad-penalty``, else the method's default."""
    return get_method(cfg.method).grad_penalty(cfg)


def build_objective(cfg: TrainConfig) -> Objective | None:
    """The objective of ``cfg``'s method (:meth:`Method.objective`; None for methods without a discriminator).
    Bad weights fail here (names: :func:`uidil.config.check_ranges`)."""
    return get_method(cfg.method).objective(cfg)


def build_reward(cfg: TrainConfig) -> RewardMap | None:
    """The map from discriminator logits to the policy's reward of ``cfg``'s method (None without a discriminator)."""
    return get_method(cfg.method).reward_map(cfg)
