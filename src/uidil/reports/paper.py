"""The UID paper's published numbers as data (Wang, Du & Xu, AAAI 2023; ``-v2`` MuJoCo tasks,
5 seeds, mean of the last 100 evaluations): Table 2 (mean, std) and Table 3 (p-values of
Student's t-test, UID-GAIL vs GAIL). Keys use uidil's method names and a task *family*
("HalfCheetah"): a run's task ``HalfCheetah-v5`` maps to family ``HalfCheetah``."""

from __future__ import annotations

import re

FAMILIES = ("Ant", "HalfCheetah", "Walker2d")

_TABLE2_ROWS: dict[str, tuple[tuple[float, float], ...]] = {
    # method: D1 Ant, D1 HalfCheetah, D1 Walker2d, D2 Ant, D2 HalfCheetah, D2 Walker2d
    "wail": ((1348, 120), (2282, 58), (2180, 46), (2039, 48), (3124, 334), (2656, 170)),
    "uid-wail": ((1709, 118), (2569, 157), (2359, 43), (2490, 59), (3582, 340), (3364, 104)),
    "gail": ((1179, 158), (2159, 139), (1873, 115), (1797, 137), (2758, 205), (2786, 262)),
    "uid-gail": ((1674, 142), (3276, 114), (2482, 65), (2426, 110), (3983, 179), (3343, 180)),
    "2iwil": ((1591, 71), (2704, 129), (2204, 66), (2317, 123), (2656, 261), (2749, 258)),
    "ic-gail": ((1974, 41), (2779, 92), (2002, 54), (1883, 90), (3087, 226), (2429, 166)),
    "t-rex": ((-556, 83), (2223, 255), (1866, 296), (-22, 2), (1399, 499), (1622, 165)),
    "d-rex": ((-1751, 194), (470, 86), (529, 91), (-27, 20), (2588, 75), (1433, 104)),
    "pu-gail": ((310, 86), (1136, 332), (1469, 379), (1734, 140), (2413, 505), (2652, 112)),
}
_CELLS = [(demos, fam) for demos in ("D1", "D2") for fam in FAMILIES]

#: (family, demos, method) -> (mean, std) of the paper's Table 2.
TABLE2: dict[tuple[str, str, str], tuple[float, float]] = {
    (fam, demos, method): (float(m), float(s))
    for method, row in _TABLE2_ROWS.items()
    for (demos, fam), (m, s) in zip(_CELLS, row)
}

#: (family, demos, uid method, backbone) -> p-value of the paper's Table 3 (only UID-GAIL vs GAIL).
TABLE3: dict[tuple[str, str, str, str], float] = {
    (fam, demos, "uid-gail", "gail"): p
    for (demos, fam), p in zip(_CELLS, (0.0702, 0.0005, 0.0032, 0.0126, 0.0038, 0.1556))
}

PAPER_MEASURE = "paper (-v2 tasks, 5 seeds, mean of the last 100 evaluations)"


def task_family(task: str) -> str:
    """``HalfCheetah-v5`` -> ``HalfCheetah`` (a namespace such as ``uidil/`` is dropped too)."""
    return re.sub(r"-v\d+$", "", task.rsplit("/", 1)[-1])


def paper_result(task: str, demos: str, method: str) -> tuple[float, float] | None:
    """The paper's (mean, std) for a run's task, demonstration set ("D1"/"D2") and method, if published."""
    return TABLE2.get((task_family(task), demos, method))


def paper_pvalue(task: str, demos: str, method: str, backbone: str) -> float | None:
    """The paper's Table 3 p-value of ``method`` vs ``backbone`` in that cell, if published."""
    return TABLE3.get((task_family(task), demos, method, backbone))
