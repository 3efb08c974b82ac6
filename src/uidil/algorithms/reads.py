"""Which :class:`~uidil.config.TrainConfig` fields a method reads: its family's readers (each field
declares one, :data:`uidil.config.READERS`; :data:`uidil.algorithms.method_types.FAMILY_READERS`) plus the
method's own ``reads`` on its registry row (:mod:`uidil.algorithms.methods`). Setting a field the method
does not read is an error naming the methods that do (:func:`check_reads`), and ``summary.json`` records
exactly what was read (:func:`settings_read`). Kept out of :mod:`uidil.config`, which stays a leaf."""

from __future__ import annotations

import dataclasses
from typing import Any

from uidil.algorithms.methods import METHODS, get_method
from uidil.config import FIELDS, GROUPS, TrainConfig
from uidil.errors import UidError


def fields_read(method: str, learner: str = "trpo") -> frozenset[str]:
    """The :class:`TrainConfig` fields a run of ``method`` (with generator ``learner``) reads
    (:meth:`uidil.algorithms.method_types.Method.fields_read`)."""
    return get_method(method).fields_read(learner)


def readers_of(name: str) -> list[str]:
    """The methods that read field ``name`` (with any learner)."""
    return readers_by_field()[name]


def readers_by_field() -> dict[str, list[str]]:
    """Each field -> the methods that read it (with any learner), sorted (:func:`readers_of` of every field)."""
    read = {m: fields_read(m, "trpo") | fields_read(m, "ppo") for m in METHODS}
    return {name: sorted(m for m in METHODS if name in read[m]) for name in FIELDS}


def settings_by_group(method: str, learner: str = "trpo") -> dict[str, list[str]]:
    """The fields a run of ``method`` reads, by the group each declares (:data:`uidil.config.GROUPS`, in its
    order, each group's fields in declaration order; groups it reads nothing of left out): a method's settings
    as its page and ``uid methods NAME`` list them."""
    read = fields_read(method, learner)
    return {
        group: names
        for group in GROUPS
        if (names := [n for n, f in FIELDS.items() if n in read and f.metadata["group"] == group])
    }


def settings_read(cfg: TrainConfig) -> dict[str, Any]:
    """The fields ``cfg``'s method reads, with their values (``summary.json``'s ``settings``)."""
    names = fields_read(cfg.method, cfg.learner)
    return {k: v for k, v in dataclasses.asdict(cfg).items() if k in names}


def check_reads(cfg: TrainConfig, explicit: set[str], where: str = "on the command line") -> None:
    """Refuse a field set explicitly that ``cfg``'s method does not read, naming the methods that do."""
    read = fields_read(cfg.method, cfg.learner)
    for name in sorted(explicit):
        if name in FIELDS and name not in read:
            users = readers_of(name)
            flag = "--" + name.replace("_", "-")
            other = {"trpo": "ppo", "ppo": "trpo"}.get(cfg.learner, "trpo")
            if name in fields_read(cfg.method, other):
                hint = f"it is read by the {other} learner, and this run uses --learner {cfg.learner}"
            else:
                hint = f"it is read by {', '.join(users)}" if users else "no method reads it"
            raise UidError(f"{flag} was set {where} but method {cfg.method!r} does not read it; {hint}")
