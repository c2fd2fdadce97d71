//! `flexstage demo`: the production node and controller in one process over the in-process bus.

use clap::Parser;
use flexstage::cli::demo::{DemoArgs, run};

/// The demo's arguments as the command line gives them.
#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    demo: DemoArgs,
}

#[test]
fn demo_closes_the_loop_over_the_in_process_bus() {
    let out = std::env::temp_dir().join(format!("flexstage-demo-test-{}", std::process::id()));
    for physics in ["uncoupled", "coupled"] {
        let out_arg = out.to_string_lossy().into_owned();
        let args = Cli::parse_from(["demo", "--physics", physics, "--out", &out_arg]).demo;
        run(&args).unwrap();
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["stop_reason"], "completed");
        assert_eq!(s["missed_cycles"], 0);
        // The shipped 50 µm plan at 2 kHz meets the product's goals: tool-space error at most
        // 500 nm while moving and 2 nm at rest (measured: 264 nm / 0.37 nm coupled).
        let moving = s["tool_moving_max_abs_error_m"].as_f64().unwrap();
        let rest = s["tool_rest_max_abs_error_m"].as_f64().unwrap();
        assert!(moving <= 500e-9, "{physics}: moving {moving}");
        assert!(rest <= 2e-9, "{physics}: rest {rest}");
        let log = std::fs::read_to_string(out.join("candump.log")).unwrap();
        assert!(log.lines().count() > 2000, "every frame is logged");
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn the_hysteresis_slope_bound_refuses_a_rate_the_virtual_stage_shows_to_diverge() {
    let out = std::env::temp_dir().join(format!("flexstage-demo-slope-{}", std::process::id()));
    let out_arg = out.to_string_lossy().into_owned();
    // The paper's box (±50 %, no slope bound, 200 Hz target) at 1.5 kHz: the per-axis check
    // accepts it, and the coupled stage with Bouc-Wen hysteresis diverges.
    let paper_box = [
        "--rate",
        "1500",
        "--uncertainty",
        "0.5",
        "--target-hz",
        "200",
        "--jerk-psd",
        "50",
    ];
    let mut argv = vec!["demo", "--out", &out_arg, "--hysteresis-slope", "0"];
    argv.extend(paper_box);
    let err = run(&Cli::parse_from(&argv).demo).unwrap_err().to_string();
    assert!(err.contains("tracking error"), "{err}");
    // With the hysteresis slope of the default law the check refuses it before motion.
    let mut argv = vec!["demo", "--out", &out_arg, "--hysteresis-slope", "0.9"];
    argv.extend(paper_box);
    let err = format!("{:#}", run(&Cli::parse_from(&argv).demo).unwrap_err());
    assert!(
        err.contains("refused before motion") && err.contains("spectral radius"),
        "{err}"
    );
    std::fs::remove_dir_all(&out).ok();
}
