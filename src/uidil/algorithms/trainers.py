"""The learners of a run by name (:class:`uidil.algorithms.protocol.Learner`): a method's row names its own
(:attr:`uidil.algorithms.method_types.Method.trainer`), and :func:`uidil.algorithms.run.train_run` drives whichever
it names through the one protocol. A new kind of training is one class and one row here."""

from __future__ import annotations

from uidil.algorithms.method_types import TRAINER_NAMES, Method
from uidil.algorithms.offline import OfflineLearner
from uidil.algorithms.online import OnlineLearner
from uidil.algorithms.protocol import Learner

#: trainer name -> its learner
TRAINERS: dict[str, type[Learner]] = {"online": OnlineLearner, "offline": OfflineLearner}
assert tuple(TRAINERS) == TRAINER_NAMES


def learner_of(method: Method) -> type[Learner]:
    """The learner class that trains ``method``'s runs."""
    return TRAINERS[method.trainer]
