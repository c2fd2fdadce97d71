//! `flexstage plan` end to end (through `cli::plan::run`): outputs for a feasible plan, nothing
//! at all for an infeasible one.

use flexstage::cli::plan::{MapperKind, PlanArgs, run};
use std::path::PathBuf;

fn plans_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/plans")
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flexstage-plan-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn writes_references_summary_and_plots() {
    let out = out_dir("ok");
    let args = PlanArgs {
        plan: plans_dir().join("circle_20um_rotation.toml"),
        stage: None,
        rate: 10_000.0,
        mapper: MapperKind::Rapier,
        out: out.clone(),
        force: false,
    };
    run(&args).expect("plan runs");
    for f in [
        "axes.csv",
        "tool.csv",
        "summary.json",
        "tool_path.png",
        "axes.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("read"))
            .expect("json");
    for key in [
        "duration_s",
        "samples",
        "max_axis_velocity_m_per_s",
        "stroke_usage_max",
        "mapper_disagreement_max_m",
    ] {
        assert!(s[key].is_number(), "{key} missing");
    }
    assert!(s["mapper_disagreement_max_m"].as_f64().unwrap_or(1.0) <= 1e-10);
    let axes = std::fs::read_to_string(out.join("axes.csv")).expect("axes");
    let header = axes.lines().next().unwrap_or_default();
    assert!(header.starts_with("t_s,act_1_x_m,act_1_v_m_per_s,act_1_a_m_per_s2,act_2_x_m"));
    let samples = s["samples"].as_u64().unwrap_or(0) as usize;
    assert_eq!(axes.lines().count(), samples + 1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn infeasible_plan_fails_before_writing_anything() {
    let dir = out_dir("bad-input");
    std::fs::create_dir_all(&dir).expect("mkdir");
    let plan = dir.join("too_far.toml");
    std::fs::write(
        &plan,
        "[[segment]]\ntype = \"quintic\"\nto = { x_m = 80e-6 }\nduration_s = 0.05\n",
    )
    .expect("write plan");
    let out = dir.join("out");
    let args = PlanArgs {
        plan,
        stage: None,
        rate: 10_000.0,
        mapper: MapperKind::Analytic,
        out: out.clone(),
        force: false,
    };
    let err = run(&args).expect_err("infeasible");
    let msg = format!("{err:#}");
    assert!(
        msg.contains("stroke") && msg.contains("act_1") && msg.contains("t = "),
        "{msg}"
    );
    assert!(!out.exists(), "output directory was created");
    let _ = std::fs::remove_dir_all(&dir);
}
