"""Discriminator objectives, penalties, reward maps and the f-divergence table."""

from uidil.objectives.fdiv import DIVERGENCES, FDivergence, get_divergence
from uidil.objectives.losses import (
    CORRECTIONS,
    ExtraBatch,
    ExtraInputs,
    fgan_loss,
    gail_loss,
    gradient_penalty,
    on_logits,
    uid_loss,
    with_gradient_penalty,
)

__all__ = [
    "CORRECTIONS",
    "DIVERGENCES",
    "ExtraBatch",
    "ExtraInputs",
    "FDivergence",
    "fgan_loss",
    "gail_loss",
    "get_divergence",
    "gradient_penalty",
    "on_logits",
    "uid_loss",
    "with_gradient_penalty",
]
