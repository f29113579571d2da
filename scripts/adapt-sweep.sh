#!/usr/bin/env bash
# The re-tuning settings swept over a training set of voyages (docs/adapt.md): horizon H,
# re-tune period T_r and the DE budget per re-tune, each configuration an `adapt --voyages`
# run over the same voyages whose departure and oracle gains are tuned once (the first run,
# at the defaults) and reused (`--fixed-from`). Resumable: a configuration whose folder holds
# a finished voyages.json is not run again. Prints the table and the best configuration whose
# slowest re-tune fits within T_r / 10 on one core.
#
#   scripts/adapt-sweep.sh [N=16] [SEED=0] [OUT=runs/adapt-sweep]
#   HORIZONS="150 300 600 900" PERIODS="25 50 100" BUDGETS="20x8 30x15 60x10" (the full grid)
#   EXTRA="--duration 300" passes flags to every run (e.g. a quick look on short voyages).
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-16} seed=${2:-0} out=${3:-runs/adapt-sweep}
horizons=${HORIZONS:-150 300 600 900} periods=${PERIODS:-25 50 100} budgets=${BUDGETS:-20x8 30x15 60x10}
bin=${DETUNE_BIN:-target/release/detune}
[ -x "$bin" ] || cargo build --release
# shellcheck disable=SC2086
run() { "$bin" adapt --voyages "$n" --voyage-seed "$seed" ${EXTRA:-} "$@" > /dev/null; }
finished() { [ -f "$1/voyages.json" ] && python3 -c "import json,sys; sys.exit(json.load(open('$1/voyages.json'))['interrupted'])"; }
mkdir -p "$out"
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD)"
fixed="$out/H300-T50-20x8"
finished "$fixed" || run --out "$fixed" --force
for h in $horizons; do for t in $periods; do for b in $budgets; do
  dir="$out/H$h-T$t-$b"
  finished "$dir" && continue
  echo "running H $h s, T_r $t s, NP x G $b" >&2
  start=$(date +%s)
  run --horizon "$h" --retune-every "$t" --pop "${b%x*}" --generations "${b#*x}" \
      --fixed-from "$fixed" --out "$dir" --force
  echo $(( $(date +%s) - start )) > "$dir/wall_s"
done; done; done
python3 - "$out" <<'PY'
import glob, json, os, sys
rows = []
def wall(folder):
    # The whole configuration's wall time on this machine, where the sweep recorded it.
    path = os.path.join(folder, "wall_s")
    return open(path).read().strip() if os.path.exists(path) else "-"
for path in sorted(glob.glob(os.path.join(sys.argv[1], "H*-T*-*", "voyages.json"))):
    r = json.load(open(path))
    s = r["settings"]
    adaptive = r["controllers"][3]
    vs = r["paired"][0]
    slowest = max(o["max_retune_s"] for o in r["outcomes"])
    rows.append((s["horizon_s"], s["retune_every_s"], f'{s["de"]["pop"]}x{s["de"]["generations"]}',
                 adaptive["J"]["mean"], vs["mean"], vs["ci95"], vs["wins"], len(r["outcomes"]),
                 adaptive["feasible_fraction"], slowest, slowest <= s["retune_every_s"] / 10,
                 wall(os.path.dirname(path))))
departure = r["controllers"][1]["J"]["mean"]
oracle = r["controllers"][2]["J"]["mean"]
print(f"{len(rows)} configurations; departure-tuned mean J {departure:.3f}, oracle {oracle:.3f}")
print(f"{'H s':>5} {'T_r s':>6} {'NPxG':>6} {'mean J':>9} {'adaptive - departure [95% CI]':>32} "
      f"{'wins':>6} {'feasible':>8} {'slowest re-tune s':>17} {'in budget':>9} {'run s':>6}")
for h, t, b, j, d, ci, w, n, f, slow, ok, run_s in rows:
    print(f"{h:>5.0f} {t:>6.0f} {b:>6} {j:>9.3f} {d:>+10.3f} [{ci[0]:+.3f}, {ci[1]:+.3f}]      "
          f"{w:>3}/{n:<2} {f:>8.3f} {slow:>17.3f} {str(ok):>9} {run_s:>6}")
ok = [r for r in rows if r[10]]
if ok:
    best = min(ok, key=lambda r: r[3])
    print(f"best within T_r/10 on one core: H {best[0]:.0f} s, T_r {best[1]:.0f} s, NP x G {best[2]} "
          f"(mean J {best[3]:.3f})")
PY
