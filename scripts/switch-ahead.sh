#!/usr/bin/env bash
# How far ahead of its waypoints a polyline should switch legs: `examples/waypoints.toml`
# (40° corners, the paper's sea) with `[path] switch_ahead_m` set to each distance, the
# baseline's J and feasibility (`simulate --baseline`) and a G-generation tune's J (default 20)
# for each. The track bound is widened to 600 m so that feasibility does not decide the tune
# (the next leg starts R sin 40° off its line: docs/model.md §3.4).
#
#   scripts/switch-ahead.sh [G] [R ...]      e.g. scripts/switch-ahead.sh 20 0 200 300 400 600
set -euo pipefail
cd "$(dirname "$0")/.."
generations=${1:-20}
[ $# -gt 0 ] && shift
distances=("$@")
[ ${#distances[@]} -gt 0 ] || distances=(0 200 300 400 600)
cargo build -q --release
bin=target/release/detune
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "machine: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores; $(date -u +%FT%TZ); commit $(git rev-parse --short HEAD)"
echo "examples/waypoints.toml, track_bound_m = 600; tune: --generations $generations (NP 60, seed 0)"
printf '%-18s %12s %9s %12s %9s\n' "switch_ahead_m" "baseline J" feasible "tuned J" feasible
for r in "${distances[@]}"; do
  file="$work/r$r.toml"
  sed -e "s/^switch_ahead_m = .*/switch_ahead_m = $r/" -e "s/^track_bound_m = .*/track_bound_m = 600.0/" \
    examples/waypoints.toml > "$file"
  grep -q "^switch_ahead_m = $r\$" "$file" || { echo "switch-ahead: the example has no switch_ahead_m line" >&2; exit 1; }
  base=$("$bin" simulate --scenario "$file" --baseline --json)
  tuned=$("$bin" tune --scenario "$file" --generations "$generations" --out "$work/run$r" --no-plots --json 2>/dev/null)
  python3 - "$r" "$base" "$tuned" <<'PY'
import json, sys
r, base, tuned = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
print(f"{r:<18} {base['J']:12.2f} {str(base['feasible']):>9} {tuned['J']:12.2f} {str(tuned['feasible']):>9}")
PY
done
