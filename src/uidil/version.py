"""uidil's version and the version of what its run folders record (a leaf: imports nothing)."""

__version__ = "0.1.0"
#: the layout of ``config.json`` / ``summary.json``: 1 is the first recorded (folders without ``schema`` are
#: older: their method-dependent defaults may be null, read by ``TrainConfig.from_dict``); a reader that
#: meets a newer schema than it knows says so
RECORD_SCHEMA = 1
#: the keys a run's records carry beside their fields
RECORD_KEYS = ("uidil_version", "schema")


def record_stamp() -> dict[str, object]:
    """The keys every ``config.json`` and ``summary.json`` carries: ``uidil_version`` and ``schema``."""
    return {"uidil_version": __version__, "schema": RECORD_SCHEMA}
