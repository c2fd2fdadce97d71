#!/usr/bin/env bash
# The product's behaviour, recorded: what `flexstage demo`, `flexstage plan` and
# `flexstage reproduce` write for the shipped inputs, compared with the record in
# tests/behaviour/. A refactoring must leave every figure as it was.
#
#   bash tests/behaviour.sh            build the release binary, run every case, compare (exit 1 on a change)
#   bash tests/behaviour.sh --record   run every case and write the record (after a change that is meant)
#
# Each case's summary.json is kept with its wall-clock fields (keys containing "wall" or
# "seconds": `wall_s`, `planning_seconds`, `rapier_seconds_per_sample`) removed; its other outputs (trace.csv, candump.log, axes.csv, tool.csv) are kept as
# SHA-256 digests in tests/behaviour/digests.txt. The runs are deterministic: the same binary
# writes the same bytes (simulated time only). The PNGs are left out: they hold the same series.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
REC=tests/behaviour
MODE=compare
case ${1:-} in
--record) MODE=record ;;
"") ;;
-h | --help) sed -n '2,12p' "$0"; exit 0 ;;
*) echo "behaviour.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
esac

cargo build --release --quiet --bin flexstage
BIN=$PWD/target/release/flexstage
WORK=$(mktemp -d "${TMPDIR:-/tmp}/flexstage-behaviour.XXXXXX")
trap 'rm -rf "$WORK"' EXIT

# NAME ARGS...: one case, its outputs in $WORK/NAME.
CASES=(
    "demo|demo"
    "reproduce-continuous|reproduce --law continuous"
    "reproduce-sampled|reproduce --law sampled"
    "reproduce-zoh-1MHz|reproduce --law zoh --rate 1000000"
)
for p in models/plans/*.toml; do
    n=$(basename "$p" .toml)
    CASES+=("plan-$n|plan $p" "demo-$n|demo --plan $p")
done

normalise() {
    python3 -c '
import json, sys
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if "wall" not in k and "seconds" not in k}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
print(json.dumps(strip(json.load(open(sys.argv[1]))), indent=2, sort_keys=True))
' "$1"
}

: >"$WORK/digests.txt"
for c in "${CASES[@]}"; do
    name=${c%%|*}
    read -ra args <<<"${c#*|}"
    t0=$EPOCHREALTIME
    "$BIN" "${args[@]}" --out "$WORK/$name" >"$WORK/$name.stdout" 2>&1 ||
        { cat "$WORK/$name.stdout"; echo "behaviour.sh: flexstage ${args[*]} failed" >&2; exit 1; }
    normalise "$WORK/$name/summary.json" >"$WORK/$name.summary.json"
    for f in trace.csv candump.log axes.csv tool.csv; do
        [ -f "$WORK/$name/$f" ] || continue
        echo "$name/$f $(sha256sum "$WORK/$name/$f" | cut -d' ' -f1)" >>"$WORK/digests.txt"
    done
    printf 'behaviour.sh: %-32s %6.1f s\n' "$name" "$(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN { print b - a }')"
done
# The zoh law at the scenario's 2 kHz: refused before simulating, with the condition named.
if "$BIN" reproduce --law zoh --out "$WORK/zoh-2kHz" >"$WORK/zoh-2kHz.stderr" 2>&1; then
    echo "behaviour.sh: reproduce --law zoh at 2 kHz ran; it must be refused" >&2
    exit 1
fi
[ ! -e "$WORK/zoh-2kHz" ] || { echo "behaviour.sh: the refused zoh run wrote $WORK/zoh-2kHz" >&2; exit 1; }

if [ "$MODE" = record ]; then
    rm -rf "$REC"
    mkdir -p "$REC"
    cp "$WORK"/*.summary.json "$WORK/digests.txt" "$REC/"
    cp "$WORK/zoh-2kHz.stderr" "$REC/zoh-2kHz.refusal.txt"
    echo "behaviour.sh: recorded ${#CASES[@]} cases in $REC"
    exit 0
fi
status=0
for c in "${CASES[@]}"; do
    name=${c%%|*}
    if ! diff -u "$REC/$name.summary.json" "$WORK/$name.summary.json"; then
        echo "behaviour.sh: $name: summary.json changed" >&2
        status=1
    fi
done
diff -u "$REC/digests.txt" "$WORK/digests.txt" || { echo "behaviour.sh: an output file changed" >&2; status=1; }
diff -u "$REC/zoh-2kHz.refusal.txt" "$WORK/zoh-2kHz.stderr" || { echo "behaviour.sh: the zoh refusal changed" >&2; status=1; }
[ $status -eq 0 ] && echo "behaviour.sh: ${#CASES[@]} cases and the zoh refusal as recorded"
exit $status
