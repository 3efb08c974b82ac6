"""A method's registry row (:class:`Method`) and its types: the bottom of :mod:`uidil.algorithms`.

The row table (:data:`uidil.algorithms.methods.METHODS`) sits above the modules that implement the methods
(:mod:`uidil.algorithms.offline`, :mod:`uidil.algorithms.reward_learning`, ...), whose functions its rows hold;
those modules, and the trainers that are handed a row (:mod:`uidil.algorithms.adversarial`), import only this
module of the registry. Everything a trainer asks of its method is a field or a property of the row: its family
(:attr:`Method.offline`, :attr:`Method.adversarial`, :attr:`Method.takes_demos`), what it reads
(:meth:`Method.fields_read`), its objective (:meth:`Method.objective`), its clones (:meth:`Method.clone_policy`,
:meth:`Method.clone_count`), so that no module outside the registry compares a method's name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch.nn.functional as F
from torch import Tensor

from uidil.config import FIELDS, check_choice
from uidil.errors import UidError
from uidil.objectives import get_divergence, on_logits, with_gradient_penalty
from uidil.objectives.losses import ExtraInputs, Objective

RewardMap = Callable[[Tensor], Tensor]
#: the metric a method's setup writes with the environment steps it took outside its training loop and outside
#: evaluation (uid-ref's reference rollouts, D-REX's ranked rollouts, bc-select's selection rollouts); a run's
#: summary adds them to its loop's steps as ``env_steps``
SETUP_ENV_STEPS = "env_steps/setup"
FAMILIES = ("adversarial", "reward", "rl", "offline")
#: the learners of a run (:data:`uidil.algorithms.trainers.TRAINERS`), and which one trains each family
TRAINER_NAMES = ("online", "offline")
FAMILY_TRAINERS: dict[str, str] = {"adversarial": "online", "reward": "online", "rl": "online", "offline": "offline"}

#: Which readers (:data:`uidil.config.READERS`) each method family has.
FAMILY_READERS: dict[str, frozenset[str]] = {
    "adversarial": frozenset({"run", "demos", "online", "disc", "method"}),
    "reward": frozenset({"run", "demos", "online", "method"}),
    "rl": frozenset({"run", "online"}),
    "offline": frozenset({"run", "demos", "method"}),
}

#: ``run`` fields that offline methods (no environment steps) do not read.
OFFLINE_IGNORES = frozenset({"eval_every", "eval_window"})

#: ``--gail-reward``: the policy's reward from the logit v = log D - log(1 - D) of a GAIL-type discriminator
GAIL_REWARDS: dict[str, RewardMap] = {
    "paper": get_divergence("js").reward,  # -log(1 - D) = softplus(v): Algorithm 1
    "logit": lambda v: v,  # log D - log(1 - D) (AIRL's): does not saturate as D -> 0
    "log-d": lambda v: -F.softplus(-v),  # log D: GAIL's other common form, always <= 0
}


def gail_reward(cfg: Any) -> RewardMap:
    """The reward of every GAIL-type method (``--gail-reward``, :data:`GAIL_REWARDS`); a row with this reward
    reads ``gail_reward``."""
    check_choice(cfg, "gail_reward")  # a configuration built without check_ranges
    return GAIL_REWARDS[cfg.gail_reward]


def _never_frozen(cfg: Any, step: int) -> bool:
    return False


def _never(cfg: Any) -> bool:
    return False


def _one_clone(cfg: Any) -> int:
    return 1


@dataclass(frozen=True)
class WeightsSpec:
    """Per-demonstration weights ``w [N]`` of the discriminator's demonstration term, declared by a
    method; the loop holds the weights tensor and calls these pure functions.

    - ``initial(cfg, labelled, demo_x [N, d]) -> (w [N], metrics)``: once before training, from the
      labelled training set (2IWIL; ``labelled`` is None unless the method declares
      ``reads_quality``). None: no weights until the first ``update``.
    - ``update(logits_demo [N], logp_demo [N], cfg) -> (w [N], metrics)``: re-estimation before every
      iteration's discriminator updates from the discriminator's logits and the policy's
      log-likelihood of every demonstration (WGAIL). None: the weights never change.
    - ``frozen(cfg, step)``: True once ``update`` stops (it always runs at least once).
    """

    initial: Callable[[Any, Any, Tensor], tuple[Tensor, dict[str, float]]] | None = None
    #: ``from_demos(cfg, demos, demo_x [N, d]) -> (w [N], metrics)``: once before training, from the
    #: *unlabeled* training set (score-weighted methods: scores need the episodes, never the labels)
    from_demos: Callable[[Any, Any, Tensor], tuple[Tensor, dict[str, float]]] | None = None
    #: draw the discriminator's minibatches from the pairs of positive weight only (gail-filter: its
    #: discarded episodes would only shrink the batch); False keeps uniform draws over every pair
    sample_kept: bool = False
    update: Callable[[Tensor, Tensor, Any], tuple[Tensor, dict[str, float]]] | None = None
    frozen: Callable[[Any, int], bool] = _never_frozen


@dataclass(frozen=True)
class Method:
    name: str
    description: str
    paper: str
    #: builds the discriminator's logit loss from the training configuration (None: no discriminator)
    loss: Callable[[Any], Callable[..., Any]] | None
    #: builds the map from discriminator logits of agent pairs to the policy's reward
    reward: Callable[[Any], RewardMap] | None
    #: gradient-penalty weight when ``--grad-penalty`` is not given (results/ablation-discriminator: 10
    #: for every adversarial method, the UID authors' setting; critics need one anyway)
    default_grad_penalty: float = 10.0
    #: ``--correction`` when not given (methods that read it): ``none`` for UID (the ablation), ``nnpu``
    #: for PU-GAIL (the non-negative risk is its method)
    default_correction: str = "none"
    #: ``--critic-bound`` when not given (methods that read it): 5 for WAIL and UID-WAIL (UID-WAIL's eq. 10 needs
    #: one, see :func:`uidil.objectives.fdiv.bounded_critic`; WAIL gets the same regularisation as UID's backbone,
    #: as the UID authors ran them); 0 is an unbounded critic
    default_critic_bound: float = 0.0
    #: per-demonstration weights of the demonstration term (2IWIL, WGAIL)
    weights: WeightsSpec | None = None
    #: further inputs of the loss, built once: ``extra_inputs(cfg, labelled, demo_x) -> ExtraInputs`` (IC-GAIL;
    #: ``labelled`` is None unless ``reads_quality``)
    extra_inputs: Callable[[Any, Any, Tensor], ExtraInputs] | None = None
    #: further inputs of the loss built once from the *unlabeled* set:
    #: ``extra_from_demos(cfg, demos, demo_x, disc_input) -> ExtraInputs`` (uid-ref's reference, RIL-Co's split)
    extra_from_demos: Callable[[Any, Any, Tensor, Any], ExtraInputs] | None = None
    #: independent networks of the discriminator (RIL-Co: 2; its ``lift`` scores every head)
    heads: int = 1
    #: lifts the logit loss to the objective on the discriminator (None: ``on_logits``; RIL-Co chooses its
    #: pseudo-negatives before the forward pass that trains)
    lift: Callable[[Any], Objective] | None = None
    #: whether the method reads demonstration quality (hidden labels) to train
    reads_quality: bool = False
    #: "adversarial" (a discriminator trained in the loop), "reward" (a reward learned before RL),
    #: "offline" (behavioural cloning, no interaction) or "rl" (the environment's reward)
    family: str = "adversarial"

    #: reward family: ``prepare(cfg, labelled, demos) -> (reward_fn(obs, act), metrics)`` (``labelled``: None
    #: unless ``reads_quality``)
    prepare: Callable[..., Any] | None = None
    #: the method-specific :class:`~uidil.config.TrainConfig` fields it reads (reader ``"method"``);
    #: the family's fields are added by :meth:`fields_read`
    reads: tuple[str, ...] = ()
    #: offline family: ``fit(job) -> state`` (:class:`uidil.algorithms.offline.OfflineJob`): trains on the
    #: job's pairs, evaluates through ``job.evaluate``, returns the checkpoint's state
    fit: Callable[[Any], dict[str, Any]] | None = None
    #: the method's own defaults of fields that default to None (``resolve_defaults`` writes them into
    #: the run's configuration)
    defaults: tuple[tuple[str, Any], ...] = ()
    #: cloning rows that fix their clone's architecture (one of :data:`uidil.config.BC_POLICIES`: ``rnn`` for
    #: bc-rnn, ``chunk`` for bc-chunk); None: ``bc_policy`` where the row reads it, else ``mlp``
    #: (:meth:`clone_policy`)
    policy: str | None = None
    #: offline family: ``clones(cfg)``, the clones of ``bc_steps`` gradient steps a run trains (a sweep's cost
    #: projection, :func:`uidil.experiments.cost.offline_seconds`)
    clones: Callable[[Any], int] = _one_clone
    #: ``diverges_uncorrected(cfg)``: whether ``cfg``'s loss is UID's Jensen-Shannon risk, which without a
    #: correction and a gradient penalty is unbounded in the agent's logits and diverged in
    #: results/ablation-discriminator (:func:`uidil.algorithms.run.warn_unbounded` warns)
    diverges_uncorrected: Callable[[Any], bool] = _never

    def __post_init__(self) -> None:
        assert self.family in FAMILIES, self.family
        assert (self.loss is not None) == (self.family == "adversarial"), self.name
        assert (self.fit is not None) == (self.family == "offline"), self.name
        assert self.heads == 1 or self.lift is not None, f"{self.name}: a multi-head discriminator needs its lift"
        assert self.policy is None or (self.family == "offline" and "bc_policy" not in self.reads), self.name
        if self.reward is gail_reward and "gail_reward" not in self.reads:  # every GAIL-type method
            object.__setattr__(self, "reads", (*self.reads, "gail_reward"))

    # ---------------------------------------------------------------- family
    @property
    def offline(self) -> bool:
        """Whether the method learns from the demonstrations alone, in gradient steps, without interacting
        (:mod:`uidil.algorithms.offline`; the others train in the online loop)."""
        return self.family == "offline"

    @property
    def trainer(self) -> str:
        """The learner that trains the method's runs (:data:`uidil.algorithms.trainers.TRAINERS`)."""
        return FAMILY_TRAINERS[self.family]

    @property
    def adversarial(self) -> bool:
        """Whether the method trains a discriminator in the online loop (:mod:`uidil.algorithms.adversarial`)."""
        return self.family == "adversarial"

    @property
    def takes_demos(self) -> bool:
        """Whether the method learns from demonstrations (every family but RL on the environment's reward)."""
        return self.family != "rl"

    @property
    def uses_scores(self) -> bool:
        """Whether the method scores the unlabeled set before training (:mod:`uidil.algorithms.scoring`)."""
        return "scorer" in self.reads

    @property
    def budget(self) -> str:
        """The :class:`~uidil.config.TrainConfig` field that counts a run's steps: ``bc_steps``
        (gradient steps) for offline methods, ``steps`` (environment steps) for the others."""
        return "bc_steps" if self.offline else "steps"

    def budget_of(self, cfg: Any) -> int:
        """The steps a finished run of ``cfg`` has (:attr:`budget`)."""
        return int(getattr(cfg, self.budget))

    # ---------------------------------------------------------------- what a run reads
    def fields_read(self, learner: str = "trpo") -> frozenset[str]:
        """The :class:`~uidil.config.TrainConfig` fields a run of this method (with generator ``learner``) reads:
        its family's readers' (:data:`FAMILY_READERS`) and its own :attr:`reads`."""
        readers = set(FAMILY_READERS[self.family])
        if "online" in readers:
            readers.add(learner)
        out = {
            name for name, f in FIELDS.items() if f.metadata["reader"] in readers and f.metadata["reader"] != "method"
        }
        out |= set(self.reads)
        if self.offline:
            out -= OFFLINE_IGNORES
        return frozenset(out)

    # ---------------------------------------------------------------- clones
    def clone_policy(self, cfg: Any) -> str:
        """The architecture of ``cfg``'s clones (:data:`uidil.config.BC_POLICIES`): the row's own (bc-rnn,
        bc-chunk), else ``cfg.bc_policy`` where the method reads it, else ``mlp`` (bcnd, cobc, the scorers'
        clones, and every online method's policy)."""
        if self.policy is not None:
            return self.policy
        return str(cfg.bc_policy) if "bc_policy" in self.reads else "mlp"

    def clone_count(self, cfg: Any) -> int:
        """The clones of ``bc_steps`` gradient steps an offline run of ``cfg`` trains (:attr:`clones`)."""
        return int(self.clones(cfg))

    # ---------------------------------------------------------------- the discriminator
    def grad_penalty(self, cfg: Any) -> float:
        """The gradient-penalty weight of ``cfg``'s run: ``--grad-penalty``, else the row's default."""
        weight = self.default_grad_penalty if cfg.grad_penalty is None else cfg.grad_penalty
        if weight < 0:
            raise UidError(f"--grad-penalty must be >= 0, got {weight}")
        return float(weight)

    def objective(self, cfg: Any) -> Objective | None:
        """The method's objective: its logit loss lifted to the discriminator, wrapped with a gradient
        penalty when the weight is positive (the one place the penalty is added). None for methods
        without a discriminator. Bad weights fail here (names: :func:`uidil.config.check_ranges`)."""
        weight = self.grad_penalty(cfg)
        if self.loss is None:
            return None
        obj = (self.lift or on_logits)(self.loss(cfg))
        if weight > 0:
            obj = with_gradient_penalty(obj, weight, cfg.gp_target)
        return obj

    def reward_map(self, cfg: Any) -> RewardMap | None:
        """The map from discriminator logits to the policy's reward (None without a discriminator)."""
        return None if self.reward is None else self.reward(cfg)
