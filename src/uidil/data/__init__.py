"""Demonstration sets: the container, file formats, importers and training-set builders."""

from uidil.data.demos import UNLABELED, Demonstrations
from uidil.data.formats import SCHEMA, SCHEMA_VERSION, load, save
from uidil.data.mixing import MIXINGS, authors_mix, build_training_set, episodes_mix
from uidil.data.uid_h5 import import_uid_h5

__all__ = [
    "MIXINGS",
    "SCHEMA",
    "SCHEMA_VERSION",
    "UNLABELED",
    "Demonstrations",
    "authors_mix",
    "build_training_set",
    "episodes_mix",
    "import_uid_h5",
    "load",
    "save",
]
