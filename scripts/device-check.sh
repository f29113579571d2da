#!/usr/bin/env bash
# The GPU check, in one run on a machine with a real GPU (the binaries come from
# `scripts/device-bundle.sh`, carried in .device/): agreement with the CPU reference (the GPU
# integration tests, DETUNE_REQUIRE_GPU=1, so a missing adapter fails), then throughput from
# 64 lanes until it saturates, plain and robust-tuning batches, with the CPU backends of the same
# machine at two sizes for the ratio. Reads the GPU's name, never changes its settings. Writes
# gpu.txt, tests.txt, bench-gpu.json/.txt, workgroups.txt (with rows-stderr.txt),
# statistics.txt, bench-cpu.txt, voyages.txt and summary.txt, which ends with the kernel defaults
# chosen from the rows. They are written to a folder of their own and, after every stage, packed
# into $OUT (default /tmp/detune-device) as device-check.tar.gz beside a copy of summary.txt: the
# device machine returns at most 8 files, and a stage cut off by the time limit still leaves
# every earlier one in the archive. DETUNE_CHECK_POPS, DETUNE_CHECK_ENSEMBLE, DETUNE_CHECK_WG_POP,
# DETUNE_CHECK_CPU_POPS, DETUNE_CHECK_VOYAGES and DETUNE_CHECK_DURATION shrink it for a dry run
# on lavapipe.
#
# Budget: about 4 minutes on an H100 machine after its start; the stage timeouts (130 + 150 +
# 12 × 15 + 25 + 65 + 45 s = 595 s) keep the worst case under 10 minutes, and one slow stage
# cannot eat the rest.
set -uo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-/tmp/detune-device}
work=$(mktemp -d /tmp/detune-device-check.XXXXXX)
mkdir -p "$out"
bin=.device
pack() {
  tar -czf "$out/device-check.tar.gz.part" -C "$work" . &&
    mv "$out/device-check.tar.gz.part" "$out/device-check.tar.gz"
  cp "$work/summary.txt" "$out/summary.txt"
}
log() { echo "[$(date -u +%H:%M:%S)] $*" | tee -a "$work/summary.txt"; pack; }

log "commit $(cat "$bin/commit" 2>/dev/null || echo unknown)"
# A carried loader package is unpacked only where the machine lacks one of its libraries, so a
# machine's own (newer) loader is never replaced.
unpacked=
for deb in "$bin"/debs/*.deb; do
  [ -e "$deb" ] || continue
  for so in $(dpkg -c "$deb" | awk '{print $6}' | grep -E '\.so\.[0-9]+$' | xargs -r -n1 basename); do
    if ! ldconfig -p | grep -q "^[[:space:]]*$so "; then
      dpkg -x "$deb" / && unpacked="$unpacked $(basename "$deb" .deb)"
      break
    fi
  done
done
[ -n "$unpacked" ] && ldconfig
log "loaders unpacked:${unpacked:- none (the machine has them)}"
for icd in /usr/share/vulkan/icd.d/nvidia_icd.json /etc/vulkan/icd.d/nvidia_icd.json \
           /usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json; do
  if [ -e "$icd" ]; then export VK_DRIVER_FILES=$icd; break; fi
done
# A container given the driver's libraries without its Vulkan manifest: the ICD is the driver's
# libGLX_nvidia.so.0, so a manifest naming it is written here. Without that library (a
# compute-only container) no Vulkan driver exists, which the summary then says.
if [ -z "${VK_DRIVER_FILES:-}" ]; then
  glx=$(ldconfig -p | awk '/libGLX_nvidia\.so\.0 /{print $NF; exit}')
  [ -n "$glx" ] || glx=$(ls /usr/lib/x86_64-linux-gnu/libGLX_nvidia.so.0 \
    /usr/local/nvidia/lib64/libGLX_nvidia.so.0 2>/dev/null | head -1)
  if [ -n "$glx" ]; then
    printf '{"file_format_version": "1.0.0", "ICD": {"library_path": "%s", "api_version": "1.3.0"}}\n' \
      "$glx" > "$work/nvidia_icd.json"
    export VK_DRIVER_FILES=$work/nvidia_icd.json
    log "no NVIDIA Vulkan manifest: wrote one for $glx"
  else
    log "no NVIDIA Vulkan manifest and no libGLX_nvidia.so.0: on an NVIDIA machine the container has no Vulkan driver (a compute-only driver mount) and the GPU stages find no adapter"
  fi
fi
export WGPU_BACKEND=vulkan
# The test binary was built elsewhere: point it at this checkout and the carried binary.
export DETUNE_REPO=$PWD DETUNE_BIN=$PWD/$bin/detune
# The copy here has no git history: bench names the carried binary's commit from this.
export DETUNE_COMMIT=$(cat "$bin/commit" 2>/dev/null)
{ nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv 2>&1
  nproc; } > "$work/gpu.txt"
log "gpu: $(head -2 "$work/gpu.txt" | tail -1); VK_DRIVER_FILES=${VK_DRIVER_FILES:-unset}"

# 1. Agreement: every GPU test (fresh runs, trajectories, horizons, sea changes, ensembles) and
# the DE-on-GPU comparison, against the CPU f32 and f64 paths.
log "tests"
# The Vulkan loader's own errors go into tests.txt too (VK_LOADER_DEBUG=error), and the first
# few into the summary: a driver it could not open (a library missing) names itself there.
VK_LOADER_DEBUG=error DETUNE_REQUIRE_GPU=1 timeout 130 "$bin/integration" gpu:: ensemble:: \
  --test-threads 2 --nocapture > "$work/tests.txt" 2>&1
log "tests rc=$? ($(grep -E '^test result' "$work/tests.txt" | tail -1))"
grep -m 5 -E "^ERROR:|Loader Message" "$work/tests.txt" | tee -a "$work/summary.txt"
# The fresh-run agreement and whether the device fuses fma, for the summary (issue: the GPU vs
# CPU f32 maximum on a device that fuses).
grep -A3 "^gpu agreement on" "$work/tests.txt" | tee -a "$work/summary.txt"

# 2. GPU throughput until it saturates: 300 s runs (3000 steps) so large batches are not launch
# bound; robust-tuning batches of 64 candidates × 64 and × 1024 seas. Cut off by its timeout
# (SIGTERM), bench still writes the rows it finished (`interrupted` true in the JSON).
log "gpu sweep"
timeout 150 "$bin/detune" bench --backend gpu --duration "${DETUNE_CHECK_DURATION:-300}" --reps 3 \
  --pop "${DETUNE_CHECK_POPS:-64,1024,4096,16384,65536,262144,1048576}" \
  --ensemble "${DETUNE_CHECK_ENSEMBLE:-64,1024}" --json \
  > "$work/bench-gpu.json" 2> "$work/bench-gpu.txt"
log "gpu sweep rc=$?"

# One GPU row at the sweep size under a kernel setting (VAR=VALUE; only the running window sum
# changes results, at rounding level), labelled and appended to workgroups.txt; 15 s at most
# (a 65 536-lane, 3000-step generation takes well under a second on an H100; a kernel setting
# the driver has not compiled before adds its compile time). A setting that gives no row says
# why in summary.txt, and its stderr is kept in rows-stderr.txt. Every row runs at workgroup 64
# unless its setting is the size, so each setting meets the "workgroup 64" row at the same size
# whatever default the vendor has.
gpu_row() {
  env DETUNE_GPU_WORKGROUP_SIZE=64 "$2" timeout 15 "$bin/detune" bench --backend gpu \
    --duration "${DETUNE_CHECK_DURATION:-300}" --reps 3 --pop "${DETUNE_CHECK_WG_POP:-65536}" \
    --ensemble none > "$work/row.txt" 2> "$work/row-stderr.txt"
  local rc=$?
  { echo "== $1 ($2): rc $rc"; cat "$work/row-stderr.txt"; } >> "$work/rows-stderr.txt"
  if grep -qE "^gpu " "$work/row.txt"; then
    grep -E "^gpu " "$work/row.txt" | sed "s/^/$1: /" | tee -a "$work/workgroups.txt"
  else
    local why="rc $rc"
    [ "$rc" = 124 ] && why="past 15 s"
    log "$1: no row ($why): $(grep -v '^\s*$' "$work/row-stderr.txt" | tail -1)"
  fi
  rm -f "$work/row.txt" "$work/row-stderr.txt"
  pack
}

# 3. Workgroup size by measurement: the same 65 536 lanes at 32 to 512 invocations per group.
log "workgroup sweep"
for size in 32 64 128 256 512; do
  gpu_row "workgroup $size" DETUNE_GPU_WORKGROUP_SIZE=$size
done

# 3b. Params in a storage array against a uniform (the default for a single scenario: the
# "workgroup 64" row above), at the default workgroup size.
log "params memory"
gpu_row "params storage" DETUNE_GPU_PARAMS=storage

# 3c. The chattering measure: all 128 entries every step, or a running sum, against adding only
# the blocks that hold the window (the default: the "workgroup 64" row); docs/gpu.md §The
# chattering window.
log "window sum"
for sum in full running; do
  gpu_row "window $sum" DETUNE_GPU_WINDOW=$sum
done

# 3d. Fewer values live through a step for the same bits, against the default (docs/gpu.md §Live
# registers): k2 + k3 formed before the fourth RK4 stage; the leg held through the step (the
# default reads it at each use).
log "rk4 sums, leg loads"
gpu_row "rk4 sums early" DETUNE_GPU_RK4=early
gpu_row "leg held" DETUNE_GPU_LEG=held

# 3e. The cost of runs split in time: the same lanes in dispatches of 500 steps (six per
# 3000-step run) against the "workgroup 64" row above (one dispatch per run: the default keeps
# 65 536 lanes x 3000 steps whole); the results are the same bit for bit (tests).
log "split in time"
gpu_row "steps per dispatch 500" DETUNE_GPU_STEPS_PER_DISPATCH=500

# 3f. The default again, last: how far the same kernel moves over the minute of rows between
# (clocks, temperature), which the choice rule counts as noise.
gpu_row "workgroup 64 again" DETUNE_GPU_WORKGROUP_SIZE=64

# 3g. What the driver says about each of those kernels (registers, spills, local memory, as far
# as it reports them through VK_KHR_pipeline_executable_properties), to find why a variant is
# faster or the kernel short of the op-count ceiling.
log "driver statistics"
timeout 25 "$bin/integration" gpu::statistics --ignored --nocapture > "$work/statistics.txt" 2>&1
log "driver statistics rc=$? ($(grep -c '^driver statistics' "$work/statistics.txt") kernels)"

# 4. The CPU backends of the same machine (all cores), for the GPU/CPU ratio.
log "cpu rows"
timeout 65 "$bin/detune" bench --backend cpu --duration "${DETUNE_CHECK_DURATION:-300}" --reps 3 \
  --pop "${DETUNE_CHECK_CPU_POPS:-1024,16384}" --ensemble 64 > "$work/bench-cpu.txt" 2>&1
log "cpu rows rc=$?"

# 5. adapt --voyages: 32 voyages' re-tunes batched in one dispatch per generation against the
# same voyages one by one (docs/adapt.md); the batched time is printed first. 32, not 64, since
# the defaults of 2026-12-22 (T_r 25 s, G 15) make about three times as many dispatches per
# voyage as those this stage's 45 s were sized for.
log "voyages batched"
DETUNE_VOYAGES=${DETUNE_CHECK_VOYAGES:-32} timeout 45 "$bin/integration" \
  voyages_batched_against_one_by_one --ignored --nocapture > "$work/voyages.txt" 2>&1
log "voyages rc=$? ($(grep -E 'voyages (batched|of)' "$work/voyages.txt" | tail -1))"
grep -E "instance-steps/s" "$work/bench-gpu.txt" | tee -a "$work/summary.txt"
# Each kernel setting against the default ("workgroup 64"), wall clock and kernel alone, and the
# defaults chosen from them by the rule in scripts/device-choose.awk (docs/gpu.md §Workgroup size).
vendor=$(grep -o '"vendor": [0-9]*' "$work/bench-gpu.json" | head -1 | grep -o '[0-9]*$')
card=$(grep -o '"adapter": "[^,"]*' "$work/bench-gpu.json" | head -1 | sed 's/^"adapter": "//')
awk -v vendor="$vendor" -v card="$card" -f scripts/device-choose.awk "$work/workgroups.txt" \
  | tee -a "$work/summary.txt"
log "done; every file is in $out/device-check.tar.gz (here also in $work)"
