"""Behavioural cloning baselines: BC and BCND.

- **BC**: maximum likelihood of the demonstration actions under a Gaussian policy,
  min_theta -E_(s,a)~D[log pi_theta(a|s)] (:func:`bc_loss`, :func:`fit_bc`).
- **BCND** (Sasaki & Yamashina, *Behavioral Cloning from Noisy Demonstrations*, ICLR 2021): an
  ensemble of K policies trained for M rounds. Round 1 is plain BC. In round m > 1 every
  demonstration pair gets the weight R(s, a) = (1/K) sum_k pi_k^(m-1)(a|s), the likelihood (not
  the log-likelihood) of the pair under the previous round's ensemble, and each new member
  minimises the weighted BC loss -E_D[R(s, a) log pi(a|s)]. Pairs far from the dominant mode of
  the data get small likelihoods, so the optimal behaviour wins over rounds (:func:`bcnd_weights`,
  :func:`fit_bcnd`, :class:`EnsemblePolicy`).

Actions are used as given: clip them to the action bounds before calling these functions if that
is wanted (the demonstration sets store actions unclipped).

Defaults and their sources (see ``docs/methods/bc.md`` and ``docs/methods/bcnd.md``):

===================== ========= ==============================================================
setting               default   source
===================== ========= ==============================================================
ensemble size K       5         BCND paper (K = 5); also the value of a public reimplementation
rounds M              5         chosen ("several rounds"); the reimplementation also uses 5
subsets               disjoint  each member trains on its own 1/K of the data, as in the
                                public reimplementation (our reading of the paper's Algorithm 1)
batch size            256       chosen (the reimplementation uses 128)
learning rate (Adam)  1e-3      chosen (the reimplementation uses 1e-4 with AdamW)
steps per round       required  no default: depends on the data size
weights               mean 1    ours: R is rescaled to mean 1 over the data (a constant factor,
                                which leaves the minimiser unchanged)
===================== ========= ==============================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor

from uidil.errors import UidError
from uidil.history import start_episodes
from uidil.nets import GaussianPolicy, NumpyActor, RunningNorm, adam

#: rows per forward pass when scoring a whole data set (bounds memory on large sets)
_CHUNK = 65_536
#: how often over its budget :func:`fit_bc` measures the held-out error when validating
VALIDATION_CHECKS = 50
SUBSETS = ("disjoint", "all")


# ----------------------------------------------------------------------------- BC


def bc_loss(
    policy: GaussianPolicy, obs: Tensor, act: Tensor, weights: Tensor | None = None, normalize: bool = True
) -> Tensor:
    """Negative mean log-likelihood of the actions ``act`` [B, A] at ``obs`` [B, O] under ``policy``.

    With ``weights`` [B] (non-negative): ``normalize=True`` gives the weighted mean
    sum_i w_i nll_i / sum_i w_i; ``normalize=False`` gives mean_i(w_i nll_i), the plain Monte-Carlo
    estimate of E_D[w(s, a) (-log pi(a|s))] (what :func:`fit_bc` uses, with weights of mean 1).
    Actions are taken as given (no clipping).
    """
    # nll_i = -log pi(a_i|s_i): diagonal Gaussian log density summed over action dimensions
    nll = -policy.log_prob(obs, act)
    if weights is None:
        # plain BC: average over the batch
        return nll.mean()
    w = torch.as_tensor(weights, dtype=nll.dtype).reshape(nll.shape)
    if not normalize:
        # Monte-Carlo estimate of E[w * nll]
        return (w * nll).mean()
    # weighted mean; the clamp only guards a batch whose weights are all zero
    return (w * nll).sum() / w.sum().clamp_min(torch.finfo(nll.dtype).tiny)


def as_pairs(obs: Any, act: Any) -> tuple[np.ndarray, np.ndarray]:
    """(obs [N, O], act [N, A]) as contiguous float32, refused unless they are two tables of the same N >= 1."""
    o = np.ascontiguousarray(obs, dtype=np.float32)
    a = np.ascontiguousarray(act, dtype=np.float32)
    if o.ndim != 2 or a.ndim != 2 or o.shape[0] != a.shape[0]:
        raise UidError(
            f"observations and actions must be [N, obs_dim] and [N, act_dim] with the same N, "
            f"got {o.shape} and {a.shape}"
        )
    if o.shape[0] == 0:
        raise UidError("behavioural cloning needs at least one transition, got 0")
    return o, a


def effective_sample_fraction(w: np.ndarray) -> float:
    """(sum w)^2 / (N sum w^2) of weights ``w`` [N]: 1 when all are equal, 1/N when one holds all."""
    w = np.asarray(w, dtype=np.float64)
    return float(w.sum() ** 2 / (w.size * np.square(w).sum()))


def check_weights(weights: Any, n: int) -> np.ndarray:
    """Per-pair weights [n], refused unless finite, non-negative and not all zero; rescaled to mean 1."""
    w = np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != (n,):
        raise UidError(f"weights must have shape ({n},), got {np.shape(weights)}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise UidError("weights must be finite and non-negative")
    if w.sum() <= 0:
        raise UidError("weights are all zero: nothing to learn from")
    return w / w.mean()


def check_budget(steps: int, batch_size: int, obs_noise: float = 0.0) -> None:
    """Refuse a clone's budget that cannot train: fewer than one step or one pair per batch, negative noise."""
    if steps < 1:
        raise UidError(f"steps must be at least 1, got {steps}")
    if not obs_noise >= 0:
        raise UidError(f"obs_noise must be >= 0 (a multiple of each observation column's std), got {obs_noise}")
    if batch_size < 1:
        raise UidError(f"batch_size must be at least 1, got {batch_size}")


def fit_bc(
    policy: GaussianPolicy,
    obs: np.ndarray,
    act: np.ndarray,
    *,
    steps: int,
    batch_size: int = 256,
    lr: float = 1e-3,
    weights: np.ndarray | None = None,
    seed: int = 0,
    callback: Callable[[int, dict[str, float]], None] | None = None,
    eval_every: int = 0,
    update_norm: bool = True,
    validation: tuple[np.ndarray, np.ndarray] | None = None,
    obs_noise: float = 0.0,
) -> dict[str, float]:
    """Train ``policy`` in place by Adam on :func:`bc_loss` over shuffled minibatches.

    - ``obs`` [N, obs_dim], ``act`` [N, act_dim]: the demonstration pairs (actions as given).
    - ``steps``: gradient steps; minibatches of ``batch_size`` (at most N) are drawn from a fresh
      permutation of the data each epoch, with a generator seeded by ``seed``.
    - ``weights`` [N] (optional, non-negative): per-pair weights, rescaled to mean 1 over the data;
      the minibatch loss is then mean(w * nll), an unbiased estimate of E_D[w (-log pi)].
    - The policy's observation normaliser (a :class:`~uidil.nets.RunningNorm`) is updated once
      with all of ``obs`` before training when ``update_norm`` (BC sees the whole data set, so
      the statistics are those of the data).
    - ``callback(step, metrics)`` is called after every ``eval_every`` steps (``eval_every > 0``),
      with ``metrics = {"bc/loss": mean minibatch loss since the last call}``.

    - ``validation`` = (obs [M, O], act [M, A]): held-out pairs. The mean action's squared error on
      them, mean_i ||mu(s_i) - a_i||^2 (what the evaluation plays; the likelihood keeps improving as
      the std shrinks while the mean degrades), is measured :data:`VALIDATION_CHECKS` times over the
      budget, and the policy ends as it was at the best measurement (early stopping: a clone of few
      pairs overfits long before the budget ends); the last ``callback`` sees the selected policy.

    - ``obs_noise`` > 0: each minibatch's observations get Gaussian noise of ``obs_noise`` times each column's
      std over ``obs`` (from a generator of its own, seeded by ``seed``: the minibatches are those of 0), so
      the clone learns the demonstrated action also near the demonstrated states (input-noise augmentation,
      an offline stand-in for DART's noise injection).

    Returns ``{"bc/loss": mean minibatch loss over the last interval (the last eval_every steps,
    or the last min(steps, 100)), "bc/log_std": mean log std, "bc/steps": steps}``, with validation
    also ``"bc/val_mse"`` (the selected policy's) and ``"bc/selected_step"``.
    """
    check_budget(steps, batch_size, obs_noise)
    o_np, a_np = as_pairs(obs, act)
    n = o_np.shape[0]
    w = None if weights is None else torch.as_tensor(check_weights(weights, n), dtype=torch.float32)
    if update_norm and isinstance(norm := getattr(policy, "norm", None), RunningNorm):
        norm.update(o_np)
    o, a = torch.from_numpy(o_np), torch.from_numpy(a_np)
    noise_gen = torch.Generator().manual_seed(int(seed) + 1) if obs_noise > 0 else None
    noise_scale = obs_noise * o.std(0, keepdim=True) if obs_noise > 0 else None

    def batch_loss(idx: Tensor) -> Tensor:
        ob = o[idx]
        if noise_scale is not None:
            ob = ob + noise_scale * torch.randn(ob.shape, generator=noise_gen)
        return bc_loss(policy, ob, a[idx], None if w is None else w[idx], normalize=False)

    val = None if validation is None else tuple(torch.from_numpy(x) for x in as_pairs(*validation))

    def val_error() -> float:
        assert val is not None
        with torch.no_grad():  # the mean action's squared error: what the evaluation plays
            return float(((policy(val[0])[0] - val[1]) ** 2).sum(-1).mean())

    return minibatch_fit(
        policy,
        n,
        batch_loss,
        steps=steps,
        batch_size=batch_size,
        lr=lr,
        seed=seed,
        val_error=None if val is None else val_error,
        callback=callback,
        eval_every=eval_every,
    )


def minibatch_fit(
    policy: torch.nn.Module,
    n: int,
    batch_loss: Callable[[Tensor], Tensor],
    *,
    steps: int,
    batch_size: int = 256,
    lr: float = 1e-3,
    seed: int = 0,
    val_error: Callable[[], float] | None = None,
    callback: Callable[[int, dict[str, float]], None] | None = None,
    eval_every: int = 0,
) -> dict[str, float]:
    """The loop of every clone (:func:`fit_bc`, :func:`uidil.algorithms.sequence.fit_sequence`): Adam on
    ``batch_loss(idx)`` for ``steps`` steps, ``idx`` [min(batch_size, n)] indices of the ``n`` training units
    (pairs, or the first rows of windows) from a fresh permutation each epoch, drawn by a generator seeded
    by ``seed``.

    - ``val_error()`` (optional): the held-out error of the policy as it stands, measured
      :data:`VALIDATION_CHECKS` times over the budget; the policy ends as it was at the best measurement
      (early stopping) and no step follows the last measurement.
    - ``callback(step, {"bc/loss": mean loss since the last call, ...})`` every ``eval_every`` steps
      (``eval_every > 0``); the last one sees the selected policy and ``"bc/val_mse"``, ``"bc/selected_step"``.

    Returns ``{"bc/loss": mean minibatch loss over the last interval (the last eval_every steps, or the last
    min(steps, 100)), "bc/log_std": mean log std, "bc/steps": steps}``, with validation also ``"bc/val_mse"``
    (the selected policy's) and ``"bc/selected_step"``.
    """
    check_budget(steps, batch_size)
    bs = min(batch_size, n)
    gen = torch.Generator().manual_seed(int(seed))
    opt = adam(policy.parameters(), lr=lr)
    window = eval_every if eval_every > 0 else min(steps, 100)
    perm, pos = torch.randperm(n, generator=gen), 0
    loss_sum, loss_count = 0.0, 0
    last = float("nan")
    check = max(1, steps // VALIDATION_CHECKS)
    last_check = steps - steps % check if steps >= check else steps
    best: tuple[float, int, dict[str, Tensor]] | None = None
    selected: dict[str, float] = {}
    for step in range(1, steps + 1):
        if pos + bs > n:  # start a new epoch
            perm, pos = torch.randperm(n, generator=gen), 0
        idx = perm[pos : pos + bs]
        pos += bs
        loss = batch_loss(idx)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if steps - step < window or eval_every > 0:
            loss_sum += loss.item()
            loss_count += 1
        if val_error is not None and (step % check == 0 or step == last_check):
            v = val_error()
            if best is None or v < best[0]:  # the held-out loss so far: keep this policy
                best = (v, step, {k: t.detach().clone() for k, t in policy.state_dict().items()})
            if step == last_check:  # end as the best: the last callback sees the selected policy
                policy.load_state_dict(best[2])
                selected = {"bc/val_mse": best[0], "bc/selected_step": float(best[1])}
        if eval_every > 0 and step % eval_every == 0:
            last = loss_sum / loss_count
            loss_sum, loss_count = 0.0, 0
            if callback is not None:
                callback(step, {"bc/loss": last, **selected})
        if selected and step == last_check:
            break  # the selected policy is final: no step after the last measurement
    if loss_count:
        last = loss_sum / loss_count
    if best is not None and not selected:
        policy.load_state_dict(best[2])
        selected = {"bc/val_mse": best[0], "bc/selected_step": float(best[1])}
    log_std = policy.log_std
    assert isinstance(log_std, Tensor)
    return {"bc/loss": last, "bc/log_std": float(log_std.detach().mean()), "bc/steps": float(steps), **selected}


# ----------------------------------------------------------------------------- COBC


def cobc_remember_rate(step: int, steps_per_epoch: float, forget_rate: float, gradual_epochs: int = 10) -> float:
    """Co-teaching's schedule: the share 1 - R(e) of each minibatch a clone keeps at epoch e = step // steps_per_epoch,
    with the forget rate R(e) = forget_rate * min(e / gradual_epochs, 1) rising linearly over the first
    ``gradual_epochs`` epochs (Han et al. 2018; VILD's COBC: forget_rate 0.4, 10 epochs)."""
    epoch = int(step // max(steps_per_epoch, 1.0))
    ramp = 1.0 if gradual_epochs <= 0 else min(epoch / gradual_epochs, 1.0)
    return 1.0 - forget_rate * ramp


def small_loss_rows(errors: Tensor, remember: float) -> Tensor:
    """The indices of the ``max(1, int(remember * B))`` rows of ``errors`` [B] with the smallest values, smallest
    first: the pairs a co-teaching clone finds easiest (likely clean) and hands to its peer."""
    keep = max(1, int(remember * errors.shape[0]))
    return torch.argsort(errors)[:keep]


def fit_cobc(
    policies: tuple[GaussianPolicy, GaussianPolicy],
    obs: np.ndarray,
    act: np.ndarray,
    *,
    steps: int,
    forget_rate: float = 0.4,
    gradual_epochs: int = 10,
    batch_size: int = 256,
    lr: float = 1e-3,
    seed: int = 0,
    validation: tuple[np.ndarray, np.ndarray] | None = None,
    callback: Callable[[int, dict[str, float]], None] | None = None,
    eval_every: int = 0,
) -> dict[str, float]:
    """Co-teaching BC (COBC, the label-free baseline of VILD, Tangkaratt et al. ICML 2020; co-teaching: Han et al.,
    NeurIPS 2018): two clones f, g trained together, each on the pairs its *peer* finds easiest.

    Per minibatch B (the same rows for both, drawn as in :func:`fit_bc`):

        e_f(i) = 0.5 mean_d (mu_f(s_i)_d - a_i,d)^2      (and e_g: each clone's per-pair error, no gradient)
        S_f = the (1 - R(t)) |B| rows of smallest e_f,   S_g likewise   (:func:`small_loss_rows`)
        f <- Adam step on bc_loss(f, S_g),   g <- Adam step on bc_loss(g, S_f)

    with R(t) of :func:`cobc_remember_rate`. Small-loss pairs are likely clean; two clones that learn differently
    filter each other's mistakes. ``bc_loss`` is this project's likelihood loss (VILD's: the mean's squared error),
    so COBC differs from BC here in which rows each step trains on, nothing else.

    - ``validation`` (obs, act): early stopping as :func:`fit_bc` (the first clone's held-out squared error of the
      mean action, measured :data:`VALIDATION_CHECKS` times; both clones end as they were at its best).
    - ``callback(step, metrics)`` every ``eval_every`` steps before the last (the clones as they stand). Returns ``{"cobc/loss", "cobc/remember",
      "bc/steps"}`` and with validation ``"bc/val_mse"``, ``"bc/selected_step"``.
    The first clone is the one played (VILD evaluates its first network).
    """
    if steps < 1:
        raise UidError(f"steps must be at least 1, got {steps}")
    if not 0.0 <= forget_rate < 1.0:
        raise UidError(f"cobc forget rate must be in [0, 1), got {forget_rate}")
    o_np, a_np = as_pairs(obs, act)
    n = o_np.shape[0]
    f, g = policies
    for p in policies:
        if isinstance(norm := getattr(p, "norm", None), RunningNorm):
            norm.update(o_np)
    o, a = torch.from_numpy(o_np), torch.from_numpy(a_np)
    bs = min(batch_size, n)
    per_epoch = n / bs
    gen = torch.Generator().manual_seed(int(seed))
    opt_f, opt_g = adam(f.parameters(), lr=lr), adam(g.parameters(), lr=lr)
    val = None if validation is None else tuple(torch.from_numpy(x) for x in as_pairs(*validation))
    check = max(1, steps // VALIDATION_CHECKS)
    best: tuple[float, int, list[dict[str, Tensor]]] | None = None
    perm, pos = torch.randperm(n, generator=gen), 0
    loss_sum, loss_count, remember = 0.0, 0, 1.0
    for step in range(1, steps + 1):
        if pos + bs > n:
            perm, pos = torch.randperm(n, generator=gen), 0
        idx = perm[pos : pos + bs]
        pos += bs
        ob, ab = o[idx], a[idx]
        remember = cobc_remember_rate(step - 1, per_epoch, forget_rate, gradual_epochs)
        with torch.no_grad():  # each clone's per-pair error of its mean action
            e_f = 0.5 * ((f(ob)[0] - ab) ** 2).mean(-1)
            e_g = 0.5 * ((g(ob)[0] - ab) ** 2).mean(-1)
        keep_f, keep_g = small_loss_rows(e_f, remember), small_loss_rows(e_g, remember)
        loss_f = bc_loss(f, ob[keep_g], ab[keep_g])  # f learns from what g finds easy
        loss_g = bc_loss(g, ob[keep_f], ab[keep_f])
        for opt, loss in ((opt_f, loss_f), (opt_g, loss_g)):
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        loss_sum += float(loss_f.item())
        loss_count += 1
        if val is not None and (step % check == 0 or step == steps):
            with torch.no_grad():
                v = float(((f(val[0])[0] - val[1]) ** 2).sum(-1).mean())
            if best is None or v < best[0]:
                best = (v, step, [{k: t.detach().clone() for k, t in p.state_dict().items()} for p in policies])
        if eval_every > 0 and step % eval_every == 0 and step < steps and callback is not None:
            callback(step, {"cobc/loss": loss_sum / loss_count, "cobc/remember": remember})
            loss_sum, loss_count = 0.0, 0
    out = {"cobc/loss": loss_sum / max(loss_count, 1), "cobc/remember": remember, "bc/steps": float(steps)}
    if best is not None:
        for p, sd in zip(policies, best[2], strict=True):
            p.load_state_dict(sd)
        out |= {"bc/val_mse": best[0], "bc/selected_step": float(best[1])}
    return out


# ----------------------------------------------------------------------------- BCND


@torch.no_grad()
def _log_probs(policies: Sequence[GaussianPolicy], obs: np.ndarray, act: np.ndarray) -> np.ndarray:
    """log pi_k(a_i|s_i) for every member k and row i, [K, N] float64."""
    out = np.empty((len(policies), obs.shape[0]), np.float64)
    for lo in range(0, obs.shape[0], _CHUNK):
        o = torch.from_numpy(obs[lo : lo + _CHUNK])
        a = torch.from_numpy(act[lo : lo + _CHUNK])
        for k, p in enumerate(policies):
            out[k, lo : lo + _CHUNK] = p.log_prob(o, a).double().numpy()
    return out


def _logsumexp(x: np.ndarray, axis: int) -> np.ndarray:
    m = np.max(x, axis=axis, keepdims=True)
    return np.squeeze(m, axis) + np.log(np.sum(np.exp(x - m), axis=axis))


def bcnd_log_reward(policies: Sequence[GaussianPolicy], obs: np.ndarray, act: np.ndarray) -> np.ndarray:
    """log R(s, a) = log((1/K) sum_k pi_k(a|s)) for every row, [N] float64 (logsumexp - log K)."""
    if not policies:
        raise UidError("BCND weights need at least one policy")
    o, a = as_pairs(obs, act)
    # logsumexp over the K members of log pi_k(a|s), minus log K: the log of the mean likelihood
    return _logsumexp(_log_probs(policies, o, a), axis=0) - math.log(len(policies))


def bcnd_weights(policies: Sequence[GaussianPolicy], obs: np.ndarray, act: np.ndarray) -> np.ndarray:
    """BCND's per-pair weights R(s, a) = (1/K) sum_k pi_k(a|s), rescaled to mean 1 over the rows.

    Returns [N] float64 with mean 1. The rescaling divides by mean_i R(s_i, a_i), done in log
    space so that likelihoods far below the float range still give finite, correct ratios.
    """
    log_r = bcnd_log_reward(policies, obs, act)
    # w_i = R_i / mean_j R_j = exp(log R_i - logsumexp_j log R_j + log N)
    return np.exp(log_r - _logsumexp(log_r, axis=0) + math.log(log_r.shape[0]))


class EnsemblePolicy:
    """An ensemble of clones for evaluation and scoring (BCND's, ``--bc-ensemble``'s).

    ``mean_action(obs)`` (NumPy, [B, A]) is the average of the members' mean actions, so
    :func:`uidil.envs.vector.run_episodes` can use it like a :class:`~uidil.nets.NumpyActor`;
    ``log_prob(obs, act)`` (torch, [B]) is the log density of the uniform mixture of the members
    (feed-forward members only). ``actor(member)`` makes each member's actor (``NumpyActor``; a sequence
    policy's from :func:`uidil.algorithms.sequence.actor_for`, which keeps that member's own recurrent state or
    chunks); :meth:`start_episodes` passes an episode start on to every member's actor. Like ``NumpyActor``
    the copies are frozen: rebuild after training the members further.
    """

    def __init__(self, policies: Sequence[Any], actor: Callable[[Any], Any] = NumpyActor) -> None:
        if not policies:
            raise UidError("an ensemble needs at least one policy")
        self.members = list(policies)
        self._actors = [actor(p) for p in self.members]

    def __len__(self) -> int:
        return len(self.members)

    def start_episodes(self) -> None:
        """The copies were just reset: every member's actor starts afresh (a no-op for feed-forward members)."""
        for actor in self._actors:
            start_episodes(actor)

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        return np.mean([actor.mean_action(obs) for actor in self._actors], axis=0)

    @torch.no_grad()
    def log_prob(self, obs: Tensor, act: Tensor) -> Tensor:
        lp = torch.stack([p.log_prob(obs, act) for p in self.members])
        return torch.logsumexp(lp, dim=0) - math.log(len(self.members))


def _member_rows(n: int, ensemble: int, subsets: str, rng: np.random.Generator) -> list[np.ndarray]:
    if subsets == "all":
        return [np.arange(n)] * ensemble
    if n < ensemble:
        raise UidError(f"subsets='disjoint' needs at least {ensemble} transitions (one per member), got {n}")
    return [np.sort(part) for part in np.array_split(rng.permutation(n), ensemble)]


def fit_bcnd(
    make_policy: Callable[[], GaussianPolicy],
    obs: np.ndarray,
    act: np.ndarray,
    *,
    ensemble: int = 5,
    iterations: int = 5,
    steps_per_iteration: int,
    batch_size: int = 256,
    lr: float = 1e-3,
    seed: int = 0,
    subsets: str = "disjoint",
    callback: Callable[[int, list[GaussianPolicy], dict[str, Any]], None] | None = None,
) -> tuple[list[GaussianPolicy], dict[str, Any]]:
    """BCND: ``iterations`` rounds of ``ensemble`` weighted-BC policies; returns (last round's members, info).

    - ``make_policy()`` builds a fresh, untrained policy; each member of each round is a new one,
      built under its own torch seed (derived from ``seed``, round and member) so members differ.
    - Round 1: plain BC (R = 1). Round m > 1: weights :func:`bcnd_weights` of the previous round's
      members on all pairs, then each member is trained by :func:`fit_bc` with those weights for
      ``steps_per_iteration`` steps and its own minibatch seed.
    - ``subsets``: ``"disjoint"`` (default) splits the pairs once, at random, into K disjoint parts
      and member k always trains on part k; ``"all"`` trains every member on all pairs (they then
      differ only by initialisation and minibatch order).
    - ``callback(round, members, metrics)`` after each round (e.g. to evaluate
      ``EnsemblePolicy(members)``).

    ``info``: ``"bcnd/loss"`` (mean of the members' final losses in the last round),
    ``"bcnd/weight_ess"`` (effective sample size fraction (sum w)^2 / (N sum w^2) of the weights used
    in the last round; 1 for round 1), ``"history"`` (one metrics dict per round) and ``"weights"``
    ([N], mean 1): :func:`bcnd_weights` of the returned members, i.e. how plausible the final
    ensemble finds each demonstration pair.
    """
    if ensemble < 1:
        raise UidError(f"ensemble must be at least 1, got {ensemble}")
    if iterations < 1:
        raise UidError(f"iterations must be at least 1, got {iterations}")
    if subsets not in SUBSETS:
        raise UidError(f"subsets must be one of {SUBSETS}, got {subsets!r}")
    o, a = as_pairs(obs, act)
    n = o.shape[0]
    rows = _member_rows(n, ensemble, subsets, np.random.default_rng([seed, 0]))
    weights: np.ndarray | None = None
    members: list[GaussianPolicy] = []
    history: list[dict[str, float]] = []
    for m in range(1, iterations + 1):
        new: list[GaussianPolicy] = []
        losses = []
        for k in range(ensemble):
            member_seed = int(np.random.SeedSequence([seed, m, k]).generate_state(1)[0])
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(member_seed)
                policy = make_policy()
            r = rows[k]
            metrics = fit_bc(
                policy,
                o[r],
                a[r],
                steps=steps_per_iteration,
                batch_size=batch_size,
                lr=lr,
                weights=None if weights is None else weights[r],
                seed=member_seed,
            )
            losses.append(metrics["bc/loss"])
            new.append(policy)
        ess = 1.0 if weights is None else effective_sample_fraction(weights)
        record = {"round": float(m), "bcnd/loss": float(np.mean(losses)), "bcnd/weight_ess": ess}
        history.append(record)
        members = new
        if callback is not None:
            callback(m, members, dict(record))
        if m < iterations:
            weights = bcnd_weights(members, o, a)
    info: dict[str, Any] = dict(history[-1])
    info.pop("round")
    info["history"] = history
    info["weights"] = bcnd_weights(members, o, a)
    return members, info
