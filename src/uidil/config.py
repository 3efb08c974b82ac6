"""Training configuration: every setting declared once, with its type, default and help.

:class:`TrainConfig` is the one declaration. ``uid train``'s options are generated from its fields
(:mod:`uidil.cli_config`), a sweep spec sets the same fields by the same names, and ``config.json``
stores them. Each field says which part of training reads it (``reader``); together with each
method's own ``reads`` (:mod:`uidil.algorithms.methods`), :func:`uidil.algorithms.reads.fields_read`
tells exactly which fields a run's method reads, so that setting one it ignores is an error and
``summary.json`` records what was used. This module is a leaf: it imports nothing of uidil's but
``uidil.errors`` (``tests/test_imports.py``).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import types
import typing
from dataclasses import dataclass, field
from typing import Any

from uidil.errors import UidError, unknown_name
from uidil.version import RECORD_KEYS, RECORD_SCHEMA, __version__, record_stamp

#: Who reads a field: every run; methods that take demonstrations; the online generator learner
#: (adversarial, reward-learning and RL methods); the adversarial discriminator; or the methods
#: whose ``reads`` names the field.
READERS = ("run", "demos", "learner", "trpo", "ppo", "disc", "online", "method")

#: What a field is about, in ``uid train --help``'s order and under these titles (its panels): each field
#: declares one (``group=``); a method's settings by group: :func:`uidil.algorithms.reads.settings_by_group`.
#: Grouping changes no name: options, spec keys and ``config.json`` keys stay the flat field names.
GROUPS: dict[str, str] = {
    "what": "What is trained",
    "demos": "Demonstrations",
    "objective": "Objective (method-specific)",
    "discriminator": "Discriminator",
    "ranking": "Ranked rollouts and reward learning",
    "cloning": "Cloning",
    "scoring": "Scoring and selection",
    "generator": "Generator (RL) and networks",
    "evaluation": "Evaluation",
    "run": "Run",
}

# ---------------------------------------------------------------- the names a setting may take
# Each is the ``choices`` of one field, checked by :func:`check_ranges` for the command line, specs and the Python
# API alike. A table that maps the names to code lives higher up (the learners, the losses, the mixings); this
# module stays a leaf, so its names are written here and ``tests/test_config.py`` checks them against the table.

#: ``--learner``: the generator learners (the keys of :data:`uidil.rl.LEARNERS`)
LEARNER_NAMES = ("trpo", "ppo")
#: ``--init-policy``: a random policy, or a behavioural clone of the demonstrations
INIT_POLICIES = ("none", "bc")
#: ``--policy-mean``: the Gaussian policy's mean as the MLP's output, or squashed by tanh
POLICY_MEANS = ("linear", "tanh")
#: ``--trpo-kl-std``: the std's part in TRPO's trust region
TRPO_KL_STDS = ("tied", "full")
#: ``--alpha-estimate``: the class prior as given, or re-estimated by Best Bin Estimation (--alpha auto)
ALPHA_ESTIMATES = ("fixed", "bbe")
#: ``--correction``: the non-negativity of UID's and PU-GAIL's bracket (:data:`uidil.objectives.CORRECTIONS`)
CORRECTION_NAMES = ("none", "clip", "nnpu")
#: ``--divergence``: the f-divergences (the keys of :data:`uidil.objectives.fdiv.DIVERGENCES`)
DIVERGENCE_NAMES = ("js", "kl", "reverse-kl", "pearson", "squared-hellinger", "wasserstein", "tv")
#: ``--wail-form``: UID-WAIL as eq. 10 writes it, or as the UID authors' code computes it
WAIL_FORMS = ("paper", "authors")
#: ``--gail-reward``: the reward of a GAIL-type discriminator (the keys of
#: :data:`uidil.algorithms.method_types.GAIL_REWARDS`)
GAIL_REWARD_NAMES = ("paper", "logit", "log-d")
#: ``--ril-loss``: RIL-Co's symmetric losses (the keys of :data:`uidil.objectives.rilco.SYMMETRIC_LOSSES`)
RIL_LOSS_NAMES = ("apl", "sigmoid", "unhinged")
#: ``--scorer``: the scorers a score-using method trains (:data:`uidil.algorithms.scoring.SCORERS` but the
#: discriminator's, which reads another run)
TRAIN_SCORERS = ("bc-likelihood", "bc-disagreement", "loo-consistency")
#: ``--disc-actions``: the actions the discriminator sees, clipped to the action space or as sampled
DISC_ACTIONS = ("clip", "raw")
#: ``--mixing``: how the training set is drawn from the file's sources (the keys of :data:`uidil.data.MIXINGS`)
MIXING_NAMES = ("authors", "episodes", "all")
#: ``--eval-schedule``: evaluate evenly throughout, or densely in the final window only
EVAL_SCHEDULES = ("paper", "tail")
#: ``--bc-policy``: the cloning family's architectures (uidil.algorithms.sequence): the feed-forward Gaussian
#: policy, a recurrent one (robomimic's BC-RNN), an action-chunking one with temporal ensembling (ACT's)
BC_POLICIES = ("mlp", "rnn", "chunk")
#: ``--preset``: the keys of :data:`PRESETS`
PRESET_NAMES = ("paper", "fast")


def setting(
    default: Any,
    help: str,
    reader: str = "run",
    *,
    group: str,
    factory: Any = None,
    cli: bool = True,
    low: float | None = None,
    high: float | None = None,
    open_low: bool = False,
    open_high: bool = False,
    choices: tuple[str, ...] | None = None,
    choice_notes: dict[str, str] | None = None,
) -> Any:
    """A :class:`TrainConfig` field: its default, a one-line help (the ``--help`` text), its reader, its
    ``group`` (a key of :data:`GROUPS`) and,
    for a number, its range [``low``, ``high``] (``open_low`` / ``open_high``: the bound excluded), for a
    name, the ``choices`` it may take (``None`` too where it is the default: the method's); both checked by
    :func:`check_ranges` for the command line, specs and the Python API alike. ``choice_notes``: why a name
    that is no choice is refused, where a plain list of the valid ones would not say (a scorer of another
    command)."""
    assert reader in READERS, reader
    assert group in GROUPS, group
    assert choices is None or default is None or default in choices, (default, choices)
    assert not choice_notes or (choices is not None and not set(choice_notes) & set(choices)), choice_notes
    meta = {
        "help": help,
        "reader": reader,
        "group": group,
        "cli": cli,
        "low": low,
        "high": high,
        "open_low": open_low,
        "open_high": open_high,
        "choices": choices,
        "choice_notes": choice_notes or {},
    }
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class TrainConfig:
    """Everything a run needs; saved as ``config.json`` in the run folder."""

    # ---------------------------------------------------------------- what is trained
    method: str = setting(
        "uid-gail",
        "Method ('uid methods' describes them, 'uid methods NAME' lists the settings one reads).",
        group="what",
    )
    task: str = setting("HalfCheetah-v5", "Gymnasium task, e.g. HalfCheetah-v5.", group="what")
    demos: str = setting("", "Demonstration file ('uid demos import' makes one).", "demos", group="what")
    demos_name: str = setting(
        "",
        "Short name of the demonstration set for reports (e.g. D1, D2, 1:3); sweeps set it from the spec.",
        "demos",
        group="what",
    )
    steps: int = setting(
        1_000_000, "Environment steps of the learner (rounded up to whole batches).", "online", low=1, group="what"
    )
    seed: int = setting(0, "Random seed.", low=0, high=2**63 - 1, group="what")
    out: str = setting("", "Run folder to create.", group="what")
    # ---------------------------------------------------------------- method-specific (each declares its group:
    # objective, discriminator, ranking, cloning, scoring; the field order is config.json's history, not the groups')
    alpha: float = setting(
        0.7,
        "UID class prior alpha in [0, 1] (paper: 0.7 best); 'auto' estimates it as training "
        "goes (--alpha-estimate bbe, starting from 0.7).",
        "method",
        low=0.0,
        high=1.0,
        group="objective",
    )
    alpha_estimate: str = setting(
        "fixed",
        "fixed (alpha is --alpha) or bbe (alpha re-estimated every iteration by Best Bin Estimation: the share of the "
        "demonstrations the discriminator finds like this iteration's agent batch; docs/methods/uid-gail.md).",
        "method",
        choices=ALPHA_ESTIMATES,
        group="objective",
    )
    correction: str | None = setting(
        None,
        "The bracket's non-negativity: none (the risk as written, the UID authors' code; UID's default chosen by "
        "measurement: docs/methods/uid-gail.md), nnpu (Kiryo et al., the constraint the paper cites), clip (eq. 8's "
        "min{0,.} taken literally).",
        "method",
        choices=CORRECTION_NAMES,
        group="objective",
    )
    grad_penalty: float | None = setting(
        None,
        "Gradient-penalty weight on the discriminator (0 turns it off; the UID authors ran every adversarial method "
        "with 10).",
        "disc",
        low=0.0,
        group="discriminator",
    )
    gp_target: float = setting(
        1.0, "Target gradient norm of the gradient penalty.", "disc", low=0.0, open_low=True, group="discriminator"
    )
    divergence: str = setting(
        "js",
        "The f-divergence of UID's risk (Theorem 1; docs/methods/uid-f.md).",
        "method",
        choices=DIVERGENCE_NAMES,
        group="objective",
    )
    wail_form: str = setting(
        "paper",
        "UID's Wasserstein critic loss: paper (eq. 10) or authors (critic 5*sigmoid, reversed branches).",
        "method",
        choices=WAIL_FORMS,
        group="objective",
    )
    critic_bound: float | None = setting(
        None,
        "The critic is bound*sigmoid(f) when > 0, unbounded when 0 (as the UID authors; UID's eq. 10 drifts without a "
        "bound for alpha != 0.5).",
        "method",
        low=0.0,
        group="objective",
    )
    gail_reward: str = setting(
        "paper",
        "GAIL-type methods: the policy's reward from D: paper (-log(1 - D), Algorithm "
        "1), logit (log D - log(1 - D): does not saturate when D calls every agent pair "
        "'agent') or log-d (log D).",
        "method",
        choices=GAIL_REWARD_NAMES,
        group="objective",
    )
    pu_prior: float = setting(
        0.5,
        "Class prior eta of the demonstrations (the UID authors fix 0.5).",
        "method",
        low=0.0,
        high=1.0,
        group="objective",
    )
    wgail_beta: float = setting(
        1.0, "The demonstrations' weights are [(1/D - 1) pi(a|s)]^(1/(beta+1)).", "method", low=0.0, group="objective"
    )
    wgail_freeze: float = setting(
        0.1,
        "Share of the budget after which the demonstrations' weights are frozen.",
        "method",
        low=0.0,
        high=1.0,
        group="objective",
    )
    conf_fraction: float = setting(
        0.2,
        "Share of demonstrations labelled with confidence (UID appendix: 20%).",
        "method",
        low=0.0,
        high=1.0,
        open_low=True,
        group="objective",
    )
    conf_steps: int = setting(
        5000, "Training steps of the semi-supervised confidence classifier.", "method", low=1, group="objective"
    )
    rex_pairs: int = setting(5000, "Snippet pairs for the reward model.", "method", low=1, group="ranking")
    rex_snippet: int = setting(50, "Snippet length.", "method", low=1, group="ranking")
    rex_iterations: int = setting(5000, "Reward-model training iterations.", "method", low=1, group="ranking")
    drex_episodes: int = setting(5, "BC rollouts per noise level.", "method", low=1, group="ranking")
    ref_share: float = setting(
        0.5,
        "Share of the reference (rollouts of a BC policy with D-REX's noise levels 0.25 to 1) in UID's negative "
        "class; the agent is the rest.",
        "method",
        low=0.0,
        high=1.0,
        group="objective",
    )
    ril_loss: str = setting(
        "apl",
        "The symmetric loss of both classifiers: apl (active-passive: normalised logistic + sigmoid, the authors'), "
        "sigmoid or unhinged.",
        "method",
        choices=RIL_LOSS_NAMES,
        group="objective",
    )
    ril_prior: float = setting(
        0.5,
        "lambda, the pseudo-negatives' share of each classifier's negative term (the authors' 0.5).",
        "method",
        low=0.0,
        high=1.0,
        group="objective",
    )
    bc_steps: int = setting(
        10_000,
        "Behavioural-cloning gradient steps.",
        "method",
        low=1,
        group="cloning",
    )
    bc_holdout: float | None = setting(
        None,
        "Share of the pairs (blocks of 50 consecutive rows) held out to stop cloning at the best held-out likelihood; "
        "0 trains the whole budget.",
        "method",
        low=0.0,
        high=1.0,
        open_high=True,
        group="cloning",
    )
    bc_ensemble: int = setting(
        1,
        "Clones trained with their own seeds (initialisation, minibatches), played as the mean of their mean actions "
        "(each with its own recurrent state or chunks); 1 is one policy.",
        "method",
        low=1,
        group="cloning",
    )
    bc_obs_noise: float = setting(
        0.0,
        "Gaussian noise added to each minibatch's observations, in units of each column's std over the training pairs "
        "(an offline stand-in for DART's noise injection, which needs the demonstrator online to label the perturbed "
        "states); 0: none.",
        "method",
        low=0.0,
        group="cloning",
    )
    bc_history: int = setting(
        0,
        "Past observations the policy sees beside the current one (its input: o_t, o_t-1, ..., o_t-K concatenated, an "
        "episode's first observation repeated before it); 0: the current one only.",
        "method",
        low=0,
        high=50,
        group="cloning",
    )
    bc_policy: str = setting(
        "mlp",
        "The clone's architecture: mlp (the current observation, with --bc-history the K before it), rnn (an LSTM "
        "carried through the episode, trained on windows of --bc-seq-len steps: robomimic's BC-RNN) or chunk (the "
        "next --bc-chunk actions from each observation, averaged over the chunks that cover a step: ACT's).",
        "method",
        choices=BC_POLICIES,
        group="cloning",
    )
    bc_seq_len: int = setting(
        10,
        "Recurrent clones (rnn): the length of the training windows, random stretches of an episode started from a "
        "zero state; while playing, the state is carried and set to zero again every this many steps of an episode, "
        "as robomimic's rollouts do (its rnn horizon, default 10).",
        "method",
        low=1,
        high=1000,
        group="cloning",
    )
    bc_chunk: int = setting(
        10,
        "Chunking clones (chunk): the actions predicted from each observation, its own and the next k - 1 (ACT's "
        "chunk size k).",
        "method",
        low=1,
        high=1000,
        group="cloning",
    )
    bc_chunk_decay: float = setting(
        0.01,
        "chunk clones: ACT's temporal ensembling: each step plays the average of every chunk's prediction for "
        "it, weighted exp(-m i) with i = 0 the oldest chunk; this is m (ACT's 0.01: nearly equal weights; "
        "larger trusts older chunks more).",
        "method",
        low=0.0,
        group="cloning",
    )
    cobc_forget: float = setting(
        0.4,
        "The share of each minibatch a clone leaves to its peer once the schedule has ramped up (10 epochs); VILD's "
        "0.4.",
        "method",
        low=0.0,
        high=1.0,
        open_high=True,
        group="cloning",
    )
    select_clones: int = setting(
        3,
        "Clones of each kind (all pairs, score-weighted, best-scoring episodes) among which the selection chooses, "
        "with each kind's ensemble of them.",
        "method",
        low=1,
        group="scoring",
    )
    select_episodes: int = setting(
        5,
        "Rollouts of each candidate for its occupancy distance to the best-scoring demonstrations' states.",
        "method",
        low=1,
        group="scoring",
    )
    scorer: str = setting(
        "bc-likelihood",
        "How episodes are scored without labels: bc-likelihood (a BC ensemble's likelihood of the actions), "
        "bc-disagreement, loo-consistency (docs/methods/bc-filter.md).",
        "method",
        choices=TRAIN_SCORERS,
        choice_notes={
            "discriminator": "the score-using methods train a BC scorer; the discriminator scorer reads a run "
            "('uid demos score --by discriminator --run RUN')"
        },
        group="scoring",
    )
    score_steps: int = setting(
        3000,
        "Score-using methods: gradient steps of each BC clone that scores the set.",
        "method",
        low=1,
        group="scoring",
    )
    keep_share: float = setting(
        0.25,
        "Share of the transitions kept, best-scoring episodes first.",
        "method",
        low=0.0,
        high=1.0,
        open_low=True,
        group="scoring",
    )
    score_temperature: float = setting(
        1.0,
        "Weights exp((s - max s) / (T std s)) of each episode's score s; small T keeps the best episodes only.",
        "method",
        low=0.0,
        open_low=True,
        group="scoring",
    )
    disc_obs: str = setting(
        "",
        "Adversarial methods: the observation columns the discriminator sees, as Python "
        "indices and slices, comma-separated (e.g. 0:7,14:21; empty: all): features that can "
        "match between the demonstrators' simulator and the agent's.",
        "disc",
        group="discriminator",
    )
    disc_actions: str = setting(
        "clip",
        "Actions the discriminator sees: clip (to the action space) or raw (as sampled: the authors' code).",
        "disc",
        choices=DISC_ACTIONS,
        group="discriminator",
    )
    # ---------------------------------------------------------------- demonstrations
    mixing: str = setting(
        "authors",
        "Training set from the file's sources: authors (first 1,000 transitions of "
        "each), episodes (whole episodes, equal per source) or all.",
        "demos",
        choices=MIXING_NAMES,
        group="demos",
    )
    per_source: int | None = setting(
        None, "Transitions per source under the chosen mixing (default: the mixing's).", "demos", low=1, group="demos"
    )
    # ---------------------------------------------------------------- discriminator (appendix: Adam 3e-4, 5 updates)
    disc_updates: int = setting(5, "Discriminator updates per generator update.", "disc", low=0, group="discriminator")
    disc_batch: int = setting(
        256, "Demonstration pairs per discriminator update.", "disc", low=1, group="discriminator"
    )
    disc_lr: float = setting(
        3e-4, "Discriminator learning rate (Adam).", "disc", low=0.0, open_low=True, group="discriminator"
    )
    hidden: tuple[int, ...] = setting(
        (100, 100), "Hidden layer sizes of every network, comma-separated.", group="generator"
    )
    # ---------------------------------------------------------------- generator
    learner: str = setting(
        "trpo", "Generator learner: trpo (paper) or ppo.", "online", choices=LEARNER_NAMES, group="generator"
    )
    init_policy: str = setting(
        "none",
        "Online imitation: none (the policy starts at random) or bc (its mean starts "
        "as a behavioural clone of the demonstrations: --bc-steps gradient steps, stopped at "
        "the best held-out error on 20% of blocks of 50 rows; its std as without).",
        "online",
        choices=INIT_POLICIES,
        group="generator",
    )
    bc_term: float = setting(
        0.0,
        "Online imitation: weight lambda_0 of a behavioural-cloning term kept in the policy objective, "
        "lambda_k E_D[log pi(a|s)] beside the learner's surrogate, lambda_k = lambda_0 --bc-term-decay^k at "
        "iteration k (DAPG's; 0: none). After a cloned start (--init-policy) it keeps the agent near that clone.",
        "online",
        low=0.0,
        group="generator",
    )
    bc_term_decay: float = setting(
        0.95,
        "The BC term's decay per learner iteration (lambda_1 of DAPG: 0.95 halves it in 14 iterations).",
        "online",
        low=0.0,
        high=1.0,
        open_low=True,
        group="generator",
    )
    batch_size: int = setting(
        5000,
        "Transitions per generator update (paper: 5,000; the authors' code: 1,000).",
        "online",
        low=1,
        group="generator",
    )
    num_envs: int = setting(20, "Environments stepped together.", "online", low=1, group="generator")
    num_workers: int = setting(
        2, "Worker processes for the environments (0: this process).", "online", low=0, high=1024, group="run"
    )
    device: str = setting(
        "cpu",
        "Where the policy, value and discriminator update: cpu, cuda (cuda:N) or auto "
        "(a GPU where there is one); environments and rollouts stay on the CPU.",
        "online",
        group="run",
    )
    torch_threads: int = setting(
        0,
        "Torch threads for the updates (0: all cores with worker processes; use 1 on a "
        "machine shared with other jobs).",
        low=0,
        high=1024,
        group="run",
    )
    gamma: float = setting(0.995, "Discount factor.", "online", low=0.0, high=1.0, group="generator")
    gae_lambda: float = setting(0.97, "GAE lambda.", "online", low=0.0, high=1.0, group="generator")
    max_kl: float = setting(0.01, "TRPO's KL step size.", "trpo", low=0.0, open_low=True, group="generator")
    trpo_kl_std: str = setting(
        "tied",
        "The policy's std in TRPO's trust region: tied (the KL's old std is the live parameter, so the KL bounds "
        "the mean's step only and the std moves by the damped gradient: every result of this project so far) or "
        "full (the old std frozen, the KL of both, as in Schulman et al. 2015).",
        "trpo",
        choices=TRPO_KL_STDS,
        group="generator",
    )
    log_std_init: float = setting(
        0.0, "Initial log standard deviation of the Gaussian policy.", low=-20.0, high=5.0, group="generator"
    )
    entropy_coef: float = setting(
        0.0,
        "Weight of the policy's entropy in its objective (paper: none; the UID authors' code: 1e-4).",
        "online",
        low=0.0,
        group="generator",
    )
    obs_norm: bool = setting(True, "Running observation normalisation for policy and value.", group="generator")
    policy_mean: str = setting(
        "linear",
        "Policy mean: linear (the MLP's output) or tanh (squashed into [-1, 1]: the UID authors' code).",
        choices=POLICY_MEANS,
        group="generator",
    )
    bootstrap_truncation: bool = setting(
        True, "Bootstrap the value at time limits (--no-...: the authors' behaviour).", "online", group="generator"
    )
    # ---------------------------------------------------------------- evaluation (paper: 10 episodes every 5,000 steps)
    eval_every: int = setting(5000, "Evaluate every this many steps (paper: 5,000).", low=1, group="evaluation")
    eval_episodes: int = setting(10, "Episodes per evaluation, mean action (paper: 10).", low=1, group="evaluation")
    eval_schedule: str = setting(
        "paper",
        "paper: evaluate every --eval-every steps throughout; tail: that densely "
        "only in the last --eval-window evaluations' span, every --eval-sparse-every "
        "steps before it (same reported number, less evaluation).",
        "online",
        choices=EVAL_SCHEDULES,
        group="evaluation",
    )
    eval_window: int = setting(
        100, "Evaluations whose mean is the paper's reported number (the last 100).", low=1, group="evaluation"
    )
    eval_sparse_every: int = setting(
        50_000, "tail schedule: evaluation spacing before the final window.", "online", low=1, group="evaluation"
    )
    final_window: int = setting(10, "Evaluations averaged into final_return (the last 10).", low=1, group="evaluation")
    checkpoint_every: int = setting(250_000, "Checkpoint every this many steps.", "online", low=1, group="run")
    env_kwargs: dict[str, Any] = setting(None, "Gymnasium keyword KEY=VALUE (repeatable).", factory=dict, group="run")
    preset: str = setting(
        "paper", "paper (defaults) or fast (tiny budget: runs in seconds).", choices=PRESET_NAMES, group="run"
    )

    def to_json(self) -> str:
        """``config.json``: every field, with uidil's version and the record schema (:mod:`uidil.version`)."""
        return json.dumps({**dataclasses.asdict(self), **record_stamp()}, indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        """A *stored* configuration (a run's ``config.json``, a sweep's plan). Runs record every
        method-dependent default as a value (:func:`uidil.algorithms.methods.resolve_defaults`); a
        ``None`` there comes from a run made before the defaults changed (gradient penalty 0 for
        GAIL-type, critic unbounded for WAIL) and reads as the value that run used."""
        if not isinstance(d, dict):
            raise UidError(f"not a uidil run configuration: {stored_config_problem(d)}")
        d = dict(d)
        schema = d.pop("schema", None)
        d.pop("uidil_version", None)
        if isinstance(schema, int) and schema > RECORD_SCHEMA:
            raise UidError(
                f"this configuration was written with record schema {schema}, newer than this uidil's "
                f"({RECORD_SCHEMA}): upgrade uidil to read it"
            )
        problem = stored_config_problem(d)
        if problem:
            raise UidError(f"not a uidil run configuration: {problem}")
        method = d.get("method", "uid-gail")
        for name, legacy in LEGACY_DEFAULTS.items():
            if name in d and d[name] is None and method in legacy:
                d[name] = legacy[method]
        return cls.from_fields(d)

    @classmethod
    def from_fields(cls, fields: dict[str, Any]) -> TrainConfig:
        """A *new* configuration from field values (``None``: the method's default)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(fields) - names
        if unknown:
            raise unknown_name("setting", sorted(unknown)[0], names)
        fields = dict(fields)
        if isinstance(fields.get("alpha"), str) and fields["alpha"].strip().lower() == "auto":
            del fields["alpha"]  # --alpha auto: estimated from data, starting at the default
            fields["alpha_estimate"] = "bbe"
        if "hidden" in fields:
            fields["hidden"] = tuple(fields["hidden"])
        return cls(**fields)

    @classmethod
    def from_preset(cls, preset: str, **fields: Any) -> TrainConfig:
        """A configuration with a preset's values (``fast``: a tiny budget that runs in seconds;
        ``paper``: the defaults) for every field not given; the fields given win."""
        return apply_preset(cls.from_fields(fields), preset, set(fields))


FIELDS: dict[str, dataclasses.Field] = {f.name: f for f in dataclasses.fields(TrainConfig)}


def _fits(value: Any, hint: Any) -> bool:
    """Whether a stored value has a field's declared type, in JSON's forms (a list for a tuple, an integer
    for a float; ``true`` is not a number)."""
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        return any(_fits(value, h) for h in typing.get_args(hint))
    if hint is type(None) or value is None:
        return hint is type(None) and value is None
    if hint is Any:
        return True
    if isinstance(value, bool):
        return hint is bool
    if hint is float:
        return isinstance(value, (int, float))
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple:
        return isinstance(value, (list, tuple)) and all(_fits(v, args[0]) for v in value)
    if origin is dict:
        return isinstance(value, dict) and all(isinstance(k, str) for k in value)
    return isinstance(value, origin or hint)


_KINDS = {
    int: "an integer",
    float: "a number",
    str: "a string",
    bool: "true or false",
    type(None): "null",
}


def _kind(hint: Any) -> str:
    """A field's type in words (``an integer``, ``a number or null``, ...)."""
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        return " or ".join(_kind(h) for h in typing.get_args(hint))
    if typing.get_origin(hint) is tuple:
        return f"a list of {_kind(typing.get_args(hint)[0])[3:]}s"
    if typing.get_origin(hint) is dict:
        return "an object (JSON {...})"
    return _KINDS.get(hint, str(hint))


def stored_config_problem(d: Any) -> str | None:
    """What makes ``d`` (a parsed ``config.json`` or a sweep plan's entry) not a stored :class:`TrainConfig`: not
    a JSON object, a key that is no setting, or a value of the wrong type; None when it is one. A configuration
    of a newer record schema is not judged (:meth:`TrainConfig.from_dict` says to upgrade)."""
    import difflib

    if not isinstance(d, dict):
        kind = {list: "a list", str: "a string", type(None): "null"}.get(type(d), type(d).__name__)
        return f"it holds {kind}, not an object of settings"
    schema = d.get("schema")
    if isinstance(schema, int) and not isinstance(schema, bool) and schema > RECORD_SCHEMA:
        return None
    for key in d:
        if key not in FIELDS and key not in RECORD_KEYS:
            close = difflib.get_close_matches(str(key), list(FIELDS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            return f"{key!r} is no setting of uidil {__version__}{hint}"
    hints = _hints()
    for key, value in d.items():
        if key in FIELDS and not _fits(value, hints[key]):
            return f"{key} must be {_kind(hints[key])}, got {value!r}"
    return None


@functools.cache
def _hints() -> dict[str, Any]:
    """Each :class:`TrainConfig` field's declared type."""
    return typing.get_type_hints(TrainConfig)


def check_ranges(cfg: TrainConfig) -> None:
    """Refuse a number of the wrong type, not finite, or outside its field's declared range, and a name
    outside its field's declared choices, with one line naming the option (the same check for the command
    line, specs and ``uidil.train``)."""
    import math

    for name, f in FIELDS.items():
        check_choice(cfg, name)
        low, high = f.metadata.get("low"), f.metadata.get("high")
        if low is None and high is None:
            continue
        value = getattr(cfg, name)
        if value is None and f.default is None:
            continue  # the method's default
        flag = "--" + name.replace("_", "-")
        integral = isinstance(low, int) and not isinstance(low, bool)
        kind = "a whole number" if integral else "a number"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (integral and not isinstance(value, int)):
            raise UidError(f"{flag} must be {kind}, got {value!r}")
        if not math.isfinite(value):
            raise UidError(f"{flag} must be a finite number, got {value!r}")
        lo_ok = low is None or (value > low if f.metadata["open_low"] else value >= low)
        hi_ok = high is None or (value < high if f.metadata["open_high"] else value <= high)
        if not (lo_ok and hi_ok):
            num = lambda x: f"{x:,}" if isinstance(x, int) else f"{x:g}"  # noqa: E731
            lo = "" if low is None else ("(" if f.metadata["open_low"] else "[") + num(low)
            hi = "" if high is None else num(high) + (")" if f.metadata["open_high"] else "]")
            where = (
                f"in {lo}, {hi}"
                if low is not None and high is not None
                else f"{'>' if f.metadata['open_low'] else '>='} {num(low)}"
                if low is not None
                else f"{'<' if f.metadata['open_high'] else '<='} {num(high)}"
            )
            raise UidError(f"{flag} must be {where}, got {value!r}")


def check_choice(cfg: Any, name: str) -> None:
    """Refuse a value of field ``name`` outside its declared ``choices`` (``None`` passes where it is the field's
    default: the method's), naming the option, the closest choices and all of them (:func:`check_ranges` runs
    it for every field; a function handed a configuration that may not have been checked runs it for its own)."""
    f = FIELDS[name]
    choices, value = f.metadata.get("choices"), getattr(cfg, name)
    if choices is None or value in choices or (value is None and f.default is None):
        return
    flag = "--" + name.replace("_", "-")
    note = f.metadata["choice_notes"].get(value) if isinstance(value, str) else None
    if note:
        raise UidError(f"{flag} {value}: {note}. Valid: {', '.join(sorted(choices))}.")
    raise unknown_name(f"{flag} value", str(value), choices)


_GAIL_TYPE = ("gail", "uid-gail", "uid-f", "pu-gail", "wgail", "2iwil", "ic-gail")
#: what ``None`` meant in runs stored before the defaults were chosen by the ablation (uidil <= 0.3:
#: results/ablation-discriminator): gradient penalty 0 for GAIL-type and 10 for WAIL-type, WAIL's critic
#: unbounded. Those runs stored ``correction`` as a value ("nnpu"), so it needs no entry.
LEGACY_DEFAULTS: dict[str, dict[str, Any]] = {
    "grad_penalty": {**{m: 0.0 for m in _GAIL_TYPE}, "wail": 10.0, "uid-wail": 10.0},
    "critic_bound": {"wail": 0.0, "uid-wail": 5.0},
}

#: Fields that do not change what a run computes (where it is written, how many cores it uses, what
#: started it): reports group runs by every other field read by the method, except the seed.
#: (``num_workers`` is not one of them: the policy's action noise comes from one generator per worker
#: process, so the same seed gives other numbers with another worker count.)
NOT_RESULT_FIELDS = frozenset({"out", "seed", "torch_threads", "checkpoint_every", "preset"})

#: Fields a resumed run may change (everything else must equal what the run was started with).
RESUMABLE_CHANGES = frozenset({"steps", "torch_threads", "device", "out", "preset"})


def resume_changes(stored: TrainConfig, given: dict[str, Any]) -> list[str]:
    """Fields in ``given`` that differ from the run's stored configuration and may not change on resume."""
    old = dataclasses.asdict(stored)
    bad = []
    for k, v in given.items():
        if k in RESUMABLE_CHANGES:
            continue
        ov = old.get(k)
        if k == "hidden":
            ov, v = tuple(ov or ()), tuple(v)
        if ov != v:
            bad.append(f"{k} (the run has {ov!r}, given {v!r})")
    return bad


def next_eval_step(cfg: TrainConfig, step: int) -> int:
    """The first step after ``step`` at which the schedule evaluates.

    ``paper``: every ``eval_every`` steps. ``tail``: every ``eval_every`` steps once past
    ``steps - eval_window * eval_every`` (the final window whose evaluations give the reported
    number), and every ``eval_sparse_every`` steps before it.
    """
    dense = (step // cfg.eval_every + 1) * cfg.eval_every
    if cfg.eval_schedule == "paper":
        return dense
    start = cfg.steps - cfg.eval_window * cfg.eval_every
    if dense > start:
        return dense
    sparse = (step // cfg.eval_sparse_every + 1) * cfg.eval_sparse_every
    # the first dense evaluation of the window: the first multiple of eval_every past its start
    first_dense = (max(start, 0) // cfg.eval_every + 1) * cfg.eval_every
    return min(sparse, first_dense)


def evaluations(cfg: TrainConfig) -> int:
    """How many evaluations a run of ``cfg.steps`` steps makes under its schedule (batches aside)."""
    n, step, last = 0, 0, 0
    while (step := next_eval_step(cfg, step)) <= cfg.steps:
        n, last = n + 1, step
    return n + (last != cfg.steps)  # the loop also evaluates at the end of training


#: Presets override defaults; ``fast`` runs any command end to end in seconds (smoke tests, CI).
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "fast": {
        "steps": 2000,
        "batch_size": 500,
        "num_envs": 2,
        "num_workers": 0,
        "eval_every": 1000,
        "eval_episodes": 2,
        "hidden": (32, 32),
        "disc_updates": 2,
        "checkpoint_every": 1000,
        "env_kwargs": {"max_episode_steps": 200},
        "rex_pairs": 200,
        "rex_snippet": 20,
        "rex_iterations": 100,
        "drex_episodes": 1,
        "bc_steps": 200,
        "score_steps": 50,
        "select_episodes": 2,
        "conf_steps": 100,
    },
}


def apply_preset(cfg: TrainConfig, preset: str, explicit: set[str]) -> TrainConfig:
    """Apply a preset's values to every field the user did not set explicitly."""
    if not isinstance(preset, str) or preset not in PRESETS:
        raise unknown_name("preset", str(preset), PRESETS)
    values = {k: v for k, v in PRESETS[preset].items() if k not in explicit}
    if "env_kwargs" in values:
        values["env_kwargs"] = {**values["env_kwargs"], **cfg.env_kwargs}
    return dataclasses.replace(cfg, preset=preset, **values)
