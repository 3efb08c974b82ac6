"""Export a trained policy to a file that runs without uidil: ONNX (onnxruntime, any language) or TorchScript.

The exported model is :class:`PolicyModule`: the observation normaliser, the mean network of every ensemble
member, their mean, the tanh squash where the policy has one and the clipping to the action bounds, so that its
action is :meth:`uidil.api.Policy.predict`'s deterministic one (to float32 rounding).

```python
import numpy as np
import onnxruntime as ort

session = ort.InferenceSession("policy.onnx")
(action,) = session.run(None, {"obs": obs[None].astype(np.float32)})  # [1, act_dim]
```

A policy with an observation history (``history`` = K > 0, ``--bc-history K``) has one more input and output:
``history`` [B, K, obs_dim], the K previous observations newest first, and ``next_history``, the same for the next
step. At an episode's first observation ``obs0`` the history is that observation K times,
``np.repeat(obs0[:, None, :], K, axis=1)`` (what :class:`uidil.history.ObservationHistory` does: an episode's first
row is ``[o_0, o_0, ..., o_0]``); after each step feed ``next_history`` back, and reset a row's history in the same
way when its episode restarts.

A recurrent clone (``--method bc-rnn``, ``--bc-policy rnn``) has one more input and output: ``state`` [B, S], zeros
at an episode's start, and ``next_state``, to feed back at the next step (``state_size`` S in the file's metadata).
It holds every member's LSTM state and, in its first column, the steps since that state last restarted: the model
sets the LSTM state to zero itself every ``seq_len`` steps, as :class:`uidil.algorithms.sequence.RecurrentActor`
does, so the caller only zeroes a row when its episode restarts::

    state = np.zeros((1, int(meta["state_size"])), np.float32)          # read_metadata(path)
    action, state = session.run(None, {"obs": obs[None].astype(np.float32), "state": state})

An action-chunking clone (``--method bc-chunk``, ``--bc-policy chunk``) takes and returns a ``state`` in the same
way: the episode's step and the weighted predictions the chunks of earlier steps made for the next k steps
(ACT's temporal ensembling, as :class:`uidil.algorithms.sequence.ChunkActor` plays it).
"""

from __future__ import annotations

import copy
import json
import warnings
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import nn

from uidil.algorithms.sequence import ChunkGaussianPolicy, RecurrentGaussianPolicy
from uidil.errors import UidError, unknown_name
from uidil.fileio import atomic_path
from uidil.nets import GaussianPolicy, RunningNorm
from uidil.version import __version__

if TYPE_CHECKING:
    from uidil.api import Policy

#: the formats of :func:`export_policy`
FORMATS = ("onnx", "torchscript")
#: the ONNX operator set of exported models (onnxruntime 1.12 and later run it)
OPSET = 17
#: the JSON of :func:`policy_metadata` inside a TorchScript file (``torch.jit.load(..., _extra_files=...)``)
TORCHSCRIPT_METADATA = "uidil.json"


class _Member(nn.Module):
    """One ensemble member's pieces every kind shares: the normaliser (explicit buffers: the float32 statistics the
    policy itself applies, RunningNorm's cache, NumpyActor's copy), the mean head ``mu`` and the tanh squash if
    any. :meth:`forward` is a feed-forward member's mean action, unclipped."""

    obs_mean: torch.Tensor
    obs_std: torch.Tensor

    def __init__(self, net: GaussianPolicy | RecurrentGaussianPolicy | ChunkGaussianPolicy) -> None:
        super().__init__()
        norm = net.norm
        self.normalise = isinstance(norm, RunningNorm)
        d = int(net.obs_dim)
        mean = norm._mean32.detach().cpu().clone() if isinstance(norm, RunningNorm) else torch.zeros(d)
        std = norm._std32.detach().cpu().clone() if isinstance(norm, RunningNorm) else torch.ones(d)
        self.register_buffer("obs_mean", mean.float())
        self.register_buffer("obs_std", std.float())
        self.clip = float(norm.clip) if isinstance(norm, RunningNorm) else 0.0
        self.mu = copy.deepcopy(net.mu).float().cpu()
        self.tanh_mean = bool(net.tanh_mean)

    def norm(self, rows: torch.Tensor) -> torch.Tensor:
        if not self.normalise:
            return rows
        return torch.clamp((rows - self.obs_mean) / self.obs_std, -self.clip, self.clip)

    def squash(self, mean: torch.Tensor) -> torch.Tensor:
        return torch.tanh(mean) if self.tanh_mean else mean

    def forward(self, rows: torch.Tensor) -> torch.Tensor:
        return self.squash(self.mu(self.norm(rows)))


class _RecurrentMember(_Member):
    """One recurrent ensemble member's mean action for one step, unclipped: its LSTM layers from the given per-layer
    (h, c) [B, H] between the normaliser and the linear mean head; returns the new (h, c)."""

    def __init__(self, net: RecurrentGaussianPolicy) -> None:
        super().__init__(net)
        self.rnn = copy.deepcopy(net.rnn).float().cpu()
        self.hidden = tuple(int(h) for h in net.hidden)

    def forward(  # type: ignore[override]
        self, rows: torch.Tensor, state: list[tuple[torch.Tensor, torch.Tensor]]
    ) -> tuple[torch.Tensor, list[tuple[torch.Tensor, torch.Tensor]]]:
        x = self.norm(rows).unsqueeze(1)  # [B, 1, O]: one step
        after = []
        for layer, (h, c) in zip(self.rnn, state):
            x, (h2, c2) = layer(x, (h.unsqueeze(0), c.unsqueeze(0)))
            after.append((h2[0], c2[0]))
        return self.squash(self.mu(x[:, 0])), after


class _Exported(nn.Module):
    """What every exported module shares: the action bounds as buffers, and :meth:`play`, the mean of the members'
    mean actions clipped to them (as :meth:`uidil.api.Policy.predict` plays an ensemble). Subclasses build their
    members, then call :meth:`freeze`."""

    action_low: torch.Tensor
    action_high: torch.Tensor

    def __init__(self, policy: Policy) -> None:
        super().__init__()
        self.register_buffer("action_low", torch.as_tensor(policy.action_low, dtype=torch.float32).clone())
        self.register_buffer("action_high", torch.as_tensor(policy.action_high, dtype=torch.float32).clone())

    def freeze(self) -> None:
        self.requires_grad_(False)
        self.eval()

    def play(self, acts: list[torch.Tensor]) -> torch.Tensor:
        act = torch.stack(acts, 0).mean(0)
        return torch.maximum(torch.minimum(act, self.action_high), self.action_low)


class RecurrentPolicyModule(_Exported):
    """A recurrent :class:`uidil.api.Policy` (bc-rnn) as one torch module: ``forward(obs [B, obs_dim], state [B, S])
    -> (action [B, act_dim], next_state [B, S])``. ``state`` is zeros at an episode's start; its column 0 counts the
    steps since the LSTM state last restarted (the model zeroes the LSTM state when it is 0, every ``seq_len``
    steps), then each member's (h, c) per layer."""

    def __init__(self, policy: Policy) -> None:
        super().__init__(policy)
        nets = recurrent_networks(policy)
        self.members = nn.ModuleList([_RecurrentMember(net) for net in nets]).eval()
        self.seq_len = int(nets[0].seq_len)
        self.hidden = tuple(int(h) for h in nets[0].hidden)
        self.state_size = state_size(policy)
        self.freeze()

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        count = state[:, :1]  # [B, 1]: steps since the LSTM state last restarted
        keep = (count != 0).to(state.dtype)  # 0 where it restarts now: the state is zeros there
        lstm = state[:, 1:] * keep
        acts, parts, i = [], [count + 1.0], 0
        for member in self.members:
            layers = []
            for h in self.hidden:
                layers.append((lstm[:, i : i + h], lstm[:, i + h : i + 2 * h]))
                i += 2 * h
            act, after = member(obs, layers)
            acts.append(act)
            for h_new, c_new in after:
                parts += [h_new, c_new]
        nxt = torch.cat(parts, 1)
        wrapped = nxt[:, :1] * (nxt[:, :1] < float(self.seq_len)).to(nxt.dtype)  # seq_len steps on: 0 again
        return self.play(acts), torch.cat([wrapped, nxt[:, 1:]], 1)


class _ChunkMember(_Member):
    """One chunking ensemble member's predictions for the next k steps [B, k, A], unclipped."""

    def __init__(self, net: ChunkGaussianPolicy) -> None:
        super().__init__(net)
        self.k, self.act_dim = int(net.chunk), int(net.act_dim)

    def forward(self, rows: torch.Tensor) -> torch.Tensor:
        return self.squash(self.mu(self.norm(rows)).reshape(-1, self.k, self.act_dim))


class ChunkPolicyModule(_Exported):
    """An action-chunking :class:`uidil.api.Policy` (bc-chunk) as one torch module, played by ACT's temporal
    ensembling as :class:`uidil.algorithms.sequence.ChunkActor` plays it: ``forward(obs [B, obs_dim], state [B, S])
    -> (action [B, act_dim], next_state [B, S])``. ``state`` is zeros at an episode's start; its column 0 is the
    episode's step (held at k - 1 once it gets there: the weights do not change after), then per member the
    weighted sums of the predictions made so far for the next k steps [k, A] and the sums of their weights [k]."""

    offsets: torch.Tensor

    def __init__(self, policy: Policy) -> None:
        super().__init__(policy)
        nets = chunk_networks(policy)
        self.members = nn.ModuleList([_ChunkMember(net) for net in nets]).eval()
        self.k, self.act_dim, self.decay = int(nets[0].chunk), int(nets[0].act_dim), float(nets[0].decay)
        self.state_size = state_size(policy)
        self.register_buffer("offsets", torch.arange(self.k, dtype=torch.float32))
        self.freeze()

    def forward(self, obs: torch.Tensor, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        k, a = self.k, self.act_dim
        step = state[:, :1]  # [B, 1]
        # the weight of this step's chunk in the ensemble of step t + d: exp(-m min(t, k - 1 - d)) (chunk_weights)
        w = torch.exp(-self.decay * torch.minimum(step, (k - 1) - self.offsets.unsqueeze(0)))  # [B, k]
        acts, parts, i = [], [torch.clamp(step + 1.0, max=float(k - 1))], 1
        for member in self.members:
            sums = state[:, i : i + k * a].reshape(-1, k, a) + w.unsqueeze(-1) * member(obs)
            weights = state[:, i + k * a : i + k * a + k] + w
            i += k * a + k
            acts.append(sums[:, 0] / weights[:, :1])
            # the next step's view: drop this step, open an empty slot for step t + k
            parts += [
                torch.cat([sums[:, 1:], torch.zeros_like(sums[:, :1])], 1).flatten(1),
                torch.cat([weights[:, 1:], torch.zeros_like(weights[:, :1])], 1),
            ]
        return self.play(acts), torch.cat(parts, 1)


def chunk_networks(policy: Policy) -> list[ChunkGaussianPolicy]:
    """The networks of a chunking policy (bc-chunk); anything else is refused."""
    nets = [net for net in policy.networks if isinstance(net, ChunkGaussianPolicy)]
    if not nets or len(nets) != len(policy.networks):
        raise UidError(f"a chunking policy's networks are chunking clones; this is a {policy.kind} policy")
    if len({(n.chunk, n.decay, n.act_dim) for n in nets}) != 1:
        raise UidError("the members of this chunking ensemble differ in their chunk or decay: not exportable")
    return nets


def recurrent_networks(policy: Policy) -> list[RecurrentGaussianPolicy]:
    """The networks of a recurrent policy (bc-rnn); anything else is refused."""
    nets = [net for net in policy.networks if isinstance(net, RecurrentGaussianPolicy)]
    if not nets or len(nets) != len(policy.networks):
        raise UidError(f"a recurrent policy's networks are LSTM clones; this is a {policy.kind} policy")
    if len({(n.hidden, n.seq_len) for n in nets}) != 1:
        raise UidError("the members of this recurrent ensemble differ in their layers or window: not exportable")
    return nets


def state_size(policy: Policy) -> int:
    """The width S of a sequence policy's exported ``state`` [B, S]: a step counter, then each member's (h, c) per
    layer (recurrent) or its pending weighted predictions and weights (chunking); 0 for a feed-forward policy."""
    if policy.kind == "chunk":
        chunks = chunk_networks(policy)
        k, a = chunks[0].chunk, chunks[0].act_dim
        return 1 + len(chunks) * (k * a + k)
    if policy.kind != "rnn":
        return 0
    nets = recurrent_networks(policy)
    return 1 + len(nets) * 2 * sum(nets[0].hidden)


class PolicyModule(_Exported):
    """A :class:`uidil.api.Policy` as one torch module, with no uidil code at run time.

    Without a history: ``forward(obs [B, obs_dim]) -> action [B, act_dim]``. With a history of K steps:
    ``forward(obs [B, obs_dim], history [B, K, obs_dim]) -> (action, next_history [B, K, obs_dim])``, the
    history newest first; start an episode with its first observation repeated K times (see the module's doc).
    """

    def __init__(self, policy: Policy) -> None:
        super().__init__(policy)
        self.members = nn.ModuleList([_Member(net) for net in feed_forward_networks(policy)]).eval()
        self.history = int(policy.history)
        self.freeze()

    def _act(self, rows: torch.Tensor) -> torch.Tensor:
        return self.play([m(rows) for m in self.members])

    def forward(
        self, obs: torch.Tensor, history: torch.Tensor | None = None
    ) -> torch.Tensor | tuple[torch.Tensor, torch.Tensor]:
        if self.history == 0:
            return self._act(obs)
        if history is None:
            raise ValueError(f"this policy needs its history [B, {self.history}, obs_dim]")
        stacked = torch.cat([obs.unsqueeze(1), history], 1)  # [B, K + 1, D], newest first
        return self._act(stacked.flatten(1)), stacked[:, : self.history]


def feed_forward_networks(policy: Policy) -> list[GaussianPolicy]:
    """The networks of a feed-forward policy (a sequence clone exports through :class:`RecurrentPolicyModule` or
    :class:`ChunkPolicyModule`)."""
    nets = [net for net in policy.networks if isinstance(net, GaussianPolicy)]
    if len(nets) != len(policy.networks):
        raise UidError(f"a feed-forward policy's networks are MLP clones; this is a {policy.kind} policy")
    return nets


def policy_module(policy: Policy) -> nn.Module:
    """The exported module of ``policy``: :class:`RecurrentPolicyModule` (bc-rnn), :class:`ChunkPolicyModule`
    (bc-chunk) or :class:`PolicyModule`."""
    if policy.kind in ("rnn", "chunk"):
        if policy.history:
            raise UidError(f"a {policy.kind} policy with an observation history is not exportable")
        return RecurrentPolicyModule(policy) if policy.kind == "rnn" else ChunkPolicyModule(policy)
    feed_forward_networks(policy)
    return PolicyModule(policy)


def policy_metadata(policy: Policy) -> dict[str, str]:
    """What an exported file records about its policy (ONNX ``metadata_props``; all values are strings)."""
    meta = {
        "producer": "uidil",
        "uidil_version": __version__,
        "task": str(policy.task),
        "obs_dim": str(policy.obs_dim),
        "act_dim": str(policy.act_dim),
        "history": str(policy.history),
        "ensemble": str(len(policy.networks)),
        "action_low": json.dumps([float(x) for x in policy.action_low]),
        "action_high": json.dumps([float(x) for x in policy.action_high]),
        "inputs": "obs [B, obs_dim]" + (", history [B, history, obs_dim] (newest first)" if policy.history else ""),
        "outputs": "action [B, act_dim]" + (", next_history [B, history, obs_dim]" if policy.history else ""),
    }
    if policy.history:
        meta["episode_start"] = "history = the episode's first observation repeated `history` times"
    if policy.kind in ("rnn", "chunk"):
        meta.update(
            {
                "policy": policy.kind,
                "state_size": str(state_size(policy)),
                "inputs": "obs [B, obs_dim], state [B, state_size]",
                "outputs": "action [B, act_dim], next_state [B, state_size]",
                "episode_start": "state = zeros; feed next_state back at the next step",
            }
        )
        if policy.kind == "rnn":
            meta["seq_len"] = str(recurrent_networks(policy)[0].seq_len)
        else:
            meta["chunk"], meta["chunk_decay"] = (
                str(chunk_networks(policy)[0].chunk),
                str(chunk_networks(policy)[0].decay),
            )
    if policy.env_kwargs:
        meta["env_kwargs"] = json.dumps(policy.env_kwargs, sort_keys=True, default=str)
    return meta


def _example(policy: Policy, batch: int = 2) -> tuple[torch.Tensor, ...]:
    obs = torch.zeros(batch, policy.obs_dim)
    if policy.kind in ("rnn", "chunk"):
        return obs, torch.zeros(batch, state_size(policy))
    if policy.history:
        return obs, torch.zeros(batch, policy.history, policy.obs_dim)
    return (obs,)


def _names(policy: Policy) -> tuple[list[str], list[str]]:
    if policy.kind in ("rnn", "chunk"):
        return ["obs", "state"], ["action", "next_state"]
    if policy.history:
        return ["obs", "history"], ["action", "next_history"]
    return ["obs"], ["action"]


def _write_onnx(module: nn.Module, policy: Policy, tmp: Path) -> None:
    try:
        import onnx
    except ImportError:
        raise UidError("exporting to ONNX needs the onnx package: pip install 'uidil[export]'") from None
    inputs, outputs = _names(policy)
    with warnings.catch_warnings():  # the classic (TorchScript-based) exporter warns that it is deprecated
        warnings.simplefilter("ignore")
        torch.onnx.export(
            module,
            _example(policy),
            str(tmp),
            dynamo=False,  # the dynamo exporter needs onnxscript; this small graph needs nothing it adds
            input_names=inputs,
            output_names=outputs,
            dynamic_axes={name: {0: "batch"} for name in inputs + outputs},
            opset_version=OPSET,
            do_constant_folding=True,
        )
    model = onnx.load(str(tmp))
    model.doc_string = f"uidil policy for {policy.task}: action = clip(mean over the ensemble of its mean action)" + (
        "; state: zeros at an episode's start, then next_state" if policy.kind in ("rnn", "chunk") else ""
    )
    del model.metadata_props[:]
    for key, value in policy_metadata(policy).items():
        model.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(model)
    onnx.save(model, str(tmp))


def _write_torchscript(module: nn.Module, policy: Policy, tmp: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traced = torch.jit.trace(module, _example(policy), check_trace=True)
        torch.jit.save(traced, str(tmp), _extra_files={TORCHSCRIPT_METADATA: json.dumps(policy_metadata(policy))})


def export_policy(
    policy_or_path: Policy | str | Path,
    path: str | Path,
    format: str = "onnx",
    *,
    checkpoint: str = "latest",
    overwrite: bool = True,
) -> Path:
    """Write ``policy_or_path`` (a :class:`uidil.api.Policy`, a run folder or a policy file; ``checkpoint`` picks a
    run folder's ``latest`` or ``best``) to ``path`` as ``format`` (``onnx`` or ``torchscript``); returns ``path``.

    The model's input ``obs`` is float32 [B, obs_dim] (any B) and its output ``action`` float32 [B, act_dim]: the
    deterministic action of :meth:`Policy.predict`, clipped to the action bounds. A policy with a history of K steps
    also takes ``history`` [B, K, obs_dim] (the K previous observations, newest first) and returns ``next_history``
    (feed it at the next step); at an episode's first observation ``o0`` the history is ``o0`` repeated K times, as
    :class:`uidil.history.ObservationHistory` fills it. An ONNX file records task, sizes, history and uidil's
    version in its ``metadata_props``, a TorchScript file in its extra file ``uidil.json``. ``overwrite=False``
    refuses an existing ``path``. A recurrent clone (bc-rnn) also takes ``state`` [B, S] (zeros at an episode's
    start) and returns ``next_state`` (:class:`RecurrentPolicyModule`; S is ``state_size`` in the metadata), and so
    does a chunking clone (bc-chunk, :class:`ChunkPolicyModule`: its pending predictions are the state).
    """
    from uidil.api import Policy, load_policy

    if format not in FORMATS:
        raise unknown_name("format", str(format), FORMATS)
    if isinstance(policy_or_path, Policy):
        policy = policy_or_path
    elif isinstance(policy_or_path, (str, Path)):
        policy = load_policy(policy_or_path, checkpoint=checkpoint)
    else:
        raise UidError(
            f"export_policy takes a uidil.Policy, a run folder or a policy file, got {type(policy_or_path).__name__}"
        )
    if not isinstance(path, (str, Path)) or not str(path):
        raise UidError(f"export_policy needs a file path to write, got {path!r}")
    out = Path(path).expanduser()
    if out.is_dir():
        raise UidError(f"{out} is a folder: give the file to write, e.g. {out / ('policy.' + _suffix(format))}")
    if out.exists() and not overwrite:
        raise UidError(f"{out} exists: pass --overwrite (overwrite=True) to replace it")
    module = policy_module(policy)  # before anything is written
    with atomic_path(out) as tmp:
        (_write_onnx if format == "onnx" else _write_torchscript)(module, policy, tmp)
    return out


def _suffix(format: str) -> str:
    return "onnx" if format == "onnx" else "pt"


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The metadata an exported file records (:func:`policy_metadata`), from an ONNX or a TorchScript file."""
    p = Path(path)
    if not zipfile.is_zipfile(p):  # a TorchScript file is a zip archive, an ONNX file a protobuf message
        import onnx

        model = onnx.load(str(p), load_external_data=False)
        return {prop.key: prop.value for prop in model.metadata_props}
    extra = {TORCHSCRIPT_METADATA: ""}
    torch.jit.load(str(p), _extra_files=extra)
    return json.loads(extra[TORCHSCRIPT_METADATA])
