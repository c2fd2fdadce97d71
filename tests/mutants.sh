#!/usr/bin/env bash
# Mutation testing of the safety-critical modules with cargo-mutants.
#
#   bash tests/mutants.sh --full            every module below (slow: see README "Mutation testing")
#   bash tests/mutants.sh --changed [BASE]  only modules whose file changed since BASE
#                                           (default: the last tag, else HEAD~20)
#   bash tests/mutants.sh --sample N [K]    shard K (default 0) of N of every module's mutants
#                                           (round-robin over cargo-mutants' sorted list: a fixed,
#                                           reproducible selection of about 1/N of them)
#   bash tests/mutants.sh --list            count the mutants per module, run nothing
#   bash tests/mutants.sh --report          only gather the existing mutants.out/<module>/ into
#                                           the summary (after runs of single modules)
#   ... --only NAME[,NAME]                  restrict any mode to the named modules
#
# Always `--in-place` (one job): a copied tree would rebuild every dependency per run. The run
# mutates the working tree, so do not edit or build the sources while it runs. cargo-mutants
# restores each file after each mutant; after an interrupted run check `git diff`.
#
# Output: mutants.out/<module>/ (cargo-mutants' own output: outcomes.json, caught.txt,
# missed.txt, unviable.txt, timeout.txt, logs) and the summary mutants.out/mutants-report.md,
# which is printed at the end; a sample writes to mutants.out/sample-K-of-N/ instead.
#
# Known survivors: tests/mutants-survivors.txt gives each mutant the tests do not catch a
# line, `FILE: DESCRIPTION | why: REASON` (the mutant as cargo-mutants names it, without its
# line:column, so the entry survives edits above it): `why:` for a mutant that cannot change
# behaviour, `open:` for one that can, with the test that will catch it. A listed survivor is
# reported with its reason; any other survivor is new. Timeouts (a mutant that makes a test
# hang) are listed apart.
# Exit status: 0 if no new survivor, 2 otherwise, 1 on a setup error.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

MODE=full
BASE=""
SHARDS=1
SHARD_K=0
ONLY=""
while [ $# -gt 0 ]; do
    case $1 in
    --full) MODE=full ;;
    --list) MODE=list ;;
    --report) MODE=report ;;
    --changed)
        MODE=changed
        if [ $# -gt 1 ] && [[ $2 != --* ]]; then BASE=$2; shift; fi
        ;;
    --sample)
        MODE=sample
        SHARDS=${2:?--sample needs N}
        shift
        if [ $# -gt 1 ] && [[ $2 =~ ^[0-9]+$ ]]; then SHARD_K=$2; shift; fi
        ;;
    --only) ONLY=${2:?--only needs a module name}; shift ;;
    -h | --help) sed -n '2,/^set -euo/{/^#/s/^# \{0,1\}//p}' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "mutants.sh: unknown argument $1" >&2; exit 1 ;;
    esac
    shift
done

# The version the report and tests/mutants-survivors.txt were made with: another version
# makes other mutants.
MUTANTS_VERSION=27.1.0
if [ "$(cargo mutants --version 2>/dev/null | awk '{print $2}')" != "$MUTANTS_VERSION" ]; then
    echo "installing cargo-mutants $MUTANTS_VERSION (cargo install --locked)"
    cargo install --locked "cargo-mutants@$MUTANTS_VERSION"
fi

# Exclusions for every module, each with its reason (also in .cargo/mutants.toml, so a manual
# `cargo mutants` run skips the same):
COMMON_EXCLUDES=(
    # Display / Debug impls only format text; the tests that matter check the field values,
    # and a test pinning every word of a message would block improving the message.
    'impl .*Display for'
    'impl .*Debug for'
    # Helpers inside `#[cfg(all(test, ...))]` test modules, which cargo-mutants takes for
    # product code (it skips only a bare `#[cfg(test)]`).
    '(replace|in) tests::'
)
# Benchmarks (benches/), binaries (src/bin/, src/main.rs, src/cli/) and plotting (plot/) are
# not in the module list below at all: they are not safety checks, and their mutants would
# only measure how much of the CLI the integration tests drive.

# Modules, in priority order: name | crate | files (space-separated) | extra exclude-re ('' for none; ';'-separated)
# | test selection ('' = all of the crate's targets). The selection is passed with --cargo-arg to
# the build as well as to the test run, so a mutant rebuilds only the test binaries that cover
# its file (manipulator has ~25; building them all costs ~30 s per mutant).
MODULES=(
    # axis-control: the law and its stability check. All its tests take ~1 s: run them all.
    "ac-sampled|axis-control|axis-control/src/sampled.rs||"
    "ac-stability|axis-control|axis-control/src/stability.rs||"
    "ac-output|axis-control|axis-control/src/output.rs||"
    "ac-paper|axis-control|axis-control/src/paper.rs||"
    "ac-config|axis-control|axis-control/src/config.rs||"
    # error.rs: the validation helpers (finite, positive, ...). ConfigError::kind only
    # classifies an error for its message.
    "ac-error|axis-control|axis-control/src/error.rs|ConfigError::kind|"
    # The CiA 402 drive state machine: its own test binary checks every controlword in every state.
    "ac-drive-state|axis-control|$(echo axis-control/src/drive_state/*.rs)||--test=drive_state"
    # can-driver: the codec and the sequence tracker. The vcan tests need a vcan interface
    # (skipped without one) and time the bus: only the unit tests, the DBC, fuzz and rule tests.
    # FaultCode::name is log text: it names an EMCY code in messages and `monitor` output
    # (the codes themselves are constants the DBC test checks).
    # The protocol, one file per message family (protocol/mod.rs: the dispatch).
    "cd-protocol|can-driver|$(echo can-driver/src/protocol/*.rs)|FaultCode::name|--lib --test=dbc_agreement --test=decode_fuzz --test=codec_checks"
    "cd-sequence|can-driver|can-driver/src/sequence.rs||--lib --test=sequence_rules --test=dbc_agreement"
    # The CAN-ID allocation (which kind, node and axis an id is: a wrong answer misroutes a
    # command or a reading), the receive filters that pass a node's ids, and the ids each peer
    # owns (a wrong answer misses an ID collision or stops a run for none).
    "cd-ids|can-driver|can-driver/src/ids.rs can-driver/src/frame.rs can-driver/src/collision.rs||--lib --test=codec_checks --test=dbc_agreement --test=decode_fuzz --test=pdo_defaults"
    # CANopen: the SDO codec, server and client (abort codes, toggles, lengths), and the
    # object store's write rules (access, lengths, limits, the PDO mapping procedure).
    "cd-sdo|can-driver|$(echo can-driver/src/sdo/*.rs)||--lib --test=sdo_frames --test=sdo_transfers --test=sdo_fuzz --test=object_store"
    "cd-object-store|can-driver|can-driver/src/dictionary/store.rs||--lib --test=object_store --test=eds_agreement"
    # The PDO engine: mapping words and limits, the received-length rules, COB-ID and
    # transmission type checks, the set's SYNC counting and the PDOs it leaves out.
    "cd-pdo|can-driver|$(echo can-driver/src/pdo/*.rs)||--lib --test=pdo_defaults --test=pdo_lengths --test=pdo_set --test=pdo_fuzz"
    # manipulator: watchdog, limits and faults of the stage node; the controller's safety
    # checks; statistics; the planner's limit checks; kinematics; the output directory.
    # The node and its collaborators (amplifiers, faults, timers, readings, services).
    "vs-stage-node|virtual-stage|virtual-stage/src/stage_node.rs $(echo virtual-stage/src/stage_node/*.rs virtual-stage/src/stage_node/amplifiers/*.rs)||--lib --test=node_faults --test=node_drive_state --test=node_protocol --test=node_coupled --test=node_physics --test=node_pdos --test=node_collisions"
    # flexstage: the output directory (all or nothing).
    "fs-output-dir|flexstage|flexstage/src/output_dir.rs||--lib --test=output_dir"
    "mp-stats|manipulator|manipulator/src/runtime/stats.rs||--lib --test=runtime_record --test=runtime_loop"
    "mp-recorder|manipulator|manipulator/src/runtime/recorder.rs||--lib --test=runtime_record --test=runtime_loop"
    "mp-summary|manipulator|manipulator/src/runtime/summary.rs||--lib --test=runtime_record --test=runtime_loop"
    "mp-plan-check|manipulator|manipulator/src/planner/check.rs||--lib --test=plan_limits --test=planner"
    "mp-plan-extrema|manipulator|manipulator/src/planner/extrema.rs||--lib --test=plan_limits --test=planner"
    "mp-kinematics|manipulator|manipulator/src/kinematics/mod.rs||--lib --test=kinematics --test=kinematics_truth"
    "mp-controller|manipulator|manipulator/src/runtime/controller.rs manipulator/src/runtime/controller/node_watch.rs||--lib --test=runtime_faults --test=runtime_loop --test=runtime_startup --test=runtime_preflight --test=runtime_collisions"
    "mp-startup|manipulator|manipulator/src/runtime/startup.rs||--lib --test=runtime_startup"
    "mp-configure|manipulator|manipulator/src/runtime/configure.rs||--lib --test=runtime_startup"
    "mp-intake|manipulator|manipulator/src/runtime/intake.rs||--lib --test=runtime_faults --test=runtime_loop"
)

if [ "$MODE" = changed ]; then
    if [ -z "$BASE" ]; then
        BASE=$(git describe --tags --abbrev=0 2>/dev/null || echo HEAD~20)
    fi
    CHANGED=$(git diff --name-only "$BASE" -- || { echo "mutants.sh: bad base $BASE" >&2; exit 1; })
    echo "changed since $BASE:"; echo "$CHANGED" | sed 's/^/  /'
fi

# A sample has its own directory, so it does not overwrite the results of full runs.
OUT=mutants.out
[ "$MODE" = sample ] && OUT=mutants.out/sample-$SHARD_K-of-$SHARDS
mkdir -p "$OUT"
REPORT=$OUT/mutants-report.md
{
    echo "# Mutation testing report"
    echo
    echo "Commit \`$(git rev-parse --short HEAD)\`$(git diff --quiet || echo ' (with uncommitted changes)'), $(date -u '+%Y-%m-%d %H:%M UTC'), mode \`$MODE\`$([ "$MODE" = sample ] && echo " shard $SHARD_K/$SHARDS")$([ "$MODE" = changed ] && echo " since \`$BASE\`"), cargo-mutants $(cargo mutants --version | awk '{print $2}')."
    echo
    echo "| module | file | caught | missed | unviable | timeout | caught/viable | time |"
    echo "|---|---|---:|---:|---:|---:|---:|---:|"
} >"$REPORT"
MISSED_ALL=""
KNOWN_ALL=""
TIMEOUT_ALL=""
STATUS=0
SURVIVORS=tests/mutants-survivors.txt
# The key of a mutant: its name without ":line:column".
key() { sed -E 's/^([^:]+):[0-9]+:[0-9]+: /\1: /'; }
known_reason() {
    [ -f "$SURVIVORS" ] || return 1
    awk -v k="$1" -F ' [|] (why|open): ' '!/^#/ && $1 == k { print substr($0, length(k) + 4); found = 1; exit } END { exit !found }' "$SURVIVORS"
}
T_ALL=$SECONDS
tot_c=0 tot_m=0 tot_u=0 tot_t=0 tot_k=0
for entry in "${MODULES[@]}"; do
    IFS='|' read -r name crate file extra tests <<<"$entry"
    if [ -n "$ONLY" ] && [[ ",$ONLY," != *",$name,"* ]]; then continue; fi
    read -ra files <<<"$file"
    if [ "$MODE" = changed ] && ! printf '%s\n' "${files[@]}" | grep -qxFf - <<<"$CHANGED"; then continue; fi
    for f in "${files[@]}"; do
        [ -f "$f" ] || { echo "mutants.sh: $f does not exist (module $name): update MODULES" >&2; exit 1; }
    done
    # Test timeout: cargo-mutants' own, 5 x the unmutated run but at least 20 s (a mutant
    # that makes a loop wait forever on a zero deadline then costs 20 s, not minutes).
    args=(--in-place -p "$crate" --minimum-test-timeout 20 --build-timeout 600 --no-shuffle)
    for f in "${files[@]}"; do args+=(-f "$f"); done
    for re in "${COMMON_EXCLUDES[@]}"; do args+=(-E "$re"); done
    if [ -n "$extra" ]; then
        IFS=';' read -ra ex <<<"$extra"
        for re in "${ex[@]}"; do args+=(-E "$re"); done
    fi
    if [ "$MODE" = list ]; then
        printf '%-16s %4d mutants  %s\n' "$name" "$(cargo mutants "${args[@]}" --list | wc -l)" "$file"
        continue
    fi
    # A sample runs after the whole suite has passed (as in CI): no unmutated baseline per
    # module, and a fixed 60 s test timeout in place of the one the baseline would measure.
    [ "$MODE" = sample ] && args+=(--shard "$SHARD_K/$SHARDS" --sharding round-robin --baseline=skip --timeout 60)
    d=$OUT/$name/mutants.out
    if [ "$MODE" = report ]; then
        [ -d "$d" ] || continue
        dt=$(cat "$OUT/$name/seconds" 2>/dev/null || echo "?")
    else
        rm -rf "${OUT:?}/$name"
        for w in $tests; do args+=("--cargo-arg=$w"); done
        echo; echo "=== $name: cargo mutants ${args[*]} -o $OUT/$name"
        t0=$SECONDS
        rc=0
        cargo mutants "${args[@]}" -o "$OUT/$name" || rc=$?
        dt=$((SECONDS - t0))
        echo "$dt" >"$OUT/$name/seconds"
        # A mutant that fails a proptest makes proptest write a regressions file beside the
        # test: remove the untracked ones (they record mutants, not bugs).
        git ls-files --others --exclude-standard -- '*.proptest-regressions' | xargs -r rm -f
        # 0: all caught; 2: some missed; 3: some timed out; 4: the unmutated tree fails.
        case $rc in
        0 | 2 | 3) ;;
        *) echo "mutants.sh: cargo mutants failed ($rc) for $name: see $d/debug.log" >&2; STATUS=1 ;;
        esac
    fi
    count() { if [ -f "$d/$1" ]; then grep -c . "$d/$1" || true; else echo 0; fi; }
    c=$(count caught.txt) m=$(count missed.txt) u=$(count unviable.txt) t=$(count timeout.txt)
    tot_c=$((tot_c + c)) tot_m=$((tot_m + m)) tot_u=$((tot_u + u)) tot_t=$((tot_t + t))
    v=$((c + m + t))
    pct=$([ $v -gt 0 ] && echo "$((100 * c / v)) %" || echo "n/a")
    echo "| $name | \`$file\` | $c | $m | $u | $t | $pct | ${dt} s |" >>"$REPORT"
    new_here="" known_here="" n_known=0
    while IFS= read -r mutant; do
        [ -n "$mutant" ] || continue
        if reason=$(known_reason "$(key <<<"$mutant")"); then
            known_here+="- $mutant — $reason"$'\n'
            n_known=$((n_known + 1))
        else
            new_here+="- $mutant"$'\n'
        fi
    done < <(cat "$d/missed.txt" 2>/dev/null)
    while IFS= read -r mutant; do
        [ -n "$mutant" ] && TIMEOUT_ALL+="- $mutant"$'\n'
    done < <(cat "$d/timeout.txt" 2>/dev/null)
    tot_k=$((tot_k + n_known))
    [ -n "$known_here" ] && KNOWN_ALL+=$'\n'"### $name"$'\n\n'"$known_here"
    if [ -n "$new_here" ]; then
        [ $STATUS -eq 0 ] && STATUS=2
        MISSED_ALL+=$'\n'"### $name"$'\n\n'"$new_here"
    fi
done
[ "$MODE" = list ] && exit 0
v=$((tot_c + tot_m + tot_t))
{
    echo "| **total** | | $tot_c | $tot_m | $tot_u | $tot_t | $([ $v -gt 0 ] && echo "$((100 * tot_c / v)) %" || echo n/a) | $((SECONDS - T_ALL)) s |"
    echo
    echo "caught/viable counts timeouts as not caught. Exit status 2 is for new survivors only: a timeout is a hang the suite does not pass, listed below."
    echo
    echo "Of the $tot_m missed, $tot_k are known survivors ($SURVIVORS, each with its reason)."
    echo
    if [ -n "$MISSED_ALL" ]; then
        echo "## New survivors (missed and not in $SURVIVORS)"
        echo "$MISSED_ALL"
    else
        echo "No new survivor."
    fi
    if [ -n "$TIMEOUT_ALL" ]; then
        echo
        echo "## Timeouts (the mutant makes a test hang: the suite does not pass, but no assertion named it)"
        echo
        echo "$TIMEOUT_ALL"
    fi
    if [ -n "$KNOWN_ALL" ]; then
        echo
        echo "## Known survivors"
        echo "$KNOWN_ALL"
    fi
} >>"$REPORT"
echo
cat "$REPORT"
exit $STATUS
