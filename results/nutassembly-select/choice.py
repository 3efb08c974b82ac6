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

from uidil.analysis import selection_candidates

HERE = Path(__file__).resolve().parent


def main(patterns: list[str]) -> int:
    patterns = patterns or ["sweeps/nutassembly-select/*/*/bc-select/seed*"]
    lines = [
        "| seed | chosen candidate | its selection return | random (mean of candidates) | best candidate (oracle) "
        "| Spearman(criterion, return) |",
        "|---|---|---|---|---|---|",
    ]
    got = []
    for folder in sorted({p for pat in patterns for p in glob.glob(pat)}):
        c = selection_candidates(folder)
        if c is None:
            continue
        names, k = c.names, c.chosen
        crit, ret = np.array(c.criterion), np.array(c.returns)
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
