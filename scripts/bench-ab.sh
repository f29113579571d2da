#!/usr/bin/env bash
# Compares the CPU throughput of two detune binaries in one sitting: ROUNDS alternating runs of
# `detune bench` (old, new, old, new, …), then the new/old ratio of instance-steps/s per row,
# median over the rounds. Machines are noisy; alternating and taking ratios cancels drift.
#   scripts/bench-ab.sh OLD_BINARY NEW_BINARY [ROUNDS] [bench flags]
# (default flags: --backend cpu --pop 256,1024 --ensemble none)
set -euo pipefail
old=$1 new=$2 rounds=${3:-3}
shift $(( $# < 3 ? $# : 3 ))
flags=("$@")
[ ${#flags[@]} -gt 0 ] || flags=(--backend cpu --pop 256,1024 --ensemble none)
out=$(mktemp -d)
for r in $(seq 1 "$rounds"); do
  for tag in old new; do
    bin=$old; [ "$tag" = new ] && bin=$new
    "$bin" bench "${flags[@]}" --json > "$out/$tag-$r.json" 2> /dev/null
  done
done
python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys
out, rounds = sys.argv[1], int(sys.argv[2])
def rates(tag, r):
    d = json.load(open(f"{out}/{tag}-{r}.json"))
    return {(x["backend"], x["pop"], x["threads"]): x["instance_steps_per_s"] for x in d["rows"]}, d["device"]
ratios, absolute = {}, {}
for r in range(1, rounds + 1):
    (o, _), (n, dev) = rates("old", r), rates("new", r)
    for k in o:
        if k in n:
            ratios.setdefault(k, []).append(n[k] / o[k])
            absolute.setdefault(k, ([], []))
            absolute[k][0].append(o[k])
            absolute[k][1].append(n[k])
print("device (new binary's report):", dev)
for k, v in sorted(ratios.items()):
    o, n = absolute[k]
    print(f"{k[0]:10} NP {k[1]:6} threads {k[2]}: new/old median {statistics.median(v):.3f} (runs {', '.join(f'{x:.3f}' for x in v)})")
    print(f"{'':10}    {'':6}         {'':1}  instance-steps/s: old median {statistics.median(o):.3e} ({min(o):.2e} - {max(o):.2e}), new median {statistics.median(n):.3e} ({min(n):.2e} - {max(n):.2e})")
PY
