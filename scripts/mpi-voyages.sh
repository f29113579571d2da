#!/usr/bin/env bash
# `adapt --voyages N --mpi` against one process on the same cores: K ranks of T threads, and one
# process of K*T threads, alternating REPS times, on N voyages of DURATION s with the default
# re-tuning and fixed tunes of OFFLINE_G generations. Prints each wall time, the medians'
# ratio, and whether the two reports agree (voyages.json less timings, the backend's name and
# the thread count asked for).
#
#   scripts/mpi-voyages.sh [K=2] [T=1] [N=8] [DURATION=300] [OFFLINE_G=5] [REPS=3]
#   (a release build with --features mpi)
set -euo pipefail
cd "$(dirname "$0")/.."
ranks=${1:-2} threads=${2:-1} count=${3:-8} duration=${4:-300} offline=${5:-5} reps=${6:-3}
bin=${DETUNE_BIN:-target/release/detune}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_btl_vader_single_copy_mechanism=none
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
args=(adapt --voyages "$count" --duration "$duration" --offline-generations "$offline" --no-plots)
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD)"
echo "one process: $bin ${args[*]} --threads $((ranks * threads))"
echo "ranks:       mpirun --oversubscribe --bind-to none -n $ranks $bin ${args[*]} --mpi --threads $threads"
for rep in $(seq "$reps"); do
  start=$(date +%s.%N)
  "$bin" "${args[@]}" --threads $((ranks * threads)) --out "$work/one$rep" >/dev/null 2>"$work/one$rep.err"
  one=$(echo "$(date +%s.%N) - $start" | bc)
  start=$(date +%s.%N)
  mpirun --oversubscribe --bind-to none -n "$ranks" "$bin" "${args[@]}" --mpi --threads "$threads" \
    --out "$work/many$rep" >/dev/null 2>"$work/many$rep.err"
  many=$(echo "$(date +%s.%N) - $start" | bc)
  echo "rep $rep: one process $one s, $ranks ranks $many s"
  echo "$one $many" >> "$work/times"
done
python3 - "$work" "$reps" <<'PY'
import json, statistics, sys
work, reps = sys.argv[1], int(sys.argv[2])
def report(path):
    v = json.load(open(path))
    v.pop("backend")
    v["settings"].pop("threads")  # K*T in one process, T on each rank
    for o in v["outcomes"]:
        o.pop("mean_retune_s"); o.pop("max_retune_s")
    return v
same = all(report(f"{work}/one{r}/voyages.json") == report(f"{work}/many{r}/voyages.json")
           for r in range(1, reps + 1))
times = [tuple(map(float, l.split())) for l in open(f"{work}/times")]
one = statistics.median(t[0] for t in times)
many = statistics.median(t[1] for t in times)
print(f"median: one process {one:.2f} s, ranks {many:.2f} s, ranks / one process {many / one:.3f}")
print(f"reports agree (less timings): {same}")
PY
