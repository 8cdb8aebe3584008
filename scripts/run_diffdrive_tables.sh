#!/usr/bin/env bash
# Tables 1, 2 and 5 (diff-drive), every row, fresh records, one torch thread per process, the
# rows split over two processes (a 2-core machine), then the summaries from all the records and
# RESULTS.md. Usage: scripts/run_diffdrive_tables.sh [OUT]   (default results; OUT/raw/table1,2,5
# are started afresh: the records of earlier runs stay in git history).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-results}
adnode=${ADNODE:-.venv/bin/adnode}
rm -rf "$out"/raw/table1 "$out"/raw/table2 "$out"/raw/table5
half_a="adnode_p2 adnode_p2_raw mlp_p1 cadm"
half_b="adnode_p1 fixed_node mlp_p2 meta adnode_p2_seed1 adnode_p2_seed2"
run_half() {
  local log=$1; shift
  for table in table1 table2 table5; do
    kinds=()
    for k in "$@"; do
      case "$k" in adnode_p2_seed*) [ "$table" = table1 ] || continue ;; esac
      kinds+=("$k")
    done
    # shellcheck disable=SC2068
    nice -n 5 "$adnode" eval "$table" --threads 1 --resume --out "$out" --kinds ${kinds[@]} \
      >> "$log" 2>&1
  done
}
# shellcheck disable=SC2086
run_half "$out/.tables_a.log" $half_a &
# shellcheck disable=SC2086
run_half "$out/.tables_b.log" $half_b &
wait
for table in table1 table2 table5; do
  "$adnode" eval "$table" --threads 1 --out "$out" --summary-only > /dev/null
done
"$adnode" eval report --results "$out"
