//! The plan findings of "trust the numbers", through the real binary: a plan too fast for its
//! limits, a plan faster than a sample, a rate too low for the plan, and plans without motion.
//! Each case checks the exit code, the key words of the message, and that nothing was written
//! (no output directory, no pending directory beside it). `plan`, `demo` and `run` must refuse
//! alike; `run` refuses before it opens its interface.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_flexstage");

/// A fresh scratch directory for one case.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexstage-badplan-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `flexstage ARGS… --out DIR/out` and returns (exit code, stderr + stdout).
fn flexstage(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = dir.join("out");
    let o = Command::new(BIN)
        .args(args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
    (o.status.code().unwrap_or(-1), text)
}

/// Nothing but the plan file is left in `dir`: no output, no hidden pending directory.
fn assert_nothing_written(dir: &Path, plan: &str) {
    let left: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != plan)
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

fn write_plan(dir: &Path, text: &str) -> String {
    let p = dir.join("plan.toml");
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

/// `plan`, `demo` and `run` on `text` at `rate`: every one exits 1, each message has every
/// key, and nothing is written.
fn refused_everywhere(name: &str, text: &str, rate: &str, keys: &[&str]) {
    let dir = scratch(name);
    let plan = write_plan(&dir, text);
    let commands: [Vec<&str>; 3] = [
        vec!["plan", &plan, "--rate", rate],
        vec!["demo", "--plan", &plan, "--rate", rate],
        // No such interface: the refusal must come before the bus is opened.
        vec!["run", "--iface", "flexstage-none0", &plan, "--rate", rate],
    ];
    for args in commands {
        let (code, text) = flexstage(&dir, &args);
        assert_eq!(code, 1, "{args:?}: {text}");
        for key in keys {
            assert!(text.contains(key), "{args:?}: {key:?} missing in\n{text}");
        }
        assert!(
            !text.contains("flexstage-none0"),
            "{args:?} opened the bus: {text}"
        );
        assert!(!text.contains("panicked"), "{text}");
        assert_nothing_written(&dir, "plan.toml");
    }
}

#[test]
fn a_quintic_faster_than_its_velocity_limit_is_refused_by_plan_demo_and_run() {
    // The user's case: 10 µm in 0.4 ms, then a 50 ms dwell. At 2 kHz the velocity peak at
    // 0.2 ms fell between two samples and `demo` reported a perfect run.
    let text = "[[segment]]\ntype = \"quintic\"\nto = { x_m = 10e-6 }\nduration_s = 0.0004\n\
                [[segment]]\ntype = \"dwell\"\nduration_s = 0.05\n";
    for rate in ["2000", "10000"] {
        refused_everywhere(
            &format!("fast-{rate}"),
            text,
            rate,
            &[
                "velocity limit",
                "act_1",
                "segment 1",
                "mm/s",
                "t = 0.2000 ms",
            ],
        );
    }
}

#[test]
fn a_quintic_in_one_microsecond_is_refused() {
    let text = "[[segment]]\ntype = \"quintic\"\nto = { x_m = 10e-6 }\nduration_s = 1e-6\n\
                [[segment]]\ntype = \"dwell\"\nduration_s = 0.05\n";
    refused_everywhere("1us", text, "10000", &["acceleration limit", "segment 1"]);
}

#[test]
fn a_rate_too_low_for_the_plan_is_refused_naming_segment_duration_and_limit() {
    // The shipped quintic at 5 Hz: its 30 ms first move is shorter than one 200 ms period.
    let text = include_str!("../../models/plans/quintic_50um.toml");
    refused_everywhere(
        "5hz",
        text,
        "5",
        &["segment 1 (quintic)", "30.00 ms", "200.0 ms", "5 Hz"],
    );
}

#[test]
fn empty_plans_and_plans_without_motion_are_refused() {
    for (name, text) in [
        ("zero-bytes", ""),
        (
            "dwell-only",
            "[[segment]]\ntype = \"dwell\"\nduration_s = 0.1\n",
        ),
    ] {
        refused_everywhere(name, text, "2000", &["no motion"]);
    }
}

#[test]
fn a_nan_component_is_named_with_its_value() {
    for (name, text, key) in [
        (
            "nan-target",
            "[[segment]]\ntype = \"quintic\"\nto = { x_m = 1e-6, y_m = nan }\nduration_s = 0.02\n",
            "segment 1 (quintic): to.y_m = NaN must be a finite number",
        ),
        (
            "nan-centre",
            "[[segment]]\ntype = \"circle\"\ncenter = { x_m = nan, y_m = 0.0 }\nturns = 1.0\n",
            "segment 1 (circle): center.x_m = NaN must be a finite number",
        ),
        (
            "inf-start",
            "start = { theta_rad = inf }\n[[segment]]\ntype = \"dwell\"\nduration_s = 0.1\n",
            "plan start.theta_rad = inf must be a finite number",
        ),
    ] {
        refused_everywhere(name, text, "2000", &[key]);
    }
}
