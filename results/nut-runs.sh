# Shared by results/nutassembly-bc/run.sh and results/nutassembly-levers/run.sh (sourced, from the repository root):
# the ten RoboTurk files imported once into $root/nut.h5, and a list of uid train commands run JOBS at a time.
files=../shared/data/roboturk-nutassembly-round

nut_setup() {  # nut_setup ROOT
  mkdir -p "$1"
  [ -f "$1/nut.h5" ] || uid demos import "$files"/*.h5 --format uid-h5 --task robosuite/NutAssemblyRound --out "$1/nut.h5" > /dev/null
}

run_jobs() {  # run_jobs ROOT CMD...: each command's output to /dev/null, a failed one named
  local root=$1
  shift
  [ $# -gt 0 ] && printf '%s\n' "$@" | xargs -P "${JOBS:-2}" -I{} bash -c '{} > /dev/null 2>&1 || echo "failed: {}"'
  echo "done: $(find "$root" -name summary.json | wc -l) runs"
}
