#!/usr/bin/env bash
# The real-time factor of `adapt`'s re-tunes on each horizon backend: the default voyage at
# H = 600 s (the default) and 300 s, horizons on cpu (f64), cpu-f32 and gpu, one run after
# another, the departure and oracle gains taken from GAINS (default: the committed default
# voyage's) so that only the re-tunes run. Writes each run's printed output to OUT/BACKEND-HH.log
# and one line per run (the adaptive J and the real-time factors) to OUT/summary.txt. The first
# re-tune on a GPU includes the kernel's compile when the driver's cache is cold: the worst
# factor after it is printed too. WGPU_BACKEND=vulkan picks lavapipe on a machine without a GPU.
#
#   scripts/adapt-rtf.sh OUT
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 1 ] || { sed -n 2,10p "$0" >&2; exit 2; }
out=$1
. scripts/fixed-gains.sh
mkdir -p "$out"
{ echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD); binary $bin"
  echo "each: $bin adapt --backend B --horizon H --departure-gains <$gains> --offline-gains <$gains> --no-plots"; } | tee "$out/summary.txt"
for horizon in 600 300; do
  for backend in cpu cpu-f32 gpu; do
    log="$out/$backend-H$horizon.log"
    rm -rf "$out/run"
    start=$(date -u +%H:%M:%SZ)
    "$bin" adapt --backend "$backend" --horizon "$horizon" --departure-gains "$departure" \
      --offline-gains "$oracle" --no-plots --out "$out/run" > "$log" 2>&1 || { echo "$backend H $horizon: failed, see $log" | tee -a "$out/summary.txt"; continue; }
    after_first=$(grep 'horizon J' "$log" | tail -n +2 | grep -o 'factor [0-9]*' | awk '{print $2}' | sort -n | head -1)
    echo "$backend H $horizon s ($start-$(date -u +%H:%M:%SZ)): adaptive J $(grep -E '^J ' "$log" | awk '{print $NF}'); $(grep -E 're-tunes, real-time' "$log"); worst after the first re-tune $after_first" | tee -a "$out/summary.txt"
  done
done
rm -rf "$out/run"
