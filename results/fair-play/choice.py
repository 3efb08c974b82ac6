"""What bc-select's choice is worth, per run: its selection rollouts' mean return (5 episodes per candidate, the
same start states for every candidate; the choice never read them) of the candidate it chose, of a random candidate
(the mean over its 12), of the best one (an oracle that reads the hidden return) and of the mean ensemble of all
nine candidate clones (logged from commit 188c1fd on). Writes choice.csv beside this file.

    python results/fair-play/choice.py [RUN_FOLDER_GLOB ...]
    (default: every bc-select run of sweeps/fair-play and of the kept archive, results/fair-play/runs.tar.xz)
"""

from __future__ import annotations

import csv
import glob
import sys
from pathlib import Path

from uidil.analysis import open_runs, selection_candidates

HERE = Path(__file__).resolve().parent
FIELDS = ["task", "demos", "seed", "chosen", "random", "oracle", "all_ensemble", "candidates", "run"]


def choice_row(folder: str) -> dict[str, object] | None:
    """The row of one bc-select run folder (``.../TASK/DEMOS/bc-select/seedN``), None when it has not finished."""
    got = selection_candidates(folder)
    if got is None:
        return None
    ret = got.returns
    parts = Path(folder).parts
    return {
        "task": parts[-4],
        "demos": parts[-3],
        "seed": parts[-1].removeprefix("seed"),
        "chosen": ret[got.chosen],
        "random": sum(ret) / len(ret),
        "oracle": max(ret),
        "all_ensemble": "" if got.all_ensemble is None else got.all_ensemble,
        "candidates": len(ret),
        "run": folder,
    }


def main(patterns: list[str]) -> int:
    if not patterns:  # this session's sweep folder first, then the kept archive of the earlier ones
        patterns = [
            f"{root}/*/*/{group}/seed*"
            for root in ("sweeps/fair-play", open_runs(HERE / "runs"))
            for group in ("bc-select", "bc-select-*")
        ]
    kept = str(open_runs(HERE / "runs"))
    out, seen = [], set()
    for d in sorted({p for pat in patterns for p in glob.glob(str(pat))}, key=lambda p: not p.startswith("sweeps")):
        ident = Path(d).parts[-4:]
        if ident not in seen and (r := choice_row(d)):
            seen.add(ident)
            if d.startswith(kept):  # where the archive keeps it, not the cache folder it was unpacked into
                r["run"] = "results/fair-play/runs" + d[len(kept) :]
            out.append(r)
    out.sort(key=lambda r: (r["task"], r["demos"], int(str(r["seed"]))))
    with open(HERE / "choice.csv", "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows(out)
    print(f"wrote {HERE / 'choice.csv'}: {len(out)} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
