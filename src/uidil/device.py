"""Which device the networks update on (``--device``): the policy, value function and discriminator
of online methods. Environments, rollouts and evaluation stay on the CPU (small MLPs stepped 20
environments at a time gain nothing from a GPU), so a run's numbers differ between devices only by
floating-point rounding; checkpoints load on any device."""

from __future__ import annotations

import torch

from uidil.errors import UidError

DEVICES = ("cpu", "cuda", "auto")


def resolve_device(name: str) -> torch.device:
    """``cpu``; ``cuda`` or ``cuda:N`` (refused when this machine has no such CUDA device); ``auto``:
    the first CUDA device when there is one, else the CPU."""
    text = str(name).strip().lower()
    if text == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if text == "cpu":
        return torch.device("cpu")
    kind, _, index = text.partition(":")
    if kind != "cuda" or (index and not index.isdigit()):
        raise UidError(f"unknown device {name!r}: use cpu, cuda, cuda:N or auto")
    if not torch.cuda.is_available():
        raise UidError(
            f"--device {name}: this machine has no CUDA device that torch can use "
            f"(torch {torch.__version__}, torch.cuda.is_available() is False); use --device cpu, "
            f"or --device auto to take a GPU only where there is one"
        )
    if index and int(index) >= torch.cuda.device_count():
        raise UidError(f"--device {name}: there are only {torch.cuda.device_count()} CUDA devices (cuda:0 ...)")
    return torch.device(text)
