"""uidil: imitation learning from imperfect, unlabeled demonstrations (UID, AAAI 2023).

The Python API (the README's "Python" section):

- :class:`Demonstrations` (``Demonstrations.from_arrays(...)``), :func:`load_demonstrations`;
- :class:`TrainConfig`, every setting of a run (the ``uid train`` options);
- :func:`train`: one run into a run folder; returns its summary with ``run_dir``;
- :func:`load_policy`: a :class:`Policy` from a run folder or a policy file, with
  ``predict(obs, deterministic=True)`` and ``save(path)``;
- :func:`export_policy`: a policy (or a run folder) as an ONNX or TorchScript file that runs without uidil.
"""

from __future__ import annotations

from typing import Any

from uidil.version import __version__

__all__ = [
    "Demonstrations",
    "Policy",
    "TrainConfig",
    "UidError",
    "__version__",
    "export_policy",
    "load_demonstrations",
    "load_policy",
    "train",
]

_WHERE = {
    "Demonstrations": "uidil.data.demos",
    "TrainConfig": "uidil.config",
    "UidError": "uidil.errors",
    "Policy": "uidil.api",
    "export_policy": "uidil.export",
    "load_demonstrations": "uidil.api",
    "load_policy": "uidil.api",
    "train": "uidil.api",
}


def __getattr__(name: str) -> Any:  # lazy: `import uidil` stays cheap for the command line
    if name in _WHERE:
        import importlib

        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'uidil' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
