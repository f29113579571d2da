#!/usr/bin/env bash
# Parallel efficiency of the cluster on one machine: `bench --mpi` over K ranks of T threads,
# which times, in the same run and alternating batch by batch, the leader alone with T threads
# (one rank) and one process with K*T threads (the same cores as threads). Plain rows for each
# NP, robust rows of NP_ENS candidates x each ensemble size. Prints the table; the JSON report
# goes to $OUT_JSON when set.
#
#   scripts/mpi-efficiency.sh [K=2] [T=1] [NPs=64,1024,4096] [ENSEMBLES=16,64] [NP_ENS=64] [REPS=5]
#   (a release build with --features mpi)
set -euo pipefail
cd "$(dirname "$0")/.."
ranks=${1:-2} threads=${2:-1} pops=${3:-64,1024,4096} ensembles=${4:-16,64} ens_pop=${5:-64} reps=${6:-5}
bin=${DETUNE_BIN:-target/release/detune}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
export OMPI_MCA_btl_vader_single_copy_mechanism=none
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD)"
echo "command: mpirun --oversubscribe --bind-to none -n $ranks $bin bench --mpi --backend cpu-f64 --threads $threads --pop $pops --ensemble $ensembles --ensemble-pop $ens_pop --reps $reps"
json=$(mpirun --oversubscribe --bind-to none -n "$ranks" "$bin" bench --mpi --backend cpu-f64 \
  --threads "$threads" --pop "$pops" --ensemble "$ensembles" --ensemble-pop "$ens_pop" \
  --reps "$reps" --json)
if [ -n "${OUT_JSON:-}" ]; then printf '%s\n' "$json" > "$OUT_JSON"; fi
python3 - "$json" <<'PY'
import json, sys
report = json.loads(sys.argv[1])
d = report["device"]
if d.get("family") is not None:
    core = f"{d['core']}, " if d.get("core") else ""
    print(f"leader's CPU: {core}family {d['family']} model {d['model']}, "
          f"{'with' if d.get('avx512') else 'no'} AVX-512")
print(f"{'NP':>5} {'seas':>5} {'generation s':>13} {'exchange ms':>12} {'one rank s':>11} "
      f"{'one process s':>14} {'vs 1 rank':>10} {'vs 1 process':>13}")
for r in report["rows"]:
    runs_steps = r["instance_steps_per_s"] * r["generation_s"]
    one = runs_steps / r["one_rank_instance_steps_per_s"]
    proc = r["one_process_instance_steps_per_s"]
    proc_s = f"{runs_steps / proc:.4f}" if proc else "-"
    vs_proc = f"{r['efficiency_vs_one_process']:.3f}" if proc else "-"
    print(f"{r['pop']:>5} {r['seas']:>5} {r['generation_s']:>13.4f} {1e3 * r['exchange_s']:>12.3f} "
          f"{one:>11.4f} {proc_s:>14} {r['efficiency_vs_one_rank']:>10.3f} {vs_proc:>13}")
PY
