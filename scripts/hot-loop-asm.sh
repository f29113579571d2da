#!/usr/bin/env bash
# Instruction counts of the CPU backend's hot function, `LaneRun<V>::advance` (one RK4 step of
# a SIMD chunk plus the cost update, every model function inlined), in the release binary: the
# evidence of docs/performance.md §4 that the loop vectorises and how many operations it holds.
# One line per instantiation (the f64 and f32 lanes). Usage: bash scripts/hot-loop-asm.sh [BIN]
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${1:-target/release/detune}
[ -x "$bin" ] || cargo build --release
objdump -d --no-show-raw-insn -C "$bin" | awk '
  function report() {
    if (!inside) return
    fma = 0; for (op in n) if (op ~ /^vfn?m(add|sub)/) fma += n[op]
    bc = 0; for (op in n) if (op ~ /^vbroadcast/) bc += n[op]
    printf "%s\n  instructions %d, on ymm %d, fma %d, mul %d, add %d, sub %d, div %d, sqrt %d, blend %d, broadcast %d, mov %d, cvttsd2si %d, call %d\n",
      name, total, ymm, fma, n["vmulpd"] + n["vmulps"], n["vaddpd"] + n["vaddps"],
      n["vsubpd"] + n["vsubps"], n["vdivpd"] + n["vdivps"], n["vsqrtpd"] + n["vsqrtps"],
      n["vblendvpd"] + n["vblendvps"], bc,
      n["vmovapd"] + n["vmovaps"] + n["vmovupd"] + n["vmovups"], n["vcvttsd2si"], n["call"]
    inside = 0
  }
  /^[0-9a-f]+ <.*>:$/ {
    report()
    if ($0 ~ /LaneRun<V>::advance>:$/) {
      inside = 1; name = $0; total = 0; ymm = 0; delete n
    }
    next
  }
  inside && /^ *[0-9a-f]+:\t/ {
    split($0, field, "\t"); split(field[2], word, " ")
    if (word[1] == "") next
    total++; n[word[1]]++
    if (field[2] ~ /ymm/) ymm++
  }
  END { report() }
'
