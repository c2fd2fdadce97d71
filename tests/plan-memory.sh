#!/usr/bin/env bash
# Peak memory and wall time of `flexstage plan` against plan length (issue "hour-long scans"):
# a 10 um quintic followed by a dwell of 10 s, 10 min and 1 h, at 10 kHz. Prints a table.
# Needs GNU time (/usr/bin/time) and a release build; writes about 10 GB for the 1 h plan into
# a temporary directory and removes it. Usage: bash tests/plan-memory.sh [SECONDS ...]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
[ -x /usr/bin/time ] || { echo "needs GNU time: apt-get install time" >&2; exit 1; }
cargo build --release -q
bin=target/release/flexstage
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf '%-10s %12s %12s %14s\n' "dwell [s]" "samples" "peak RSS [KB]" "wall [s]"
for d in "${@:-10 600 3600}"; do
    for s in $d; do
        cat >"$tmp/plan.toml" <<PLAN
name = "10 um quintic and a $s s dwell"
[[segment]]
type = "quintic"
to = { x_m = 10e-6 }
duration_s = 0.01
[[segment]]
type = "dwell"
duration_s = $s
PLAN
        /usr/bin/time -o "$tmp/time" -f '%M %e' "$bin" plan "$tmp/plan.toml" --out "$tmp/out" >"$tmp/log"
        read -r rss wall <"$tmp/time"
        samples=$(grep -o '"samples": [0-9]*' "$tmp/out/summary.json" | grep -o '[0-9]*$')
        printf '%-10s %12s %12s %14s\n' "$s" "$samples" "$rss" "$wall"
        rm -rf "$tmp/out"
    done
done
