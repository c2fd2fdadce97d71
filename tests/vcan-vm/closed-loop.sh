#!/bin/sh
# The closed loop over a real vcan with `flexstage sim` and `flexstage run` as two processes
# (POSIX sh; busybox sh in the test VM). See tests/vcan-vm/README.md.
#
#   closed-loop.sh loop               a short plan within its error bounds (missed cycles ≤ 5 %, ridden through)
#   closed-loop.sh silent-sensor      the sim falls silent: the run stops safely, says why, in time
#   closed-loop.sh silent-controller  the run is killed: the sim's watchdog ramps to rest, EMCY
#   closed-loop.sh latency            controller latency against a raw socket doing the same cycle
#   closed-loop.sh sweep              highest loop rate sustained without missed cycles (a table)
#   closed-loop.sh sdo                `flexstage sdo` against the sim: identity, a segmented read,
#                                     a write read back, a refusal with its abort code, and one
#                                     axis's CiA 402 state machine walked by controlword
#   closed-loop.sh attacks            forged frames mid-run (a reading racing the sim's, the
#                                     current command, an old one replayed, NMT stop, a disable by
#                                     SDO): each is an ID collision, the run stops and names it
#   closed-loop.sh traffic            the loop with and without random traffic on ids nobody owns
#                                     (cangen): both within the loop's bounds, no collision
#   closed-loop.sh canopen-master     python-canopen's RemoteNode as the sim's master (master_vs_sim.py)
#   closed-loop.sh canopen-slave      `flexstage sdo` against python-canopen's LocalNode (local_node.py)
#
# Needs flexstage, raw-cycle-bench and candump on PATH (and python3 with python-canopen for the
# canopen modes) and a vcan (default vcan1, switched to
# MTU 72 for the packed CAN FD layout when it is not). Exit 0 pass, 1 fail.
set -u

HERE=$(cd "$(dirname "$0")" && pwd)
IFACE=${FLEXSTAGE_CL_IFACE:-vcan1}
OUT=${FLEXSTAGE_CL_OUT:-/tmp/closed-loop}
# Loop rate of the closed-loop and fault runs, Hz, and the law's jerk density (the runtime's
# default 20 V²/s³ needs 1.75 kHz; 1e-4 is stable from 125 Hz to 16 kHz). 125 Hz: under
# emulation (TCG inside a VM, on a shared host) a process stalls for milliseconds now and
# then; at 250 Hz one or two of 126 cycles, at 500 Hz up to nine of 226, missed their reading.
RATE=${FLEXSTAGE_CL_RATE:-125}
JERK=${FLEXSTAGE_CL_JERK_PSD:-0.0001}
# Rate of the latency comparison (it needs samples, not a clean run), Hz; the readings its run
# may miss in a row and ride through (100 ms at 500 Hz; the most is 126, and the node's
# watchdog of 10 periods still stops a controller that stalls); and its attempts (one that
# measures fewer than a tenth of its cycles is repeated at half the rate).
LAT_RATE=${FLEXSTAGE_CL_LATENCY_RATE:-500}
LAT_MAX_MISSED=${FLEXSTAGE_CL_LATENCY_MAX_MISSED:-50}
LAT_ATTEMPTS=${FLEXSTAGE_CL_LATENCY_ATTEMPTS:-3}
# The sim's physics: per-axis PEAs, RK4 substeps of 20 µs (a quarter of the default's cost,
# within 6 nm of it): the default 5 µs takes ~0.7 s per simulated second under emulation, and
# coupled rapier does not keep real time there at all.
PHYSICS=${FLEXSTAGE_CL_PHYSICS:-uncoupled}
SIM_ARGS=${FLEXSTAGE_CL_SIM_ARGS:---rk4-substep 2e-5}
# The sim's readings: one packed CAN FD frame per SYNC (the layout flexstage run uses here);
# the python-canopen master sets it empty, for each axis's TPDO.
READINGS=--packed-readings
MOVE=$HERE/move_1s.toml
# Bounds of the closed-loop check, m: absolute, and against the same plan, rate, law and
# physics run in one process in simulated time (`flexstage demo`): at most 1.25 times its
# error plus 20 nm (moving) or 10 nm (at rest). At 125 Hz the law alone gives 250 nm and 14 nm.
MAX_MOVING_M=${FLEXSTAGE_CL_MAX_MOVING_M:-1e-6}
MAX_REST_M=${FLEXSTAGE_CL_MAX_REST_M:-100e-9}
# Attempts of the closed-loop check. The check judges behaviour: the run completes and its
# tool error stays within both bounds. A cycle whose reading missed its deadline (the emulated
# CPU stalled for milliseconds under host load) is ridden through with the command held, by
# design; an attempt may have up to MISSED_PERCENT % of its cycles missed. An attempt that
# fails is repeated; one must pass.
ATTEMPTS=${FLEXSTAGE_CL_ATTEMPTS:-3}
MISSED_PERCENT=${FLEXSTAGE_CL_MISSED_PERCENT:-5}
# The controller's tolerance of consecutive missed readings (its default).
MAX_MISSED=5
SWEEP_RATES=${FLEXSTAGE_CL_SWEEP_RATES:-125 250 500 1000 2000 4000 8000}
# Attempts a rate of the sweep gets (a host stall can spoil one run at any rate).
SWEEP_ATTEMPTS=${FLEXSTAGE_CL_SWEEP_ATTEMPTS:-2}

SIM="" DUMP="" RUN=""
say() { echo "closed-loop: $*"; }
fail() {
    echo "closed-loop: FAIL: $*"
    exit 1
}
cleanup() {
    for p in $RUN $SIM $DUMP; do kill -INT "$p" 2>/dev/null; done
    wait 2>/dev/null
}
trap cleanup EXIT

# json FILE KEY: the first value of "KEY" in FILE (numbers and booleans).
json() { grep -o "\"$2\": *[^,}]*" "$1" | head -n 1 | sed 's/^[^:]*: *//; s/"//g'; }
# field LINE KEY: the value of KEY=value in LINE.
field() { echo "$1" | tr ' ' '\n' | sed -n "s/^$2=//p" | head -n 1; }
# counters SUMMARY: shows the run's counters (for a failure).
counters() { sed -n '/"counters"/,/}/p' "$1" | tr -d ' \n'; echo; }
# missed_at DIR: the cycles whose readings were missed, from DIR/trace.csv.
missed_at() {
    awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "act_1_missed") c = i; next }
        c && $c != 0 { printf "%s%s", sep, $1; sep = " " } END { print "" }' "$1/trace.csv"
}
# le A B: whether number A <= number B.
le() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a + 0 <= b + 0) }'; }
# fmt SCALE X: X times SCALE, one decimal.
fmt() { awk -v s="$1" -v x="$2" 'BEGIN { printf "%.1f", s * x }'; }

fd_iface() {
    [ -e "/sys/class/net/$IFACE" ] || fail "no $IFACE (ip link add dev $IFACE type vcan)"
    if [ "$(cat "/sys/class/net/$IFACE/mtu")" != 72 ]; then
        ip link set dev "$IFACE" down
        ip link set dev "$IFACE" mtu 72 || echo 72 >"/sys/class/net/$IFACE/mtu"
        ip link set dev "$IFACE" up
    fi
    [ "$(cat "/sys/class/net/$IFACE/mtu")" = 72 ] || fail "$IFACE: cannot set MTU 72 (CAN FD)"
    mkdir -p "$OUT"
    warm_up
}

# warm_up: in the test VM only, once per boot. QEMU's TCG translates guest code the first time
# it runs, keyed by virtual address: the first cycles of a fresh process stall for 5-30 ms,
# past the stage's command watchdog. With address-space randomisation off, every flexstage
# process maps its code at the same addresses and reuses the translations of the ones
# before; one throwaway run translates the cycle code once.
warm_up() {
    [ -n "${FLEXSTAGE_VM_REPO:-}" ] || return 0
    [ ! -e "$OUT/.warm" ] || return 0
    echo 0 >/proc/sys/kernel/randomize_va_space
    say "warm-up (test VM only): ASLR off, one throwaway run"
    start_sim warm-up
    flexstage run --iface "$IFACE" --out "$OUT/warm-up" "$MOVE" --rate "$RATE" --jerk-psd "$JERK" \
        >"$OUT/warm-up.run" 2>&1
    say "  warm-up run: $(grep -m 1 '^run of' "$OUT/warm-up.run")"
    kill -INT "$SIM" 2>/dev/null
    wait "$SIM"
    SIM=""
    : >"$OUT/.warm"
}

# start_sim NAME ARGS...: flexstage sim in the background (output in $OUT/NAME.sim), once it is up.
start_sim() {
    name=$1
    shift
    : >"$OUT/$name.sim"
    # shellcheck disable=SC2086 # SIM_ARGS is a list of options
    # shellcheck disable=SC2086 # READINGS is an option or nothing
    flexstage sim --iface "$IFACE" --physics "$PHYSICS" $SIM_ARGS $READINGS "$@" >"$OUT/$name.sim" 2>&1 &
    SIM=$!
    i=0
    while ! grep -q 'Ctrl-C stops' "$OUT/$name.sim"; do
        kill -0 "$SIM" 2>/dev/null || { cat "$OUT/$name.sim"; fail "flexstage sim exited at start"; }
        i=$((i + 1))
        [ "$i" -lt 300 ] || fail "flexstage sim did not come up within 30 s"
        sleep 0.1
    done
}

# stop_sim NAME: Ctrl-C to the sim, which prints its counters; shows them.
stop_sim() {
    kill -INT "$SIM" 2>/dev/null
    wait "$SIM"
    sim_rc=$?
    SIM=""
    sed 's/^/  sim| /' "$OUT/$1.sim"
    [ "$sim_rc" -eq 0 ] || fail "flexstage sim exited with $sim_rc"
}

# start_dump NAME / stop_dump: candump -L capture (kernel timestamps) into $OUT/NAME.cap.
start_dump() {
    candump -L "$IFACE" >"$OUT/$1.cap" 2>/dev/null &
    DUMP=$!
    sleep 0.3
}
stop_dump() {
    kill -INT "$DUMP" 2>/dev/null
    wait "$DUMP"
    DUMP=""
}

# run_ctl NAME ARGS...: flexstage run into $OUT/NAME (output in $OUT/NAME.run, shown); its status.
run_ctl() {
    name=$1
    shift
    rm -rf "${OUT:?}/$name"
    flexstage run --iface "$IFACE" --out "$OUT/$name" "$@" >"$OUT/$name.run" 2>&1
    run_rc=$?
    sed 's/^/  run| /' "$OUT/$name.run"
    return "$run_rc"
}

# overruns NAME: the pacing overruns flexstage run printed.
overruns() {
    o=$(sed -n 's/^pacing: \([0-9]*\) cycles started.*/\1/p' "$OUT/$1.run")
    echo "${o:-0}"
}

# loop_within_bounds NAME: the closed loop, attempts NAME1, NAME2, ... until one completes within
# the bounds against the one-process reference (at most $ATTEMPTS); while $TRAFFIC is set, that
# command runs in the background during each attempt. Sets LOOP_MOVING to the passing attempt's
# moving tool error, m.
loop_within_bounds() {
    l_name=$1
    say "reference: the same plan, rate, law and physics in one process, simulated time (flexstage demo)"
    flexstage demo --plan "$MOVE" --rate "$RATE" --jerk-psd "$JERK" --physics "$PHYSICS" \
        --out "$OUT/demo" >"$OUT/demo.out" 2>&1 || { cat "$OUT/demo.out"; fail "flexstage demo failed"; }
    d=$OUT/demo/summary.json
    ref_moving=$(json "$d" tool_moving_max_abs_error_m)
    ref_rest=$(json "$d" tool_rest_max_abs_error_m)
    bound_moving=$(awk -v a="$ref_moving" -v m="$MAX_MOVING_M" 'BEGIN { b = 1.25 * a + 20e-9; print (b < m ? b : m) }')
    bound_rest=$(awk -v a="$ref_rest" -v m="$MAX_REST_M" 'BEGIN { b = 1.25 * a + 10e-9; print (b < m ? b : m) }')
    say "  in one process: tool error max moving $(fmt 1e9 "$ref_moving") nm, at rest $(fmt 1e9 "$ref_rest") nm; bounds $(fmt 1e9 "$bound_moving") nm and $(fmt 1e9 "$bound_rest") nm"
    say "closed loop: $(basename "$MOVE") at $RATE Hz, $PHYSICS physics, two processes on $IFACE"
    n=1
    while :; do
        start_sim "$l_name$n"
        traffic_pids=""
        if [ -n "${TRAFFIC:-}" ]; then
            for id in $TRAFFIC_IDS; do
                cangen "$IFACE" -I "$id" -L r -D r -g "$TRAFFIC_GAP_MS" >/dev/null 2>&1 &
                traffic_pids="$traffic_pids $!"
            done
        fi
        run_ctl "$l_name$n" "$MOVE" --rate "$RATE" --jerk-psd "$JERK"
        rc=$?
        if [ -n "$traffic_pids" ]; then
            # shellcheck disable=SC2086 # a list of pids
            kill $traffic_pids 2>/dev/null
            # shellcheck disable=SC2086
            wait $traffic_pids 2>/dev/null
        fi
        stop_sim "$l_name$n"
        s=$OUT/$l_name$n/summary.json
        [ -f "$s" ] || fail "no $s"
        missed=$(json "$s" missed_cycles)
        over=$(overruns "$l_name$n")
        moving=$(json "$s" tool_moving_max_abs_error_m)
        rest=$(json "$s" tool_rest_max_abs_error_m)
        say "attempt $n: $(json "$s" stop_reason); tool error max: moving $(fmt 1e9 "$moving") nm (bound $(fmt 1e9 "$bound_moving")), at rest $(fmt 1e9 "$rest") nm (bound $(fmt 1e9 "$bound_rest")); missed cycles $missed, pacing overruns $over; latency p50 $(fmt 1e6 "$(json "$s" latency_p50_s)") us, p99 $(fmt 1e6 "$(json "$s" latency_p99_s)") us"
        cycles=$(json "$s" planned_cycles)
        why=""
        [ "$rc" -eq 0 ] || why="flexstage run exited with $rc"
        [ -n "$why" ] || [ "$(json "$s" completed)" = true ] || why="the run did not complete: $(json "$s" stop_reason)"
        [ -n "$why" ] || le "$moving" "$bound_moving" || why="moving tool error $moving m > $bound_moving m"
        [ -n "$why" ] || le "$rest" "$bound_rest" || why="tool error at rest $rest m > $bound_rest m"
        [ -n "$why" ] || [ $((missed * 100)) -le $((cycles * MISSED_PERCENT)) ] ||
            why="$missed of $cycles cycles missed (more than $MISSED_PERCENT %)"
        if [ -z "$why" ]; then
            break
        fi
        counters "$s"
        say "missed at cycles: $(missed_at "$OUT/$l_name$n")"
        [ "$n" -lt "$ATTEMPTS" ] || fail "$ATTEMPTS attempts, none passed; the last: $why"
        say "attempt $n: $why: again"
        n=$((n + 1))
    done
    LOOP_MOVING=$moving
    LOOP_SUMMARY=$s
}

cmd_loop() {
    fd_iface
    loop_within_bounds loop
    say "PASS (attempt $n; $missed of $cycles cycles missed, each ridden through)"
}

# Other devices' traffic: random lengths and data on ids neither side owns, each one frame per
# TRAFFIC_GAP_MS ms. 0x1C1 (a fifth axis's TPDO: the stage has three) and 0x741 (node 65's
# heartbeat) pass the sim's receive filters; 0x123 and 0x7A0 are no protocol id.
TRAFFIC_IDS="1C1 741 123 7A0"
TRAFFIC_GAP_MS=${FLEXSTAGE_CL_TRAFFIC_GAP_MS:-2}

cmd_traffic() {
    fd_iface
    say "the closed loop with and without other devices' traffic (cangen on $TRAFFIC_IDS, one frame each per $TRAFFIC_GAP_MS ms)"
    TRAFFIC=""
    loop_within_bounds quiet
    quiet=$LOOP_MOVING
    TRAFFIC=1
    loop_within_bounds traffic
    ignored=$(json "$LOOP_SUMMARY" ignored_frames)
    malformed=$(json "$LOOP_SUMMARY" malformed_frames)
    collisions=$(json "$LOOP_SUMMARY" id_collisions)
    [ "$collisions" = 0 ] || fail "$collisions ID collisions counted for traffic on ids nobody owns"
    [ $((ignored + malformed)) -gt 0 ] || fail "the controller saw none of the traffic (ignored $ignored, malformed $malformed)"
    say "PASS: under traffic the controller ignored $ignored and dropped $malformed malformed frames, no ID collision; moving tool error $(fmt 1e9 "$LOOP_MOVING") nm against $(fmt 1e9 "$quiet") nm without ($(awk -v a="$LOOP_MOVING" -v b="$quiet" 'BEGIN { printf "%.3f", a / b }') x); both within the loop's bounds"
}

cmd_silent_sensor() {
    fd_iface
    n=60
    say "sensor silence: the sim sends nothing from SYNC $n on; the run must stop within $((MAX_MISSED + 1)) cycles"
    k=1
    while :; do
        start_sim silent --silent-after "$n"
        run_ctl silent "$MOVE" --rate "$RATE" --jerk-psd "$JERK" --max-missed "$MAX_MISSED"
        rc=$?
        stop_sim silent
        [ "$rc" -ne 0 ] || fail "flexstage run exited 0 although the sensors fell silent"
        grep -q 'run stopped safely: sensor silence' "$OUT/silent.run" || fail "the run's error does not name sensor silence"
        s=$OUT/silent/summary.json
        [ -f "$s" ] || fail "no $s (the record must be written on a stop too)"
        grep -q '"stop_reason": "sensor silence' "$s" || fail "summary stop_reason: $(json "$s" stop_reason)"
        cycles=$(json "$s" cycles)
        say "attempt $k: run exit $rc; stopped after $cycles SYNCs (the sim silent from SYNC $n)"
        [ "$cycles" -le $((n + MAX_MISSED + 1)) ] || fail "stopped after $cycles cycles, expected $((n + 1))..$((n + MAX_MISSED + 1))"
        [ "$cycles" -le "$n" ] || break
        # stopped before the sim fell silent: a host stall longer than the ride-through (the
        # emulated CPU) silenced the sensors for real; it must have named them, as it did
        counters "$s"
        [ "$k" -lt "$ATTEMPTS" ] || fail "$ATTEMPTS attempts stopped before SYNC $n; the last after $cycles cycles"
        say "attempt $k: stopped after $cycles cycles, before the silence (a host stall): again"
        k=$((k + 1))
    done
    grep -Eq 'suppressed' "$OUT/silent.sim" || fail "the sim printed no counters"
    say "PASS (attempt $k)"
}

# run_until_commanding NAME: flexstage run in the background ($RUN), into $OUT/NAME, returning
# once the capture $OUT/NAME.cap holds its first command frame.
run_until_commanding() {
    flexstage run --iface "$IFACE" --out "$OUT/$1" "$MOVE" --rate "$RATE" --jerk-psd "$JERK" >"$OUT/$1.run" 2>&1 &
    RUN=$!
    i=0
    until grep -q " 441##" "$OUT/$1.cap"; do
        kill -0 "$RUN" 2>/dev/null || { cat "$OUT/$1.run"; fail "flexstage run ended before any command"; }
        i=$((i + 1))
        [ "$i" -lt 600 ] || fail "no command frame within 60 s"
        sleep 0.1
    done
}

cmd_silent_controller() {
    fd_iface
    say "controller silence: flexstage run is killed (SIGKILL) mid-plan; the sim's watchdog must trip"
    start_dump killed
    start_sim killed
    run_until_commanding killed
    sleep 0.3
    kill -KILL "$RUN"
    wait "$RUN"
    RUN=""
    sleep 1
    stop_sim killed
    stop_dump
    o=$OUT/killed.sim
    trips=$(sed -n 's/.*watchdog trips \([0-9]*\).*/\1/p' "$o")
    emcy=$(sed -n 's#^heartbeats / EMCY / SDO [0-9]* / \([0-9]*\) /.*#\1#p' "$o")
    [ "${trips:-0}" -ge 1 ] || fail "the sim's watchdog did not trip (watchdog trips ${trips:-?})"
    [ "${emcy:-0}" -ge 1 ] || fail "the sim sent no EMCY"
    grep -q 'final state pre-operational' "$o" || fail "the sim did not end in pre-operational (its default error behaviour, 0x1029:01 = 0)"
    # outputs [a, b, c] V (rest [x, y, z] V): every output at its rest voltage
    sed -n 's/.*outputs \[\([^]]*\)\] V (rest \[\([^]]*\)\] V).*/\1 \2/p' "$o" | tr -d ',' |
        awk '{ n = NF / 2; if (n < 1) exit 1; for (i = 1; i <= n; i++) { d = $i - $(i + n); if (d < 0) d = -d; if (d > 0.01) exit 1 } }' ||
        fail "outputs not at rest: $(grep 'outputs' "$o")"
    c=$OUT/killed.cap
    grep -q ' 081#01FF' "$c" || fail "no EMCY COMMAND_WATCHDOG (081#01FF...) in the capture"
    say "capture: last command and the EMCY: $(grep ' 441##' "$c" | tail -n 1 | cut -d' ' -f1) $(grep ' 081#01FF' "$c" | head -n 1)"
    gap=$(awk '/ 441##/ { gsub(/[()]/, "", $1); last = $1 } / 081#01FF/ && !e { gsub(/[()]/, "", $1); e = $1 } END { if (last && e) printf "%.1f", (e - last) * 1e3 }' "$c")
    say "watchdog tripped $gap ms after the last command (watchdog 10 periods = $(fmt 1e4 "$(awk -v r="$RATE" 'BEGIN { print 1 / r }')") ms); outputs ramped to rest"
    [ -n "$gap" ] || fail "EMCY before any command?"
    say "PASS"
}

# raw_round N CYCLES: the raw socket cycle against the running sim, captured into $OUT/rawN.cap.
raw_round() {
    start_dump "raw$1"
    raw-cycle-bench respond --iface "$IFACE" --rate "$rate" --cycles "$2" >"$OUT/raw$1.out" 2>&1
    raw_rc=$?
    stop_dump
    sed 's/^/  raw| /' "$OUT/raw$1.out"
    [ "$raw_rc" -eq 0 ] || why="raw-cycle-bench respond (round $1) exited with $raw_rc"
}

cmd_latency() {
    fd_iface
    rate=$LAT_RATE
    n=1
    while :; do
        cycles=$(awk -v r="$rate" 'BEGIN { printf "%d", r * 1.1 + 1 }')
        half=$((cycles / 2))
        # a broken measurement: fewer than a tenth of the cycles (or 20) measured in a run
        min=$((half / 10))
        [ "$min" -ge 20 ] || min=20
        say "attempt $n: latency at $rate Hz against one sim: raw socket cycle ($half cycles), flexstage run ($(basename "$MOVE"), $cycles cycles, up to $LAT_MAX_MISSED missed readings ridden through), raw again ($half)"
        why=""
        start_sim "latency$n" --start-operational
        raw_round 1 "$half"
        start_dump ctl
        run_ctl latency "$MOVE" --rate "$rate" --jerk-psd "$JERK" --max-missed "$LAT_MAX_MISSED"
        rc=$?
        stop_dump
        raw_round 2 "$half"
        stop_sim "latency$n"
        s=$OUT/latency/summary.json
        [ -f "$s" ] || fail "flexstage run exited with $rc and wrote no summary"
        # a run stopped early by the host's stalls still measured its cycles
        [ "$rc" -eq 0 ] || say "flexstage run exited with $rc ($(json "$s" stop_reason)); measuring its $(json "$s" cycles) cycles"
        wr=$(raw-cycle-bench wire "$OUT/raw1.cap" "$OUT/raw2.cap" 2>&1) || [ -n "$why" ] || why="raw captures: $wr"
        wc=$(raw-cycle-bench wire "$OUT/ctl.cap" 2>&1) || [ -n "$why" ] || why="controller capture: $wc"
        echo "  raw captures:       $wr"
        echo "  controller capture: $wc"
        raw1=$(grep '^raw-self ' "$OUT/raw1.out")
        raw2=$(grep '^raw-self ' "$OUT/raw2.out")
        for k in "$(field "$wr" pairs)" "$(field "$wc" pairs)" "$(field "$raw1" n)" "$(field "$raw2" n)"; do
            [ -n "$why" ] || [ "${k:-0}" -ge "$min" ] || why="only ${k:-0} cycles measured in one of the runs (fewer than $min)"
        done
        [ -n "$why" ] || break
        # the host stalled the emulated CPU for longer than the ride-through (or the node's
        # watchdog): measure again at half the rate
        [ "$n" -lt "$LAT_ATTEMPTS" ] || fail "$LAT_ATTEMPTS attempts, none measured enough cycles; the last: $why"
        rate=$((rate / 2))
        say "attempt $n: $why: again at $rate Hz"
        n=$((n + 1))
    done
    c50=$(fmt 1e6 "$(json "$s" latency_p50_s)")
    c99=$(fmt 1e6 "$(json "$s" latency_p99_s)")
    # the raw self-timed figures: the mean of the two rounds, before and after
    r50=$(awk -v a="$(field "$raw1" p50_us)" -v b="$(field "$raw2" p50_us)" 'BEGIN { printf "%.1f", (a + b) / 2 }')
    r99=$(awk -v a="$(field "$raw1" p99_us)" -v b="$(field "$raw2" p99_us)" 'BEGIN { printf "%.1f", (a + b) / 2 }')
    for v in "$c50" "$r50" "$(field "$wr" p50_us)" "$(field "$wc" p50_us)"; do
        awk -v v="$v" 'BEGIN { exit !(v + 0 > 0) }' || fail "a latency of $v us: the measurement is broken"
    done
    awk -v c50="$c50" -v c99="$c99" -v r50="$r50" -v r99="$r99" \
        -v wc50="$(field "$wc" p50_us)" -v wc99="$(field "$wc" p99_us)" \
        -v wr50="$(field "$wr" p50_us)" -v wr99="$(field "$wr" p99_us)" -v rate="$rate" 'BEGIN {
        printf "latency at %d Hz, one sim, one boot (emulated: compare ratios)           p50 us    p99 us\n", rate
        printf "  reading frame -> command frame, on the bus (candump kernel timestamps)\n"
        printf "    flexstage run                                              %8.1f  %8.1f\n", wc50, wc99
        printf "    raw socket cycle (both rounds)                             %8.1f  %8.1f\n", wr50, wr99
        printf "    ratio                                                      %7.2fx  %7.2fx\n", wc50 / wr50, wc99 / wr99
        printf "  read returned -> command written (self-timed, monotonic clock)\n"
        printf "    flexstage run (summary.json latency_p50_s, _p99_s)         %8.1f  %8.1f\n", c50, c99
        printf "    raw socket cycle (mean of both rounds)                     %8.1f  %8.1f\n", r50, r99
        printf "    ratio                                                      %7.2fx  %7.2fx\n", c50 / r50, c99 / r99
        printf "goal <= 1.3x (p50, on the bus): %s\n", (wc50 / wr50 <= 1.3 ? "met" : "NOT met")
    }'
    say "PASS (attempt $n; the ratio is reported, not enforced)"
}

# sweep_step RATE NAME: one run of the sweep at RATE, a fresh sim; sets result, missed, late,
# over and s (the summary), appends a table row.
sweep_step() {
    start_sim "$2"
    run_ctl "$2" "$MOVE" --rate "$1" --jerk-psd "$JERK" --bitrate 1e9 --fd-data-bitrate 1e9
    rc=$?
    stop_sim "$2"
    s=$OUT/$2/summary.json
    if grep -q 'refused before motion' "$OUT/$2.run" || [ ! -f "$s" ]; then
        cat "$table"
        fail "the $1 Hz step was refused or wrote no summary: the sweep itself is broken"
    fi
    missed=$(json "$s" missed_cycles)
    late=$(json "$s" late_readings)
    over=$(overruns "$2")
    result=ok
    if [ "$rc" -ne 0 ]; then
        result=stopped
    elif [ "$missed" != 0 ] || [ "$over" != 0 ]; then
        result=missed
    fi
    worst=$(sed -n 's/^pacing: .*(worst \([0-9.]*\) µs).*/\1/p' "$OUT/$2.run")
    printf '%8s %3s  %-8s %7s %7s %6s %9s %9s %9s %9s %9s\n' "$1" "$3" "$result" "$(json "$s" cycles)" \
        "$missed" "$late" "$over" "${worst:--}" "$(fmt 1e6 "$(json "$s" latency_p50_s)")" \
        "$(fmt 1e6 "$(json "$s" latency_p99_s)")" "$(fmt 1e9 "$(json "$s" tool_moving_max_abs_error_m)")" >>"$table"
}

cmd_sweep() {
    fd_iface
    say "rate sweep: $(basename "$MOVE"), --jerk-psd $JERK, --bitrate 1e9 --fd-data-bitrate 1e9 (vcan has no bit rate), $PHYSICS physics; up to $SWEEP_ATTEMPTS attempts a rate"
    table=$OUT/sweep.table
    printf '%8s %3s  %-8s %7s %7s %6s %9s %9s %9s %9s %9s\n' rate try result cycles missed late overruns \
        "worst us" "p50 us" "p99 us" "move nm" >"$table"
    best=""
    why=""
    for r in $SWEEP_RATES; do
        a=1
        while :; do
            sweep_step "$r" "sweep-$r-$a" "$a"
            if [ "$result" = ok ] || [ "$a" -ge "$SWEEP_ATTEMPTS" ]; then
                break
            fi
            a=$((a + 1))
        done
        if [ "$result" != ok ]; then
            why="at $r Hz (period $(fmt 1e6 "$(awk -v r="$r" 'BEGIN { print 1 / r }')") us, readings due by 0.8 of it): $(json "$s" stop_reason); missed $missed, late $late, overruns $over"
            break
        fi
        best=$r
    done
    echo "late: readings after 0.8 of the period (the node's answer or the wake-up was late); overruns: cycles"
    echo "started over a period late (worst: the latest start, us); p50/p99: the controller's latency"
    cat "$table"
    if [ -z "$why" ]; then
        say "every rate sustained, up to $best Hz (the list's highest)"
    elif [ -n "$best" ]; then
        say "highest rate sustained without missed cycles or overruns: $best Hz; first failure $why"
    else
        say "no rate of the list sustained without missed cycles or overruns; first failure $why"
    fi
    say "PASS (the sweep reports; it fails only when a step is refused or writes no record)"
}

# expect_sdo WANT ARGS...: `flexstage sdo --iface SDO_IFACE --node SDO_NODE --timeout
# SDO_TIMEOUT ARGS` (IFACE, node 1 and 1 s by default), whose output (stdout and stderr) must contain WANT; it must exit
# non-zero when WANT is an abort ("SDO abort ..."), zero otherwise.
SDO_CHECKS=0
expect_sdo() {
    want=$1
    shift
    got=$(flexstage sdo --iface "${SDO_IFACE:-$IFACE}" --node "${SDO_NODE:-1}" --timeout "${SDO_TIMEOUT:-1}" "$@" 2>&1)
    sdo_rc=$?
    say "  sdo $*: $got"
    case $got in
    *"$want"*) ;;
    *) fail "flexstage sdo $*: expected \"$want\"" ;;
    esac
    case $want in
    "SDO abort"*) [ "$sdo_rc" -ne 0 ] || fail "flexstage sdo $*: exit 0 after an abort" ;;
    *) [ "$sdo_rc" -eq 0 ] || fail "flexstage sdo $*: exit $sdo_rc" ;;
    esac
    SDO_CHECKS=$((SDO_CHECKS + 1))
}

cmd_sdo() {
    fd_iface
    start_sim sdo
    # Identity and names (CiA 301 0x1018, 0x1008: 20 bytes, a segmented upload).
    expect_sdo "= 1179845010 (0x46530192)" read 0x1018:02
    expect_sdo '= "flexstage stage node"' read 0x1008:00
    # The configuration objects the controller writes, with the sim's defaults.
    expect_sdo "Loop rate = 2000 (0x000007D0) [Hz]" read 0x5000:00
    expect_sdo ":= 250 (0x00FA)" write 0x1017:00 250
    expect_sdo "= 250 (0x00FA) [ms]" read 0x1017:00
    # Refusals name the object, the abort code and its meaning.
    expect_sdo "SDO abort 0x06010002 on 0x6041:00: attempt to write a read only object" write 0x6041:00 0
    expect_sdo "SDO abort 0x06020000 on 0x1002:00: object does not exist" read 0x1002:00 --type u32
    expect_sdo "SDO abort 0x06090032 on 0x5000:00" write 0x5000:00 0
    # CiA 402 on axis 1 (0x6840/0x6841) in pre-operational: Switch on disabled, Shutdown (2),
    # Switch on (3); Enable operation is refused until NMT operational.
    expect_sdo "= 1632 (0x0660)" read 0x6841:00
    expect_sdo ":= 6 (0x0006)" write 0x6840:00 6
    expect_sdo "= 1569 (0x0621)" read 0x6841:00
    expect_sdo ":= 7 (0x0007)" write 0x6840:00 7
    expect_sdo "= 1571 (0x0623)" read 0x6841:00
    expect_sdo "SDO abort 0x08000022 on 0x6840:00" write 0x6840:00 15
    stop_sim sdo
    say "PASS: $SDO_CHECKS SDO transfers checked against flexstage sim"
}

# attack NAME EXPECT INJECT...: a closed loop attacked mid-run: once the run commands, INJECT (a
# command or function, its output in $OUT/NAME.inject) sends the forged frame. The run must stop
# safely and its stop reason name EXPECT (the cause, not a symptom).
attack() {
    a_name=$1 a_expect=$2
    shift 2
    start_dump "$a_name"
    start_sim "$a_name"
    run_until_commanding "$a_name"
    sleep 0.2
    "$@" >"$OUT/$a_name.inject" 2>&1 || { cat "$OUT/$a_name.inject"; fail "$a_name: the injection failed"; }
    wait "$RUN"
    a_rc=$?
    RUN=""
    stop_dump
    stop_sim "$a_name"
    sed 's/^/  run| /' "$OUT/$a_name.run"
    [ "$a_rc" -ne 0 ] || fail "$a_name: flexstage run exited 0 under the attack"
    a_summary=$OUT/$a_name/summary.json
    [ -f "$a_summary" ] || fail "$a_name: no $a_summary"
    a_reason=$(sed -n 's/^ *"stop_reason": "\(.*\)",$/\1/p' "$a_summary")
    echo "$a_reason" | grep -qF "$a_expect" || fail "$a_name: the stop reason \"$a_reason\" does not name $a_expect"
    ATTACKS=$((ATTACKS + 1))
    say "PASS: $a_name: stopped after $(json "$a_summary" cycles) of $(json "$a_summary" planned_cycles) cycles: $a_reason"
}

# resend NAME FIRST|LAST ID: sends again the first or last CAN FD frame on ID that $OUT/NAME.cap
# holds.
resend() {
    if [ "$2" = FIRST ]; then pick="head -n 1"; else pick="tail -n 1"; fi
    r_frame=$(grep " $3##" "$OUT/$1.cap" | $pick | sed 's/.* //')
    [ -n "$r_frame" ] || { echo "no frame on $3 captured"; return 1; }
    echo "cansend $IFACE $r_frame"
    cansend "$IFACE" "$r_frame"
}

cmd_attacks() {
    fd_iface
    ATTACKS=0
    say "attacks on a running closed loop, each detected as an ID collision: the run stops safely and names it"
    # 1. A reading racing the sim's: the sim's own latest packed reading, sent by another. The
    #    node sees a frame on its transmit id, latches its axes and reports EMCY 0x8150.
    attack forged-reading "EMCY 0x8150 (CAN-ID collision) on node: node 1 received a frame on 0x3C1 (PACKED_READINGS of node 1)" \
        resend forged-reading LAST 3C1
    # 2. The controller's latest command (the current sequence, or one behind), sent again.
    attack forged-command "ID collision: a frame on 0x441 (PACKED_COMMANDS of node 1)" \
        resend forged-command LAST 441
    # 3. The run's first command, replayed.
    attack replayed-command "ID collision: a frame on 0x441 (PACKED_COMMANDS of node 1)" \
        resend replayed-command FIRST 441
    # 4. NMT stop of node 1 from another master.
    attack forged-nmt-stop "ID collision: a frame on 0x000 (NMT)" cansend "$IFACE" 000#0201
    # 5. Another master writes controlword 0 (Disable voltage) to axis 0 by SDO.
    attack forged-disable "ID collision: a frame on 0x601 (SDO_REQUEST of node 1)" \
        flexstage sdo --iface "$IFACE" --node 1 write 0x6040:00 0
    say "PASS: $ATTACKS attacks detected as ID collisions, each run stopped safely with the collision as its reason"
}

# The repository (data entries of the VM) and the node's EDS, for python-canopen.
REPO=$(cd "$HERE/../.." && pwd)
EDS=$REPO/can-driver/flexstage.eds
CANOPEN=$REPO/tests/canopen

# sim_sdo_frames NAME: the SDO frames the sim sent, from its counters at exit.
sim_sdo_frames() { sed -n 's#^heartbeats / EMCY / SDO [0-9]* / [0-9]* / \([0-9]*\);.*#\1#p' "$OUT/$1.sim"; }

cmd_canopen_master() {
    fd_iface
    say "python-canopen's RemoteNode of $(basename "$EDS") as the master of flexstage sim (node 1, $IFACE)"
    # the readings as each axis's TPDO (a CANopen master knows no packed frame)
    READINGS=""
    start_sim canopen-master
    python3 -u "$CANOPEN/master_vs_sim.py" --iface "$IFACE" --node 1 --eds "$EDS" >"$OUT/canopen-master.out" 2>&1
    rc=$?
    stop_sim canopen-master
    sed 's/^/  py| /' "$OUT/canopen-master.out"
    [ "$rc" -eq 0 ] || fail "master_vs_sim.py exited with $rc"
    line=$(grep '^python-canopen: [0-9]* SDO transfers' "$OUT/canopen-master.out")
    [ -n "$line" ] || fail "master_vs_sim.py printed no counts"
    # every SDO frame the node sent (its own count) reached python-canopen, and no other
    py_frames=$(echo "$line" | sed -n 's/.*; \([0-9]*\) SDO frames from the node.*/\1/p')
    [ -n "$py_frames" ] && [ "$py_frames" = "$(sim_sdo_frames canopen-master)" ] ||
        fail "the sim sent $(sim_sdo_frames canopen-master) SDO frames, python-canopen saw $py_frames"
    say "PASS: $line; the sim counted the same SDO frames"
}

cmd_canopen_slave() {
    iface=vcan0
    node=5
    out=$OUT/canopen-slave.out
    mkdir -p "$OUT"
    say "flexstage sdo against python-canopen's LocalNode of $(basename "$EDS") (node $node, $iface)"
    python3 "$CANOPEN/local_node.py" --iface "$iface" --node "$node" --eds "$EDS" >"$out" 2>&1 &
    SIM=$!
    i=0
    until grep -q '^local_node: ready' "$out"; do
        kill -0 "$SIM" 2>/dev/null || { cat "$out"; fail "local_node.py exited at start"; }
        i=$((i + 1))
        [ "$i" -lt 600 ] || fail "local_node.py did not come up within 60 s"
        sleep 0.1
    done
    # python under emulation answers slower than the sim: 5 s a frame
    SDO_IFACE=$iface SDO_NODE=$node SDO_TIMEOUT=5
    slave_transfers
    kill -TERM "$SIM"
    wait "$SIM"
    py_rc=$?
    SIM=""
    sed 's/^/  py| /' "$out"
    [ "$py_rc" -eq 0 ] || fail "local_node.py exited with $py_rc"
    # what the LocalNode stored, as it received it (little-endian, by hand)
    for w in "0x1400:02 <- 0A" "0x6066:00 <- F401" "0x1006:00 <- E8030000" "0x2002:01 <- 00D3CEFE" \
        "0x6060:00 <- FF" "0x2010:01 <- $F64_0005"; do
        grep -q "^local_node: $w\$" "$out" || fail "the LocalNode did not store $w"
    done
    served=$(sed -n 's/^local_node: \([0-9]*\) transfers served$/\1/p' "$out")
    [ "$served" = "$SDO_CHECKS" ] || fail "flexstage sdo ran $SDO_CHECKS transfers, the LocalNode served ${served:-?}"
    say "PASS: $SDO_CHECKS SDO transfers of flexstage sdo against python-canopen's LocalNode, each served once"
}

# 0.0005 as REAL64 (IEEE 754 binary64, little-endian): 0x3F40624DD2F1A9FC.
F64_0005=FCA9F1D24D62403F

# slave_transfers: every `flexstage sdo` transfer of the canopen-slave test (EDS defaults;
# values and bytes by hand; abort codes as python-canopen's SDO server answers, CiA 301 Table 22).
slave_transfers() {
    # expedited uploads: UNSIGNED32, UNSIGNED8, UNSIGNED16, INTEGER32 (the EDS's defaults)
    expect_sdo "= 1179845010 (0x46530192)" read 0x1018:02
    expect_sdo "= 1 (0x01)" read 0x1400:02
    expect_sdo "= 100 (0x0064) [ms]" read 0x1017:00
    expect_sdo "= -500000000" read 0x2002:01
    # expedited downloads, each read back: u8, u16, u32, i32, i8
    expect_sdo ":= 10 (0x0A)" write 0x1400:02 10
    expect_sdo "= 10 (0x0A)" read 0x1400:02
    expect_sdo ":= 500 (0x01F4)" write 0x6066:00 500
    expect_sdo "= 500 (0x01F4)" read 0x6066:00
    expect_sdo ":= 1000 (0x000003E8)" write 0x1006:00 1000
    expect_sdo "= 1000 (0x000003E8)" read 0x1006:00
    expect_sdo ":= -20000000" write 0x2002:01 -20000000
    expect_sdo "= -20000000" read 0x2002:01
    expect_sdo ":= -1" write 0x6060:00 -1
    expect_sdo "= -1" read 0x6060:00
    # segmented upload: the device name, 20 bytes; a segmented download (8 bytes, REAL64)
    # read back by a segmented upload
    expect_sdo '= "flexstage stage node"' read 0x1008:00
    expect_sdo ":= 0.0005" write 0x2010:01 0.0005
    expect_sdo "= 0.0005" read 0x2010:01
    # aborts: no object, no sub-index, a read-only object (expedited, and segmented: the
    # LocalNode answers after the last segment), 4 bytes to an UNSIGNED16 and 1 byte to an
    # UNSIGNED32 (python-canopen answers both with 0x06070010, not 0x06070012 / 0x06070013)
    expect_sdo "SDO abort 0x06020000 on 0x1002:00: object does not exist" read 0x1002:00 --type u32
    expect_sdo "SDO abort 0x06090011 on 0x1018:05: sub-index does not exist" read 0x1018:05 --type u32
    expect_sdo "SDO abort 0x06010002 on 0x1018:01: attempt to write a read only object" write 0x1018:01 5
    expect_sdo "SDO abort 0x06010002 on 0x1009:00: attempt to write a read only object" write 0x1009:00 "new hardware"
    expect_sdo "SDO abort 0x06070010 on 0x6066:00: data type does not match, length of service parameter does not match" \
        write 0x6066:00 500 --type u32
    expect_sdo "SDO abort 0x06070010 on 0x1006:00: data type does not match, length of service parameter does not match" \
        write 0x1006:00 5 --type u8
    # the values refused were not stored
    expect_sdo "= 500 (0x01F4)" read 0x6066:00
    expect_sdo "= 1000 (0x000003E8)" read 0x1006:00
}

case ${1:-} in
loop) cmd_loop ;;
attacks) cmd_attacks ;;
traffic) cmd_traffic ;;
sdo) cmd_sdo ;;
canopen-master) cmd_canopen_master ;;
canopen-slave) cmd_canopen_slave ;;
silent-sensor) cmd_silent_sensor ;;
silent-controller) cmd_silent_controller ;;
latency) cmd_latency ;;
sweep) cmd_sweep ;;
*)
    echo "usage: $0 loop|silent-sensor|silent-controller|latency|sweep|sdo|attacks|traffic|canopen-master|canopen-slave" >&2
    exit 2
    ;;
esac
