#!/usr/bin/env bash
# Issue 40: the curation table (`uid demos score`) on the UID authors' D1/D2 files, VILD's ten-demonstrator sets and
# the ten RoboTurk Nut Assembly human demonstrations: for each file and scorer, Spearman's correlation of the
# episode scores with the hidden episode returns, beside the episode-length baseline's (both directions), and what
# keeping the best-scoring half of the episodes would keep. From the repository root, with ../shared beside it:
#   bash results/curation/run.sh          # about 30 min on this 2-core machine (three scorers x 11 files)
#   python results/curation/table.py      # -> results/curation/README.md
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
shared=$(cd "$here/../../../shared/data" && pwd)
work=${WORK:-$here/../../sweeps/curation}   # imported and scored files (not committed); the tables are kept
mkdir -p "$work" "$here/tables"
imp() {  # name task files... (one source per file)
  local name=$1 task=$2; shift 2
  [ -f "$work/$name.h5" ] || uid demos import "$@" --format uid-h5 --task "$task" --out "$work/$name.h5" ${REALIGN:-} > /dev/null   # REALIGN: an extra import flag
}
u=$shared/uid-official
imp hc-d1 HalfCheetah-v5 "$u"/TRAJ_h5_D1/HalfCheetah-v2/*.h5
imp hc-d2 HalfCheetah-v5 "$u"/TRAJ_h5_D2/HalfCheetah-v2/*.h5
REALIGN=--realign imp hc-d2-realigned HalfCheetah-v5 "$u"/TRAJ_h5_D2/HalfCheetah-v2/*.h5
imp w2d-d1 Walker2d-v5 "$u"/TRAJ_h5_D1/Walker2d-v2/*.h5
imp w2d-d2 Walker2d-v5 "$u"/TRAJ_h5_D2/Walker2d-v2/*.h5
REALIGN=--realign imp w2d-d2-realigned Walker2d-v5 "$u"/TRAJ_h5_D2/Walker2d-v2/*.h5
for fam in HalfCheetah Walker2d; do
  t=$([ $fam = HalfCheetah ] && echo hc || echo w2d)
  imp $t-vild-normal $fam-v5 "$shared"/vild/$fam-v2/*_normal*.h5
  imp $t-vild-sdntn $fam-v5 "$shared"/vild/$fam-v2/*_SDNTN*.h5
done
REALIGN=--skip-replay-check imp nut-human robosuite/NutAssemblyRound "$shared"/roboturk-nutassembly-round/*.h5
for f in hc-d1 hc-d2 hc-d2-realigned w2d-d1 w2d-d2 w2d-d2-realigned hc-vild-normal hc-vild-sdntn w2d-vild-normal \
         w2d-vild-sdntn nut-human; do
  for by in bc-likelihood bc-disagreement loo-consistency; do
    table=$here/tables/$f.$by.csv
    [ -f "$table" ] && continue
    echo "=== $f $by ($(date -u +%H:%M))"
    uid demos score "$work/$f.h5" --by $by --seed 0 --out "$work/$f.$by.h5" --table "$table" --overwrite | tail -4
  done
done
