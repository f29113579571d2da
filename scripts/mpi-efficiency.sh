#!/usr/bin/env bash
# Parallel efficiency of `tune --mpi` on one machine: K ranks of T threads against one process
# of K*T threads, on the very candidates `detune bench` times, alternating the two R times so
# that a noisy host's drift falls on both alike. Prints each round and the medians.
#
#   scripts/mpi-efficiency.sh [K=2] [T=1] [NP=1024] [R=5]      (a build with --features mpi)
set -euo pipefail
cd "$(dirname "$0")/.."
ranks=${1:-2} threads=${2:-1} pop=${3:-1024} rounds=${4:-5}
bin=${DETUNE_BIN:-target/release/detune}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_btl_vader_single_copy_mechanism=none
generation() { python3 -c "import json,sys; print([r['generation_s'] for r in json.load(sys.stdin)['rows'] if r['pop']==$pop and r.get('threads', r.get('threads_per_rank'))==$1][0])"; }
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD)"
single=() cluster=()
for r in $(seq "$rounds"); do
  s=$("$bin" bench --backend cpu-f64 --threads $((ranks * threads)) --pop "$pop" --reps 3 --ensemble none --json 2>/dev/null | generation $((ranks * threads)))
  c=$(mpirun --oversubscribe --bind-to none -n "$ranks" "$bin" bench --mpi --backend cpu-f64 --threads "$threads" --pop "$pop" --reps 3 --json 2>/dev/null | generation "$threads")
  single+=("$s") cluster+=("$c")
  echo "round $r: one process x $((ranks * threads)) threads $s s, $ranks ranks x $threads threads $c s"
done
python3 - "${single[*]}" "${cluster[*]}" <<'PY'
import statistics, sys
s = [float(x) for x in sys.argv[1].split()]
c = [float(x) for x in sys.argv[2].split()]
ratios = [a / b for a, b in zip(s, c)]
print(f"median generation: one process {statistics.median(s):.4f} s, cluster {statistics.median(c):.4f} s")
print(f"parallel efficiency (one process / cluster): median {statistics.median(ratios):.3f}, "
      f"range {min(ratios):.3f} to {max(ratios):.3f}")
PY
