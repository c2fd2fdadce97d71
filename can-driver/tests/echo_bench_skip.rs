//! `can-echo-bench` without its interface: a skip is not a success unless the caller asks for
//! it (`--allow-skip`), and `FLEXSTAGE_REQUIRE_VCAN=1` makes it a failure.

use std::process::{Command, Output};

/// An interface name no machine has.
const MISSING: &str = "nosuchcan7";

fn bench(args: &[&str], require_vcan: bool) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_can-echo-bench"));
    c.args(["--iface", MISSING]).args(args);
    if require_vcan {
        c.env("FLEXSTAGE_REQUIRE_VCAN", "1");
    } else {
        c.env_remove("FLEXSTAGE_REQUIRE_VCAN");
    }
    c.output().expect("run can-echo-bench")
}

#[test]
fn a_skip_exits_77_and_says_why() {
    let o = bench(&[], false);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(77), "{err}");
    for w in ["skipped: no nosuchcan7", "nothing measured", "--allow-skip"] {
        assert!(err.contains(w), "{w:?} missing from: {err}");
    }
}

#[test]
fn allow_skip_exits_0() {
    let o = bench(&["--allow-skip"], false);
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("skipped: no nosuchcan7"));
}

#[test]
fn require_vcan_fails_even_with_allow_skip() {
    let o = bench(&["--allow-skip"], true);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("FLEXSTAGE_REQUIRE_VCAN=1") && err.contains(MISSING),
        "{err}"
    );
}
