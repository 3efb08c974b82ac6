#!/usr/bin/env bash
# The fair-play report (issue 36): the runs of sweeps/fair-play and of the kept archive (experiments/fair-play.toml, run from a worktree of
# the frozen commit, FROZEN.md) -> summary.csv and the usual tables; Table 2's cells' rows that results/label-free
# already holds at the same settings (BC as the paper, bc-select, GAIL at both penalties, UID-GAIL; and the
# HalfCheetah D2 cell as stored) -> reused.csv; bc-select's choice -> choice.csv; then compare.md. From the root.
set -euo pipefail
cd "$(dirname "$0")/../.."
here=results/fair-play
# the runs of this session's sweep folder and those of every earlier session (the kept archive): a sweep folder holds
# only the runs its phases reused or trained, so reporting it alone would drop the others from the tables; a run in
# both is counted once (the same experiment and seed)
roots=(sweeps/fair-play*/)   # sweeps/fair-play and any second process's (run.sh's OUT)
[ -f "$here/runs.tar.xz" ] && roots+=("$here/runs")
uid report "${roots[@]}" --out "$here" --keep-runs --title "bc-select against baselines at equal care (issue 36)" \
  > /dev/null
python - "$here/reused.csv" <<'PY'
import csv, sys
keep_groups = {"bc", "bc-select", "gail (grad_penalty=0)", "gail (grad_penalty=10)", "uid-gail"}  # fair-play's own rows come first and win
rows = [r for r in csv.DictReader(open("results/label-free/summary.csv"))
        if r["demos"] in ("D1", "D2-realigned", "D2") and r["group"] in keep_groups]
with open(sys.argv[1], "w", newline="") as f:
    w = csv.DictWriter(f, list(rows[0]))
    w.writeheader()
    w.writerows(rows)
print(f"wrote {sys.argv[1]}: {len(rows)} rows of results/label-free/summary.csv")
PY
python "$here/choice.py"
python "$here/compare.py" > "$here/compare.md"
echo "wrote $here/compare.md"
