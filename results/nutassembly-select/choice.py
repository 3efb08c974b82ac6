"""bc-select's choice among its action-chunking candidates on Nut Assembly (issue 38 item 3), per run: the candidate
it chose and its selection-rollout return (5 episodes per candidate from the same operators' first states; the
choice never read them), the mean over its candidates (a random pick), the best one (an oracle that reads the
hidden return) and Spearman's correlation of the selection criterion (lower is chosen) with the return (a criterion
that ranks like the return correlates negatively). Writes choice.md beside this file.

    python results/nutassembly-select/choice.py [RUN_FOLDER_GLOB ...]
    (default: sweeps/nutassembly-select/*/*/bc-select/seed*)
"""

from __future__ import annotations

import glob
import sys
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from uidil.analysis import read_metrics

HERE = Path(__file__).resolve().parent


def candidates(folder: str) -> tuple[list[str], np.ndarray, np.ndarray, int] | None:
    """(names, criterion, selection-rollout return, chosen index) of one finished bc-select run, else None."""
    rows = read_metrics(folder)
    if not rows or "select/chosen" not in rows[-1]:
        return None
    last = rows[-1]
    names = [
        k[len("select/") : -len("/criterion")]
        for k in last
        if k.startswith("select/") and k.endswith("/criterion") and k != "select/criterion"
    ]
    crit = np.array([float(last[f"select/{n}/criterion"]) for n in names])
    ret = np.array([float(last[f"select/{n}/return"]) for n in names])
    return names, crit, ret, int(last["select/chosen"])


def main(patterns: list[str]) -> int:
    patterns = patterns or ["sweeps/nutassembly-select/*/*/bc-select/seed*"]
    lines = [
        "| seed | chosen candidate | its selection return | random (mean of candidates) | best candidate (oracle) "
        "| Spearman(criterion, return) |",
        "|---|---|---|---|---|---|",
    ]
    got = []
    for folder in sorted({p for pat in patterns for p in glob.glob(pat)}):
        c = candidates(folder)
        if c is None:
            continue
        names, crit, ret, k = c
        rho = float(spearmanr(crit, ret).statistic)
        best = int(np.argmax(ret))
        got.append((ret[k], ret.mean(), ret[best], rho))
        seed = Path(folder).name.removeprefix("seed")
        lines.append(
            f"| {seed} | {names[k]} | {ret[k]:.1f} | {ret.mean():.1f} | {names[best]}: {ret[best]:.1f} | {rho:+.2f} |"
        )
    if got:
        a = np.array(got)
        lines.append(
            f"| mean | | {a[:, 0].mean():.1f} | {a[:, 1].mean():.1f} | {a[:, 2].mean():.1f} | {a[:, 3].mean():+.2f} |"
        )
    (HERE / "choice.md").write_text(
        "# bc-select's choice among its chunking candidates (selection rollouts, 5 episodes each: indicative)\n\n"
        "`python results/nutassembly-select/choice.py`. The criterion is bc-select's (lower is chosen); a criterion "
        "that ranks the candidates like their return has a negative Spearman correlation with it.\n\n"
        + "\n".join(lines)
        + "\n"
    )
    print(f"wrote {HERE / 'choice.md'}: {len(got)} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
