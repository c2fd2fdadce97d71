#!/usr/bin/env bash
# Runs the flexstage vcan tests inside a small QEMU VM with a real Debian kernel, for machines whose
# own kernel has no CAN support. See tests/vcan-vm/README.md.
#
#   bash tests/vcan-vm/run.sh          (from any directory; as root, or with passwordless sudo for apt)
#
# Exit status: the guest tests' status (0 all passed, 1 some failed); 2 setup error (tools, kernel,
# cargo build); 3 the guest ended without its result marker; 124 the VM timed out.
set -euo pipefail
shopt -s extglob

SCRIPT_DIR=$(cd -- "$(dirname -- "${BASH_SOURCE[0]}")" && pwd -P)
REPO_ROOT=$(cd -- "$SCRIPT_DIR/../.." && pwd -P)

CACHE=${FLEXSTAGE_VM_CACHE:-$REPO_ROOT/.cache/vcan-vm}
MANIFEST=${FLEXSTAGE_VM_MANIFEST:-$SCRIPT_DIR/manifest}
TIMEOUT=${FLEXSTAGE_VM_TIMEOUT:-600}
TEST_TIMEOUT=${FLEXSTAGE_VM_TEST_TIMEOUT:-240}
MEM_MB=${FLEXSTAGE_VM_MEM:-2048}
SMP=${FLEXSTAGE_VM_SMP:-2}
KEEP=${FLEXSTAGE_VM_KEEP:-0}
KERNEL_PKG=${FLEXSTAGE_VM_KERNEL_PKG:-}
PVH=${FLEXSTAGE_VM_PVH:-1}
APPEND_EXTRA=${FLEXSTAGE_VM_APPEND:-}

# Kernel modules to load in the guest; their dependencies are found and loaded first.
MODULES=(can can-raw can-dev vcan)
# can-utils programs copied into the guest (PATH /usr/bin); ip and the rest come from busybox.
CAN_UTILS=(cansend candump cangen canplayer cansequence)

T0=$EPOCHREALTIME
say() { printf 'vcan-vm: %s\n' "$*"; }
die() {
    printf 'vcan-vm: error: %s\n' "$*" >&2
    exit 2
}
since() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }'; }
mib() { awk -v n="$1" 'BEGIN { printf "%.1f MiB", n / 1048576 }'; }

[[ $TIMEOUT =~ ^[0-9]+$ ]] || die "FLEXSTAGE_VM_TIMEOUT must be whole seconds, got '$TIMEOUT'"
[[ $TEST_TIMEOUT =~ ^[0-9]+$ ]] || die "FLEXSTAGE_VM_TEST_TIMEOUT must be whole seconds, got '$TEST_TIMEOUT'"
[[ -f $MANIFEST ]] || die "manifest $MANIFEST not found"
mkdir -p "$CACHE" || die "cannot create the cache directory $CACHE"
CACHE=$(cd -- "$CACHE" && pwd -P)
LOG=${FLEXSTAGE_VM_LOG:-$CACHE/console.log}

WORK=$(mktemp -d "${TMPDIR:-/tmp}/flexstage-vcan-vm.XXXXXX")
# shellcheck disable=SC2317 # called by the EXIT trap
cleanup() {
    if [[ $KEEP == 1 ]]; then
        say "kept work directory $WORK"
    else
        rm -rf "$WORK"
    fi
}
trap cleanup EXIT
ROOT=$WORK/root

# ---------------------------------------------------------------------------------------------
# 1. Host tools (apt-get only for what is missing).
SUDO=()
if [[ $(id -u) -ne 0 ]] && command -v sudo >/dev/null; then SUDO=(sudo -n); fi

apt_install() {
    command -v apt-get >/dev/null || die "missing $*, and there is no apt-get to install them"
    if [[ $(id -u) -ne 0 && ${#SUDO[@]} -eq 0 ]]; then
        die "missing packages: $* (install them as root, or run this as root)"
    fi
    say "installing $* with apt-get"
    local log=$WORK/apt.log
    if ! { "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq &&
        "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
            --no-install-recommends -o Dpkg::Use-Pty=0 "$@"; } >"$log" 2>&1; then
        cat "$log" >&2
        die "apt-get install $* failed"
    fi
}

ensure_tools() {
    local -A pkg_of=(
        [qemu-system-x86_64]=qemu-system-x86 [busybox]=busybox-static [cpio]=cpio [gzip]=gzip
        [cansend]=can-utils [candump]=can-utils [cangen]=can-utils [canplayer]=can-utils
        [cansequence]=can-utils [strip]=binutils [timeout]=coreutils [flock]=util-linux
        [python3]=python3 [dpkg-deb]=dpkg [ldd]=libc-bin
    )
    local -A missing=()
    local cmd
    for cmd in "${!pkg_of[@]}"; do
        command -v "$cmd" >/dev/null || missing[${pkg_of[$cmd]}]=1
    done
    if ((${#missing[@]})); then
        apt_install "${!missing[@]}"
        for cmd in "${!pkg_of[@]}"; do
            command -v "$cmd" >/dev/null || die "$cmd still missing after installing ${pkg_of[$cmd]}"
        done
    fi
    command -v cargo >/dev/null || die "cargo not found (a Rust toolchain is needed to build the test binaries)"
}

# ---------------------------------------------------------------------------------------------
# 2. Manifest: what to build, copy and run.
BIN_NAMES=() BIN_CMDS=() FILE_NAMES=() FILE_PATHS=() DATA_PATHS=() TEST_NAMES=() TEST_CMDS=() PY_ENTRIES=()

parse_manifest() {
    local line kind name rest n=0
    local -A seen=()
    while IFS= read -r line || [[ -n $line ]]; do
        n=$((n + 1))
        [[ $line =~ ^[[:space:]]*(#|$) ]] && continue
        read -r kind name rest <<<"$line"
        local where="$MANIFEST:$n"
        case $kind in
        bin | file | test)
            [[ $name =~ ^[A-Za-z0-9._-]+$ ]] || die "$where: bad NAME '$name' (letters, digits, . _ -)"
            [[ -n $rest ]] || die "$where: '$kind $name' needs more (see the comment at the top)"
            [[ -z ${seen[$kind:$name]:-} ]] || die "$where: $kind $name listed twice"
            seen[$kind:$name]=1
            ;;
        data) [[ -n $name && -z $rest ]] || die "$where: use 'data PATH'" ;;
        python) [[ -n $name ]] || die "$where: use 'python ENTRY...' (modules, scripts, -MODULE)" ;;
        *) die "$where: unknown entry '$kind' (bin, file, data, python or test)" ;;
        esac
        case $kind in
        bin)
            [[ $rest =~ ^cargo[[:space:]]+(test|build)[[:space:]] ]] ||
                die "$where: bin needs 'cargo test ...' or 'cargo build ...'"
            BIN_NAMES+=("$name") BIN_CMDS+=("$rest")
            ;;
        file) FILE_NAMES+=("$name") FILE_PATHS+=("$rest") ;;
        data) DATA_PATHS+=("$name") ;;
        python)
            local e
            for e in $name $rest; do
                # a script is named by its repo path, as data entries are
                if [[ $e == *.py && $e != -* && $e != /* ]]; then e=$REPO_ROOT/$e; fi
                [[ $e != *.py || -f $e ]] || die "$where: python script $e does not exist"
                PY_ENTRIES+=("$e")
            done
            ;;
        test) TEST_NAMES+=("$name") TEST_CMDS+=("$rest") ;;
        esac
    done <"$MANIFEST"
    [[ -z ${seen[test:vcan-smoke]:-} ]] || die "test name vcan-smoke is reserved for the built-in smoke check"
    ((${#TEST_NAMES[@]})) || say "warning: $MANIFEST lists no test; only the smoke check runs"
}

is_elf() {
    local magic
    LC_ALL=C read -r -N 4 magic <"$1" 2>/dev/null || return 1
    [[ $magic == $'\x7fELF' ]]
}

install_exe() { # SRC NAME [DEST]: stripped copy, by default to /opt/flexstage/bin/NAME
    local dest=${3:-$ROOT/opt/flexstage/bin/$2}
    mkdir -p "$(dirname "$dest")"
    if is_elf "$1"; then
        strip --strip-all -o "$dest" "$1" || die "strip $1 failed"
    else
        cp "$1" "$dest"
    fi
    chmod 755 "$dest"
    say "  $2: $(mib "$(stat -c %s "$dest")") stripped, from $1"
}

build_binaries() {
    mkdir -p "$ROOT/opt/flexstage/bin"
    local i args sub json kind exe main extra
    for i in "${!BIN_NAMES[@]}"; do
        read -ra args <<<"${BIN_CMDS[$i]}"
        sub=${args[1]}
        args=("${args[@]:2}")
        [[ $sub == test ]] && args+=(--no-run)
        json=$WORK/cargo-${BIN_NAMES[$i]}.json
        say "building ${BIN_NAMES[$i]}: cargo $sub ${args[*]}"
        if ! (cd "$REPO_ROOT" && cargo "$sub" "${args[@]}" --message-format=json-render-diagnostics) >"$json"; then
            die "cannot build '${BIN_NAMES[$i]}' with 'cargo $sub ${args[*]}' (cargo's errors are above)." \
                "The VM needs it: if that target does not exist yet, add it, or change $MANIFEST" \
                "(or point FLEXSTAGE_VM_MANIFEST at another manifest)."
        fi
        # the executables cargo reports: for `cargo test`, the test harness is the one; the
        # package's binaries it also builds go in at their host paths, for env!("CARGO_BIN_EXE_…")
        main=() extra=()
        while read -r kind exe; do
            if [[ $sub == test && $kind == bin ]]; then extra+=("$exe"); else main+=("$exe"); fi
        done < <(python3 "$SCRIPT_DIR/vmtool.py" executables "$json")
        ((${#main[@]} == 1)) ||
            die "'cargo $sub ${args[*]}' produced ${#main[@]} executables (${main[*]:-none}); it must produce exactly one"
        install_exe "${main[0]}" "${BIN_NAMES[$i]}"
        for exe in "${extra[@]}"; do
            [[ -e $ROOT$exe ]] || install_exe "$exe" "$exe" "$ROOT$exe"
        done
    done
    local p
    for i in "${!FILE_NAMES[@]}"; do
        p=${FILE_PATHS[$i]}
        [[ $p == /* ]] || p=$REPO_ROOT/$p
        [[ -f $p && -x $p ]] || die "file ${FILE_NAMES[$i]}: $p is not an executable file"
        install_exe "$p" "${FILE_NAMES[$i]}"
    done
    for p in "${DATA_PATHS[@]}"; do
        [[ $p == /* ]] || p=$REPO_ROOT/$p
        [[ -e $p ]] || die "data: $p does not exist"
        p=$(realpath "$p")
        mkdir -p "$ROOT$(dirname "$p")"
        cp -a "$p" "$ROOT$p"
    done
}

# ---------------------------------------------------------------------------------------------
# 3. Kernel: the package linux-image-amd64 depends on, downloaded and extracted once into $CACHE.
resolve_kernel_pkg() {
    apt-cache depends linux-image-amd64 2>/dev/null | awk '$1 == "Depends:" && $2 ~ /^linux-image-/ { print $2 }' | head -n 1 || true
}

prepare_kernel() {
    mkdir -p "$CACHE/debs" "$CACHE/kernel"
    exec 9>"$CACHE/.lock"
    flock -w 900 9 || die "could not lock $CACHE/.lock (another run holds it)"
    local pkg=$KERNEL_PKG deb=""
    if [[ -z $pkg && -s $CACHE/kernel-package ]]; then pkg=$(<"$CACHE/kernel-package"); fi
    if [[ -n $pkg ]]; then
        deb=$(find "$CACHE/debs" -maxdepth 1 -name "${pkg}_*.deb" | LC_ALL=C sort | tail -n 1)
    fi
    if [[ -z $deb ]]; then
        if [[ -z $KERNEL_PKG ]]; then
            pkg=$(resolve_kernel_pkg)
            if [[ -z $pkg ]]; then
                say "apt lists do not know linux-image-amd64; running apt-get update"
                "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq >"$WORK/apt.log" 2>&1 ||
                    { cat "$WORK/apt.log" >&2; die "apt-get update failed"; }
                pkg=$(resolve_kernel_pkg)
            fi
            [[ -n $pkg ]] || die "cannot tell which kernel package linux-image-amd64 depends on (apt-cache depends)"
        fi
        say "downloading kernel package $pkg"
        local dl
        dl=$(mktemp -d "$CACHE/debs/.download.XXXXXX")
        # apt drops privileges to _apt for downloads; let it write here to avoid its warning.
        if [[ $(id -u) -eq 0 ]] && id _apt >/dev/null 2>&1; then chown _apt "$dl"; fi
        if ! (cd "$dl" && apt-get download -qq "$pkg") >"$WORK/apt.log" 2>&1; then
            # stale apt lists name a version the archive no longer has: refresh them once
            say "apt-get download $pkg failed; running apt-get update and trying again"
            if [[ -z $KERNEL_PKG ]] &&
                "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update -qq >>"$WORK/apt.log" 2>&1; then
                pkg=$(resolve_kernel_pkg)
            fi
            if [[ -z $pkg ]] || ! (cd "$dl" && apt-get download -qq "$pkg") >>"$WORK/apt.log" 2>&1; then
                cat "$WORK/apt.log" >&2
                rm -rf "$dl"
                die "apt-get download ${pkg:-of the kernel package} failed"
            fi
        fi
        mv "$dl"/*.deb "$CACHE/debs/"
        rm -rf "$dl"
        deb=$(find "$CACHE/debs" -maxdepth 1 -name "${pkg}_*.deb" | LC_ALL=C sort | tail -n 1)
        [[ -n $deb ]] || die "apt-get download $pkg left no ${pkg}_*.deb"
    fi
    [[ -n $KERNEL_PKG ]] || echo "$pkg" >"$CACHE/kernel-package"

    local key
    # bump v2 when the layout of a prepared kernel directory changes
    key=$(basename "$deb" .deb)-$(printf '%s\n' v2 "${MODULES[@]}" | sha256sum | cut -c1-8)
    KDIR=$CACHE/kernel/$key
    if [[ ! -f $KDIR/complete ]]; then
        say "extracting $(basename "$deb")"
        local x
        x=$(mktemp -d "$CACHE/kernel/.extract.XXXXXX")
        dpkg -x "$deb" "$x/tree" || { rm -rf "$x"; die "dpkg -x $deb failed"; }
        python3 "$SCRIPT_DIR/vmtool.py" kernel-prepare "$x/tree" "$x/out" "${MODULES[@]}" ||
            { rm -rf "$x"; die "preparing the kernel from $deb failed"; }
        dpkg-deb -f "$deb" Package Version >"$x/out/package"
        rm -rf "$KDIR" "$x/tree"
        mv "$x/out" "$KDIR"
        rmdir "$x"
        touch "$KDIR/complete"
    fi
    exec 9>&-
    KERNEL_DESC="$(awk -F': ' '{ printf "%s%s", (NR > 1 ? " " : ""), $2 }' "$KDIR/package") (uname -r $(<"$KDIR/kernel-release"))"
}

# ---------------------------------------------------------------------------------------------
# 4. Initramfs: busybox, /init, modules, test binaries, can-utils, ip, python3 (python entries),
#    and their shared libraries.
copy_libs() { # FILE...: the libraries ldd lists for the ELF files (and the dynamic loader), same paths
    local f lib elves=()
    for f in "$@"; do is_elf "$f" && elves+=("$f"); done
    ((${#elves[@]})) || return 0
    while IFS= read -r lib; do
        [[ -n $lib && ! -e $ROOT$lib ]] || continue
        mkdir -p "$ROOT$(dirname "$lib")"
        cp -L "$lib" "$ROOT$lib"
    done < <(ldd "${elves[@]}" 2>/dev/null | awk '$2 == "=>" && $3 ~ /^\// { print $3 } $1 ~ /^\// && $2 ~ /^\(/ { print $1 }' | sort -u)
}

build_initramfs() {
    mkdir -p "$ROOT"/{bin,sbin,usr/bin,usr/sbin,etc/flexstage-vm,lib/modules/flexstage,proc,sys,dev,tmp,run,root}
    install -m 755 "$SCRIPT_DIR/init" "$ROOT/init"
    cp -L "$(command -v busybox)" "$ROOT/bin/busybox"
    local u
    for u in "${CAN_UTILS[@]}"; do cp -L "$(command -v "$u")" "$ROOT/usr/bin/$u"; done
    # Applet links. busybox's own `ip link add dev vcan0 type vcan` works (checked with busybox
    # 1.35), and Debian's busybox-static shell runs its applets before anything on PATH anyway.
    "$ROOT/bin/busybox" --list-full | python3 -c '
import os, sys
root = sys.argv[1]
for applet in sys.stdin.read().split():
    path = os.path.join(root, applet)
    if not os.path.lexists(path):
        os.makedirs(os.path.dirname(path), exist_ok=True)
        os.symlink("/bin/busybox", path)
' "$ROOT"
    cp "$KDIR"/modules/*.ko "$ROOT/lib/modules/flexstage/"
    cp "$KDIR/modules/load-order" "$ROOT/etc/flexstage-vm/modules"
    local i
    : >"$ROOT/etc/flexstage-vm/tests"
    for i in "${!TEST_NAMES[@]}"; do
        printf '%s\t%s\n' "${TEST_NAMES[$i]}" "${TEST_CMDS[$i]}" >>"$ROOT/etc/flexstage-vm/tests"
    done
    echo "$TEST_TIMEOUT" >"$ROOT/etc/flexstage-vm/test-timeout"
    # data entries sit at their host paths; tests find them through FLEXSTAGE_VM_REPO
    echo "$REPO_ROOT" >"$ROOT/etc/flexstage-vm/repo-root"
    echo 'root:x:0:0:root:/root:/bin/sh' >"$ROOT/etc/passwd"
    echo 'root:x:0:' >"$ROOT/etc/group"
    printf '127.0.0.1 localhost\n::1 localhost\n' >"$ROOT/etc/hosts"
    local py_elves=()
    if ((${#PY_ENTRIES[@]})); then
        # the host's python3 and the modules the entries import, at their host paths
        python3 "$SCRIPT_DIR/vmtool.py" python-tree "$ROOT" "$WORK/python-elves" "${PY_ENTRIES[@]}" ||
            die "cannot put python3 into the guest (python entries of $MANIFEST)"
        mapfile -t py_elves <"$WORK/python-elves"
    fi
    copy_libs "$ROOT/bin/busybox" "$ROOT"/usr/bin/* "$ROOT"/opt/flexstage/bin/* "${py_elves[@]}"
    INITRD=$WORK/initrd.gz
    (cd "$ROOT" && find . -mindepth 1 | LC_ALL=C sort | cpio -o -H newc -R 0:0 --quiet) >"$WORK/initrd.cpio"
    gzip -6 -c "$WORK/initrd.cpio" >"$INITRD"
    INITRD_SIZE=$(stat -c %s "$INITRD")
    say "initramfs: $(mib "$INITRD_SIZE") gzip ($(mib "$(stat -c %s "$WORK/initrd.cpio")") unpacked)"
    rm -f "$WORK/initrd.cpio"
}

# ---------------------------------------------------------------------------------------------
# 5. Boot, stream the serial console, and judge by the guest's markers.
boot_vm() {
    mkdir -p "$(dirname "$LOG")"
    # The decompressed vmlinux (PVH entry) boots in about half the time of the bzImage under TCG;
    # cryptomgr.notests skips the crypto self-tests (about 1 s emulated). KVM hangs here: TCG only.
    local kernel=$KDIR/vmlinuz
    if [[ $PVH == 1 && -f $KDIR/vmlinux ]]; then kernel=$KDIR/vmlinux; fi
    local qemu=(qemu-system-x86_64 -accel tcg -cpu max -m "$MEM_MB" -smp "$SMP" -nographic -no-reboot
        -nic none -kernel "$kernel" -initrd "$INITRD"
        -append "console=ttyS0 quiet panic=-1 cryptomgr.notests${APPEND_EXTRA:+ $APPEND_EXTRA}")
    say "booting: timeout ${TIMEOUT}s ${qemu[*]}"
    say "console log: $LOG"
    say "------------------------------------------------------------------ guest console"
    BOOT_T0=$EPOCHREALTIME
    local line
    set +e
    timeout --foreground -k 10 "$TIMEOUT" "${qemu[@]}" </dev/null 2>&1 | {
        while IFS= read -r line || [[ -n $line ]]; do
            line=${line%$'\r'}
            [[ $line != *$'\e'* ]] || line=${line//$'\e'*([\[?0-9;])[A-Za-z]/} # firmware's terminal codes
            printf '%s\n' "$line"
            printf '%s\n' "$line" >&8
            if [[ $line == *"=== VM-INIT "* && ! -e $WORK/t-init ]]; then echo "$EPOCHREALTIME" >"$WORK/t-init"; fi
        done
    } 8>"$LOG"
    QEMU_RC=${PIPESTATUS[0]}
    set -e
    VM_SECONDS=$(since "$BOOT_T0")
    say "------------------------------------------------------------------ end of guest console"
}

report() {
    local result status=3 passed=0 failed=0 expected=$((1 + ${#TEST_NAMES[@]}))
    result=$(grep -ao '=== VM-RESULT .*' "$LOG" | tail -n 1 || true)
    local -a summary
    mapfile -t summary < <(grep -ao '=== VM-SUMMARY .*' "$LOG" || true)

    say "summary"
    say "  kernel:     $KERNEL_DESC"
    say "  initramfs:  $(mib "$INITRD_SIZE")"
    if [[ -e $WORK/t-init ]]; then
        local guest_up
        guest_up=$(grep -ao '=== VM-INIT uptime=[0-9.]*' "$LOG" | head -n 1 | sed 's/.*uptime=//')
        say "  boot:       $(awk -v a="$BOOT_T0" -v b="$(<"$WORK/t-init")" 'BEGIN { printf "%.1f", b - a }') s from qemu start to /init (kernel uptime ${guest_up} s)"
    else
        say "  boot:       /init never started"
    fi
    local s name rc t verdict results
    for s in "${summary[@]}"; do
        read -r _ _ name rc t <<<"$s"
        rc=${rc#rc=} t=${t#time=}
        if [[ $rc == 0 ]]; then verdict=PASS passed=$((passed + 1)); else verdict="FAIL (exit $rc)" failed=$((failed + 1)); fi
        # libtest's closing lines of this command, to show the tests ran rather than skipped
        results=$(awk -v n="$name" '
            index($0, "=== VM-TEST-BEGIN " n) == 1 && length($0) == length("=== VM-TEST-BEGIN " n) { on = 1; next }
            index($0, "=== VM-TEST-END " n " ") == 1 { on = 0 }
            on && /^test result: / { sub(/; finished in.*/, ""); printf "%s%s", sep, $0; sep = " | " }' "$LOG")
        say "  $(printf '%-24s %-15s %7ss' "$name" "$verdict" "$t")${results:+  $results}"
    done
    say "  VM wall time ${VM_SECONDS} s (qemu exit $QEMU_RC); whole run $(since "$T0") s"

    if [[ -n $result ]]; then
        status=$(sed -n 's/.*status=\([0-9]*\).*/\1/p' <<<"$result")
        [[ -n $status ]] || status=3
    fi
    if ((${#summary[@]} < expected)); then
        failed=$((failed + expected - ${#summary[@]}))
        say "  $((expected - ${#summary[@]})) of $expected guest commands reported no result"
        ((status != 0)) || status=3
    fi
    if [[ $QEMU_RC == 124 || $QEMU_RC == 137 ]]; then
        say "FAILED: the VM did not finish within ${TIMEOUT}s (FLEXSTAGE_VM_TIMEOUT)"
        status=124
    elif [[ -z $result ]]; then
        say "FAILED: the guest ended without its '=== VM-RESULT' marker (qemu exit $QEMU_RC); see $LOG"
        status=3
    elif ((status != 0)); then
        say "FAILED: $failed guest command(s) failed"
    else
        say "all guest commands passed"
    fi
    say "$passed passed, $failed failed"
    exit "$status"
}

t=$EPOCHREALTIME
ensure_tools
say "host tools ready in $(since "$t") s"
parse_manifest
t=$EPOCHREALTIME
build_binaries
say "binaries ready in $(since "$t") s"
t=$EPOCHREALTIME
prepare_kernel
say "kernel ready in $(since "$t") s: $KERNEL_DESC"
t=$EPOCHREALTIME
build_initramfs
say "initramfs built in $(since "$t") s"
boot_vm
report
