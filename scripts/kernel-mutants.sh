#!/usr/bin/env bash
# Shows that the tests of the kernel variants (tests/integration/gpu/window.rs and
# registers.rs) can fail: each mutant below breaks one thing in the shader, those tests must
# then fail, and the shader is restored afterwards whatever happens. Needs a GPU adapter
# (lavapipe will do).
#
#   bash scripts/kernel-mutants.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export WGPU_BACKEND=${WGPU_BACKEND:-vulkan} NODEVICE_SELECT=1 DETUNE_REQUIRE_GPU=1

# Each mutant: the file, a sed expression, what it breaks.
files=(shaders/cost.wgsl shaders/lane_state.wgsl shaders/sim.wgsl shaders/sim.wgsl)
exprs=('s/if (all || c.window > 48u)/if (all || c.window > 56u)/'
       '/acc.chatter_compensation = s.chatter_compensation;/d'
       '0,/middle = state_middle_sum(k2, k3);/s//middle = state_middle_sum(k2, k2);/'
       's/        return legs\[slot\];/        return legs[slot + 1u];/')
whats=('blocks leaves out slots 48..55'
       "a split run drops the running sum's compensation"
       'early RK4 sums add k2 twice'
       'the default reads the next leg at a use')
failed_as_expected=0
for i in "${!files[@]}"; do
  file=${files[$i]} expr=${exprs[$i]} what=${whats[$i]}
  cp "$file" "$file.orig"
  # The restored file is touched: its copy is older than the mutant's build, and cargo would
  # otherwise keep the mutant compiled into the test binary.
  trap 'mv "$file.orig" "$file"; touch "$file"' EXIT
  sed -i "$expr" "$file"
  if cmp -s "$file" "$file.orig"; then
    echo "mutant did not apply: $what"; exit 1
  fi
  if out=$(cargo test -q --test integration -- gpu::window gpu::registers 2>&1); then
    echo "SURVIVED: $what"; exit 1
  fi
  echo "killed: $what"
  grep -E "panicked|rows differ|window of|lane results" <<< "$out" | head -3 | sed 's/^/  /'
  mv "$file.orig" "$file"
  touch "$file"
  trap - EXIT
  failed_as_expected=$((failed_as_expected + 1))
done
echo "$failed_as_expected of ${#files[@]} mutants killed"
