#!/usr/bin/env bash
# How well each scorer ranks the UID authors' demonstrators without labels: `uid demos score` on the D1 and D2
# sets (D2 with its optimal file re-paired), over the rows the authors' loader trains on (first 1,000 of each
# source). Writes results/label-free/scores.md. From the repository root, with ../shared/data.
#   SCORERS="bc-likelihood" bash results/label-free/scores.sh     # the default scorer only (a few minutes)
set -euo pipefail
cd "$(dirname "$0")/../.."
tmp=$(mktemp -d)
out=results/label-free/scores.md
{
  echo "# Scores without labels on the UID authors' files"
  echo
  echo "\`bash results/label-free/scores.sh\`: \`uid demos score SET --by SCORER --mixing authors --seed 0\` (3,000"
  echo "gradient steps per BC clone), on the rows the authors' loader trains on. The mean score of each hidden"
  echo "source, and Spearman's correlation of episode scores with the hidden episode returns (an episode cut by"
  echo "the loader, such as the 1-step rest of a re-paired 999-step episode, counts as an episode)."
  echo
} > "$out"
for task in HalfCheetah Walker2d; do
  for set in D1 D2; do
    extra=(); [ "$set" = D2 ] && extra=(--realign)
    uid demos import ../shared/data/uid-official/TRAJ_h5_$set/$task-v2/*.h5 --format uid-h5 --task $task-v5 \
      --out "$tmp/$task-$set.h5" "${extra[@]}" > /dev/null
    for by in ${SCORERS:-bc-likelihood bc-disagreement loo-consistency}; do
      echo "## $task-v5 $set$([ "$set" = D2 ] && echo ' (re-paired)'), $by" >> "$out"
      echo >> "$out"
      echo '```' >> "$out"
      COLUMNS=120 uid demos score "$tmp/$task-$set.h5" --by $by --mixing authors --out "$tmp/s.h5" --overwrite \
        | grep -v "^wrote" >> "$out"
      echo '```' >> "$out"
      echo >> "$out"
    done
  done
done
rm -rf "$tmp"
echo "wrote $out"
