#!/usr/bin/env bash
# Runs the committed experiments (docs/results) with two detune binaries and compares their
# outputs with timing fields removed: a refactor must leave every result digit unchanged.
#   scripts/same-results.sh OLD_BINARY NEW_BINARY [OUT_DIR]
set -euo pipefail
old=$1 new=$2 out=${3:-$(mktemp -d)}
mkdir -p "$out"
cd "$(dirname "$0")/.."
strip() { python3 scripts/untimed.py "$1"; } # drop what depends on timing, threads or folders
run() { # BIN NAME ARGS...
  local bin=$1 name=$2; shift 2
  "$bin" "$@" --out "$out/$name" --no-plots --json > "$out/$name.stdout" 2> "$out/$name.stderr"
}
status=0
for tag in old new; do
  bin=$old; [ $tag = new ] && bin=$new
  "$bin" simulate --json > "$out/simulate-$tag.json"
  run "$bin" compare-paper-$tag compare --scenario docs/results/compare-paper/config.toml --backend cpu
  run "$bin" compare-rudder-$tag compare --scenario docs/results/compare-rudder/config.toml --backend cpu
  run "$bin" robust-$tag tune --scenario docs/results/robust/config.toml --backend cpu
  run "$bin" adapt-$tag adapt --backend cpu
done
check() { # FILE_OLD FILE_NEW
  if diff <(strip "$1") <(strip "$2") > "$out/diff.txt"; then echo "same: $2"; else echo "DIFFERENT: $2"; head -20 "$out/diff.txt"; status=1; fi
}
check "$out/simulate-old.json" "$out/simulate-new.json"
for e in compare-paper compare-rudder robust adapt; do
  check "$out/$e-old/summary.json" "$out/$e-new/summary.json"
  for f in history.csv trajectory.csv baseline_trajectory.csv gains.csv; do
    [ -f "$out/$e-old/$f" ] || continue
    if [ "$f" = history.csv ] || [ "$f" = gains.csv ]; then # phase times, wall_s: timings
      cmp <(strip "$out/$e-old/$f") <(strip "$out/$e-new/$f") && echo "same: $e/$f" || { echo "DIFFERENT: $e/$f"; status=1; }
    else
      cmp "$out/$e-old/$f" "$out/$e-new/$f" && echo "same: $e/$f" || { echo "DIFFERENT: $e/$f"; status=1; }
    fi
  done
done
[ -f "$out/robust-old/robust.json" ] && check "$out/robust-old/robust.json" "$out/robust-new/robust.json"
python3 -c "import json,sys; print('simulate J', json.load(open(sys.argv[1]))['J'])" "$out/simulate-new.json"
exit $status
