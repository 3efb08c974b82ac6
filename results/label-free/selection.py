"""What bc-select's criterion did in each run: the candidates' occupancy distance (the choice's only input) and,
for analysis only, their selection rollouts' mean return, the Spearman correlation between the two, the chosen
candidate and the best one by return.

    python results/label-free/selection.py [RUN_FOLDER_GLOB ...]   (default: every bc-select run under sweeps/ and results/)
"""

from __future__ import annotations

import glob
import sys

from scipy.stats import spearmanr

from uidil.analysis import read_metrics


def main(patterns: list[str]) -> int:
    patterns = patterns or ["sweeps/*/*/*/bc-select/seed*", "results/*/runs/*/*/bc-select/seed*"]
    seen: set[tuple[str, ...]] = set()
    print("| run | chosen | its return | best by return | Spearman (criterion, return) |")
    print("|---|---|---|---|---|")
    for d in sorted({p for pat in patterns for p in glob.glob(pat)}):
        rows = read_metrics(d)
        if not rows or "select/chosen" not in rows[-1]:
            continue
        key = tuple(d.split("/")[-4:])
        if key in seen:  # the same run kept in a report and in its sweep
            continue
        seen.add(key)
        last = rows[-1]
        names = [
            k[len("select/") : -len("/criterion")]
            for k in last
            if k.startswith("select/") and k.endswith("/criterion") and k != "select/criterion"
        ]
        crit = [last[f"select/{n}/criterion"] for n in names]
        ret = [last[f"select/{n}/return"] for n in names]
        chosen = names[int(last["select/chosen"])]
        best = max(range(len(ret)), key=ret.__getitem__)
        rho = spearmanr(crit, ret)[0]
        print(
            f"| {'/'.join(key)} | {chosen} | {ret[int(last['select/chosen'])]:.0f} | {names[best]} {ret[best]:.0f} "
            f"| {rho:.2f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
