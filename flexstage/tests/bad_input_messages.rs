//! Bad input to the `flexstage` binary gives a message a user can act on: the option or field,
//! the value with its unit, the limit, and the file and line where there is one; never a panic,
//! and never a half-written output directory.
//!
//! Every case runs the real binary and checks the exit code, the key words of the message and
//! that the `--out` directory it was given does not exist afterwards. All cases refuse before
//! any simulation (or, for `reproduce`, run the 0.8 s paper case), so they are fast in debug
//! builds.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const SCENARIO: &str = include_str!("../../models/scenarios/liaw2005.toml");
const STAGE: &str = include_str!("../../models/stages/flexstage_3prr.urdf");
const PLAN: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../models/plans/quintic_50um.toml"
);

/// A fresh scratch directory for one test.
fn scratch(test: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("flexstage-bad-input-{}-{test}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).expect("scratch directory");
    dir
}

/// Runs `flexstage args…`.
fn flexstage(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flexstage"))
        .args(args)
        .output()
        .expect("run flexstage")
}

/// stderr as text, checked to be a message and not a panic.
fn stderr(out: &Output) -> String {
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!err.contains("panicked"), "a panic, not a message: {err}");
    err
}

/// Asserts the command failed with `code`, its stderr holds every one of `words`, and `out` was
/// not created; returns stderr.
fn refused(out: &Output, code: i32, words: &[&str], out_dir: &Path) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(code), "exit code; stderr: {err}");
    for w in words {
        assert!(err.contains(w), "missing `{w}` in: {err}");
    }
    assert!(!out_dir.exists(), "{} was left behind", out_dir.display());
    err
}

/// 1-based number of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("`{needle}` not in the fixture"))
        + 1
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write fixture");
    p
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Finding 1: a scenario range check says the file, the line, the field, the value with its unit
/// and the one-sided limit, in one short line without f64::MAX written out.
#[test]
fn scenario_range_errors_name_file_line_field_value_and_limit() {
    let dir = scratch("scenario");
    let out_dir = dir.join("out");
    let line = line_of(SCENARIO, "alpha_per_s = -1.0");
    let file = write(
        &dir,
        "s.toml",
        &SCENARIO.replace("alpha_per_s = -1.0", "alpha_per_s = 2.0"),
    );
    let o = flexstage(&["reproduce", "--scenario", &s(&file), "--out", &s(&out_dir)]);
    let where_ = format!("{}:{line}: ", file.display());
    let err = refused(
        &o,
        1,
        &[
            &where_,
            "law.target.alpha_per_s = 2 /s must be < 0 (",
            "(14)",
        ],
        &out_dir,
    );
    assert!(!err.contains("e308") && !err.contains("1797"), "{err}");
    assert!(
        err.len() < 200 + file.display().to_string().len(),
        "{} chars: {err}",
        err.len()
    );

    // A parse error (an unknown key) gives line and column.
    let line = line_of(SCENARIO, "ks = 500.0") + 1;
    let file = write(
        &dir,
        "k.toml",
        &SCENARIO.replace("ks = 500.0", "ks = 500.0\nkz = 1.0"),
    );
    let o = flexstage(&["reproduce", "--scenario", &s(&file), "--out", &s(&out_dir)]);
    let where_ = format!("{}:{line}:1: unknown field `kz`", file.display());
    refused(&o, 1, &[&where_], &out_dir);
    std::fs::remove_dir_all(&dir).ok();
}

/// Finding 2: a broken stage file names the option, the file, the line and column, the element
/// and the attribute, for `--stage` (plan) and `--sim-stage` (demo) alike.
#[test]
fn stage_errors_name_option_file_line_and_attribute() {
    let dir = scratch("stage");
    let out_dir = dir.join("out");
    let line = line_of(STAGE, "k_v_per_m=\"5.0e5\"");
    let file = write(
        &dir,
        "bad.urdf",
        &STAGE.replacen("k_v_per_m=\"5.0e5\"", "k_v_per_m=\"-8.0e5\"", 1),
    );
    let col = STAGE
        .lines()
        .nth(line - 1)
        .unwrap()
        .find("k_v_per_m")
        .unwrap()
        + 1;
    let at = format!("{}:{line}:{col}: ", file.display());
    let what = "<flexstage:actuator (joint `act_1`)> attribute `k_v_per_m` = `-8.0e5`: must be > 0";

    let o = flexstage(&["plan", PLAN, "--stage", &s(&file), "--out", &s(&out_dir)]);
    let err = refused(&o, 1, &["--stage: ", &at, what], &out_dir);
    assert!(!err.contains("--sim-stage"), "{err}");

    let o = flexstage(&["demo", "--sim-stage", &s(&file), "--out", &s(&out_dir)]);
    refused(&o, 1, &["--sim-stage: ", &at, what], &out_dir);

    // A file that is not there is named with its option too.
    let missing = dir.join("missing.urdf");
    let o = flexstage(&["plan", PLAN, "--stage", &s(&missing), "--out", &s(&out_dir)]);
    refused(
        &o,
        1,
        &["--stage: ", &s(&missing), "cannot read the file"],
        &out_dir,
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Finding 3: the hint for a missing interface fits its name: create a `vcan…`, bring up a
/// hardware `can…` with its bit rate.
#[test]
fn interface_hints_fit_the_interface() {
    let dir = scratch("iface");
    let out_dir = dir.join("out");
    let o = flexstage(&["run", "--iface", "can97", PLAN, "--out", &s(&out_dir)]);
    let err = refused(
        &o,
        1,
        &[
            "CAN interface can97 is unavailable",
            "sudo ip link set can97 up type can bitrate 1000000",
        ],
        &out_dir,
    );
    assert!(!err.contains("type vcan"), "{err}");

    let o = flexstage(&["run", "--iface", "vcan97", PLAN, "--out", &s(&out_dir)]);
    let err = refused(
        &o,
        1,
        &[
            "CAN interface vcan97 is unavailable",
            "sudo modprobe vcan && sudo ip link add dev vcan97 type vcan && sudo ip link set up vcan97",
        ],
        &out_dir,
    );
    assert!(!err.contains("bitrate"), "{err}");

    let o = flexstage(&["monitor", "--iface", "can97", "--frames", "1"]);
    refused(&o, 1, &["can97", "type can bitrate 1000000"], &out_dir);
    std::fs::remove_dir_all(&dir).ok();
}

/// Finding 4: a negative number reaches the option's check (not "unexpected argument"), and
/// the refusal names the option, the value and the limit, for every kind of numeric option.
#[test]
fn negative_numbers_are_refused_by_name() {
    let dir = scratch("negative");
    let out_dir = dir.join("out");
    let o = &s(&out_dir);
    let cases: &[(&[&str], &str)] = &[
        (
            &["reproduce", "--rate", "-5", "--out", o],
            "--rate -5 must be a finite number > 0",
        ),
        (
            &["reproduce", "--law", "sampled", "--delay", "-1", "--out", o],
            "--delay -1 must be a whole number from 0 to 8",
        ),
        (
            &["reproduce", "--noise-m", "-1e-9", "--out", o],
            "--noise-m -1e-9 must be a finite number ≥ 0",
        ),
        (
            &["reproduce", "--sweep", "-2", "--out", o],
            "--sweep -2 must be a whole number ≥ 1",
        ),
        (
            &["plan", PLAN, "--rate", "-5", "--out", o],
            "--rate -5 must be a finite number > 0",
        ),
        (
            &["demo", "--rate", "-5", "--out", o],
            "--rate -5 must be a finite number > 0",
        ),
        (
            &["demo", "--uncertainty", "-0.3", "--out", o],
            "--uncertainty -0.3 must be a finite number > 0",
        ),
        (
            &["demo", "--hysteresis-slope", "-1", "--out", o],
            "--hysteresis-slope -1 must be a finite number ≥ 0",
        ),
        (
            &[
                "run",
                "--iface",
                "vcan0",
                PLAN,
                "--jerk-psd",
                "-20",
                "--out",
                o,
            ],
            "--jerk-psd -20 must be a finite number > 0",
        ),
        (
            &[
                "run",
                "--iface",
                "vcan0",
                PLAN,
                "--bitrate",
                "-1e6",
                "--out",
                o,
            ],
            "--bitrate -1e6 must be a finite number > 0",
        ),
        (
            &["run", "--iface", "vcan0", PLAN, "--node", "-1", "--out", o],
            "--node -1 must be a whole number from 1 to 63",
        ),
        (
            &[
                "run",
                "--iface",
                "vcan0",
                PLAN,
                "--max-missed",
                "-3",
                "--out",
                o,
            ],
            "--max-missed -3 must be a whole number from 0 to 126",
        ),
        (
            &[
                "run",
                "--iface",
                "vcan0",
                PLAN,
                "--max-error-um",
                "-5",
                "--out",
                o,
            ],
            "--max-error-um -5 must be a finite number > 0",
        ),
        (
            &["sim", "--iface", "vcan0", "--seconds", "-1"],
            "--seconds -1 must be a finite number > 0",
        ),
        (
            &["sim", "--iface", "vcan0", "--drop-rate", "-0.1"],
            "--drop-rate -0.1 must be a finite number ≥ 0",
        ),
        (
            &["sim", "--iface", "vcan0", "--node-id", "64"],
            "--node-id 64 must be a whole number from 1 to 63",
        ),
        (
            &["bus-load", "--axes", "3", "--rate", "-1000"],
            "--rate -1000 must be a finite number > 0",
        ),
        (
            &["bus-load", "--axes", "-3", "--rate", "1000"],
            "--axes -3 must be a whole number ≥ 1",
        ),
        (
            &["monitor", "--iface", "vcan0", "--seconds", "-2"],
            "--seconds -2 must be a finite number > 0",
        ),
        (
            &["sdo", "--iface", "vcan0", "--node", "1", "read", "0x1018"],
            "expected INDEX:SUB in hexadecimal",
        ),
        (
            &[
                "sdo",
                "--iface",
                "vcan0",
                "--node",
                "1",
                "read",
                "0x1018:02",
                "--timeout",
                "-1",
            ],
            "--timeout -1 must be a finite number > 0",
        ),
    ];
    for (args, want) in cases {
        let out = flexstage(args);
        let err = refused(&out, 2, &[want], &out_dir);
        assert!(!err.contains("unexpected argument"), "{args:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Finding 5: contradictory options are refused before anything runs.
#[test]
fn contradictory_options_are_refused() {
    let dir = scratch("conflicts");
    let out_dir = dir.join("out");
    let o = &s(&out_dir);
    let out = flexstage(&[
        "run",
        "--iface",
        "vcan0",
        PLAN,
        "--classical",
        "--fd-data-bitrate",
        "2e6",
        "--out",
        o,
    ]);
    refused(
        &out,
        2,
        &["'--classical' cannot be used with '--fd-data-bitrate <BPS>'"],
        &out_dir,
    );

    let out = flexstage(&[
        "run",
        "--iface",
        "vcan0",
        PLAN,
        "--fd-data-bitrate",
        "5e5",
        "--out",
        o,
    ]);
    refused(
        &out,
        1,
        &["--fd-data-bitrate 500000 bit/s must be ≥ --bitrate 1e6 bit/s"],
        &out_dir,
    );
    let out = flexstage(&[
        "bus-load",
        "--axes",
        "3",
        "--rate",
        "1000",
        "--fd-data-bitrate",
        "5e5",
    ]);
    refused(
        &out,
        1,
        &["--fd-data-bitrate 500000 bit/s must be ≥ --bitrate 1e6 bit/s"],
        &out_dir,
    );

    let out = flexstage(&["reproduce", "--rate", "2000", "--out", o]);
    refused(
        &out,
        1,
        &[
            "--rate applies to --law zoh and --law sampled",
            "--law continuous",
        ],
        &out_dir,
    );
    let out = flexstage(&["reproduce", "--seed", "7", "--out", o]);
    refused(&out, 2, &["--sweep"], &out_dir);
    let out = flexstage(&["demo", "--strict", "--out", o]);
    refused(&out, 2, &["--sim-stage"], &out_dir);
    std::fs::remove_dir_all(&dir).ok();
}

/// Finding 6: a plant outside its own bounds (12) is warned of, coefficient by coefficient,
/// with value, estimate, bound and excess; `--strict` refuses it and writes nothing; the sweep's
/// plants, drawn inside the bounds, give no warning; `demo --sim-stage` warns in the same words.
#[test]
fn a_plant_outside_its_bounds_is_named() {
    let dir = scratch("bounds");
    let out_dir = dir.join("out");
    let o = &s(&out_dir);
    let m_line = line_of(SCENARIO, "m = 5e-4");
    let k_line = line_of(SCENARIO, "k = 5e5");
    let swapped = SCENARIO
        .replacen("m = 5e-4", "m = 5e5", 1)
        .replacen("k = 5e5", "k = 5e-4", 1);
    let file = write(&dir, "swapped.toml", &swapped);
    let f = file.display().to_string();
    let m_words = format!(
        "{f}:{m_line}: plant.m (estimate law.estimate.m, bound law.bounds.dm): m = 500000 V·s²/m \
         differs from its estimate 4e-4 V·s²/m by 500000 V·s²/m, beyond the bound δm = 2e-4 V·s²/m \
         of (12) by 500000 V·s²/m"
    );
    let k_words = format!(
        "{f}:{k_line}: plant.k (estimate law.estimate.k, bound law.bounds.dk): k = 5e-4 V/m differs \
         from its estimate 400000 V/m by 400000 V/m, beyond the bound δk = 200000 V/m of (12) by \
         200000 V/m"
    );

    let out = flexstage(&["reproduce", "--scenario", &f, "--out", o, "--strict"]);
    let err = refused(
        &out,
        1,
        &["refused (--strict)", &m_words, &k_words],
        &out_dir,
    );
    assert!(!err.contains("plant.b"), "b is inside its bound: {err}");

    // Without --strict: a warning, then the run.
    let out = flexstage(&["reproduce", "--scenario", &f, "--out", o]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("warning: the plant lies outside the bounds (12)"),
        "{err}"
    );
    assert!(err.contains(&m_words) && err.contains(&k_words), "{err}");
    assert!(out_dir.join("summary.json").exists());
    std::fs::remove_dir_all(&out_dir).expect("remove the run's output");

    // The paper's plant and the sweep's plants lie inside the bounds: no warning.
    let out = flexstage(&["reproduce", "--sweep", "2", "--out", o]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        !err.contains("warning") && !err.contains("outside"),
        "{err}"
    );
    std::fs::remove_dir_all(&out_dir).expect("remove the sweep's output");

    // demo --sim-stage with a stiffer first PEA than --uncertainty 0.3 allows.
    let line = line_of(STAGE, "k_v_per_m=\"5.0e5\"");
    let col = STAGE
        .lines()
        .nth(line - 1)
        .unwrap()
        .find("k_v_per_m")
        .unwrap()
        + 1;
    let stiff = write(
        &dir,
        "stiff.urdf",
        &STAGE.replacen("k_v_per_m=\"5.0e5\"", "k_v_per_m=\"8.0e5\"", 1),
    );
    let words = format!(
        "--sim-stage {}:{line}:{col}: axis `act_1` k_v_per_m: k = 800000 V/m differs from its \
         estimate 500000 V/m by 300000 V/m, beyond the bound δk = 150000 V/m of (12) by 150000 V/m",
        stiff.display()
    );
    let out = flexstage(&["demo", "--sim-stage", &s(&stiff), "--strict", "--out", o]);
    let err = refused(
        &out,
        1,
        &["refused (--strict)", "--uncertainty 0.3", &words],
        &out_dir,
    );
    assert_eq!(err.matches("differs from its estimate").count(), 1, "{err}");
    // Without --strict the warning comes before the preflight (refused here at 100 Hz, so no
    // simulation runs); with --uncertainty 0.7 the same stage is inside.
    let out = flexstage(&[
        "demo",
        "--sim-stage",
        &s(&stiff),
        "--rate",
        "100",
        "--out",
        o,
    ]);
    let err = refused(
        &out,
        1,
        &["warning: the simulated stage lies outside", &words],
        &out_dir,
    );
    assert!(err.contains("refused before motion"), "{err}");
    let out = flexstage(&[
        "demo",
        "--sim-stage",
        &s(&stiff),
        "--uncertainty",
        "0.7",
        "--rate",
        "100",
        "--out",
        o,
    ]);
    let err = refused(&out, 1, &["refused before motion"], &out_dir);
    assert!(!err.contains("warning"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `flexstage sdo` checks a value against its object's type before it opens the bus, so the
/// refusal names the object, the value and the range even without an interface.
#[test]
fn sdo_values_are_checked_against_their_type_before_the_bus() {
    // sdo writes no files: nothing may appear where an output would go.
    let out_dir = scratch("sdo-values").join("out");
    let base = ["sdo", "--iface", "no-such-can", "--node", "1"];
    let cases: [(&[&str], &str); 3] = [
        (
            &["write", "0x1017:00", "70000"],
            "0x1017:00: 70000 is outside U16's range 0..=65535",
        ),
        (
            &["write", "0x6060:00", "x"],
            "0x6060:00: \"x\" is not an integer",
        ),
        (
            &["write", "0x2100:00", "5"],
            "0x2100:00 is not in the dictionary of a 3-axis node: give its --type",
        ),
    ];
    for (tail, want) in cases {
        let args: Vec<&str> = base.iter().chain(tail).copied().collect();
        let out = flexstage(&args);
        let err = refused(&out, 1, &[want], &out_dir);
        assert!(!err.contains("no-such-can"), "{args:?}: {err}");
    }
}
