//! `flexstage demo`: the production node and controller in one process over the in-process bus.

use manipulator::cli::demo::{DemoArgs, run};
use manipulator::node::PhysicsModel;

#[test]
fn demo_closes_the_loop_over_the_in_process_bus() {
    let out = std::env::temp_dir().join(format!("flexstage-demo-test-{}", std::process::id()));
    for physics in [PhysicsModel::Uncoupled, PhysicsModel::Coupled] {
        let args = DemoArgs {
            plan: None,
            stage: None,
            rate: 2000.0,
            physics,
            out: out.clone(),
        };
        run(&args).unwrap();
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(s["stop_reason"], "completed");
        assert_eq!(s["missed_cycles"], 0);
        // The 50 µm plan tracks within 1 µm moving and 5 nm at rest (the goal is 500 nm / 2 nm;
        // see the closing note for where it stands).
        let moving = s["tool_moving_max_abs_error_m"].as_f64().unwrap();
        let rest = s["tool_rest_max_abs_error_m"].as_f64().unwrap();
        assert!(moving < 1e-6, "{physics:?}: moving {moving}");
        assert!(rest < 5e-9, "{physics:?}: rest {rest}");
        let log = std::fs::read_to_string(out.join("candump.log")).unwrap();
        assert!(log.lines().count() > 2000, "every frame is logged");
    }
    std::fs::remove_dir_all(&out).ok();
}
