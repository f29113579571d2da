#!/usr/bin/env bash
# The mutation harness at length: N single-field mutations of the scenario and ship files
# (tests/integration/mutation.rs), and the statistics docs/reliability.md reports.
#
#   scripts/mutation.sh [CASES] [STATS_FILE]     (default 20000 cases, target/mutation-stats.json)
#
# Every case is a fresh random draw; a failure prints the mutation, the command's exit code
# and its stderr, and exits non-zero.
set -euo pipefail
cd "$(dirname "$0")/.."
cases="${1:-20000}"
stats="${2:-target/mutation-stats.json}"
mkdir -p "$(dirname "$stats")"
start=$(date +%s)
DETUNE_MUTATION_CASES="$cases" DETUNE_MUTATION_STATS="$(realpath -m "$stats")" \
    cargo test --test integration -- --exact mutation::single_field_mutations_exit_0_or_name_the_field
echo "$cases cases in $(( $(date +%s) - start )) s on $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(date -u +%F)"
echo "statistics: $stats"
cat "$stats"
