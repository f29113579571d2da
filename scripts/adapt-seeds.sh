#!/usr/bin/env bash
# One voyage, many optimiser seeds: `adapt` on the default scenario (or EXTRA's) with seeds
# 0..N-1 for each configuration named on the command line. The seed draws both the re-tunes'
# DE and the optimiser's model error (docs/model.md §8), so the spread says how much one
# voyage's adaptive J owes to luck. The departure and oracle gains are taken from GAINS
# (default: the committed default voyage's), so only the adaptive controller changes.
# Resumable: a seed whose folder holds a summary.json is not run again. Prints each seed's
# adaptive J and feasibility, each configuration's spread, and each configuration against the
# first seed by seed (same seed: same model error).
#
#   scripts/adapt-seeds.sh N OUT NAME="FLAGS" [NAME="FLAGS" ...]
#   e.g. scripts/adapt-seeds.sh 12 runs/seeds defaults="" T25-30x15="--retune-every 25 --pop 30 --generations 15"
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 3 ] || { sed -n 2,12p "$0" >&2; exit 2; }
n=$1 out=$2
shift 2
. scripts/fixed-gains.sh
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD)"
names=()
for config in "$@"; do
  name=${config%%=*} flags=${config#*=}
  [ "$name" != "$config" ] || { echo "adapt-seeds: '$config' is not NAME=\"FLAGS\"" >&2; exit 2; }
  names+=("$name")
  for seed in $(seq 0 $((n - 1))); do
    dir="$out/$name/seed-$seed"
    [ -f "$dir/summary.json" ] && continue
    echo "running $name, seed $seed" >&2
    # shellcheck disable=SC2086
    "$bin" adapt $flags ${EXTRA:-} --seed "$seed" --departure-gains "$departure" \
      --offline-gains "$oracle" --out "$dir" --force > /dev/null
  done
done
python3 - "$out" "$n" "${names[@]}" <<'PY'
import json, os, statistics, sys
out, n, names = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
def adaptive(name, seed):
    s = json.load(open(os.path.join(out, name, f"seed-{seed}", "summary.json")))
    run = s["runs"][3]
    return run["J"], run["feasible"], s["runs"][1]["J"], s["settings"]
table = {name: [adaptive(name, seed) for seed in range(n)] for name in names}
departure = table[names[0]][0][2]
print(f"{n} seeds per configuration; departure-tuned J {departure:.4f} (the same gains every seed)")
print(f"{'seed':>4} " + " ".join(f"{name:>22}" for name in names))
for seed in range(n):
    cells = (f"{j:>14.4f} {'' if ok else 'infeas.':>7}" for j, ok, _, _ in (table[m][seed] for m in names))
    print(f"{seed:>4} " + " ".join(cells))
for name in names:
    js = [j for j, _, _, _ in table[name]]
    s = table[name][0][3]
    feasible = sum(ok for _, ok, _, _ in table[name])
    beat = sum(j < departure for j in js)
    print(f"{name}: T_r {s['retune_every_s']:g} s, H {s['horizon_s']:g} s, NP {s['de']['pop']} x G "
          f"{s['de']['generations']}: mean J {statistics.mean(js):.3f}, median {statistics.median(js):.3f}, "
          f"min {min(js):.3f}, max {max(js):.3f}; feasible {feasible}/{n}; below departure-tuned {beat}/{n}")
first = [j for j, _, _, _ in table[names[0]]]
for name in names[1:]:
    d = [j - f for (j, _, _, _), f in zip(table[name], first)]
    print(f"{name} - {names[0]}, seed by seed: mean {statistics.mean(d):+.3f}, median "
          f"{statistics.median(d):+.3f}, better on {sum(x < 0 for x in d)}, worse on {sum(x > 0 for x in d)} of {n}")
PY
