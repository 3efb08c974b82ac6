"""Demonstration sets shipped inside the package (``uidil/datasets/*.h5``), found by name: the command
line, spec files and the Python API accept ``halfcheetah-v5-d2`` wherever they take a demonstration file."""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path


def shipped_dataset(name: str) -> Path | None:
    """A demonstration file shipped inside the package (``uidil/datasets/``), or None."""
    path = Path(str(resources.files("uidil") / "datasets" / name))
    return path if path.is_file() else None


def shipped_names() -> list[str]:
    """The names of the shipped sets (file names without ``.h5``)."""
    folder = Path(str(resources.files("uidil") / "datasets"))
    return sorted(p.stem for p in folder.glob("*.h5"))


def resolve(path: str | os.PathLike[str]) -> Path:
    """``path`` itself when it exists or is not a bare name; else the shipped set of that name, when one
    is (``halfcheetah-v5-d2`` -> ``.../uidil/datasets/halfcheetah-v5-d2.h5``)."""
    p = Path(path)
    if p.exists() or p.suffix or len(p.parts) != 1:
        return p
    return shipped_dataset(f"{p.name}.h5") or p
