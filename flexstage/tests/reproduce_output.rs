//! What `flexstage reproduce` writes: every file and the summary's keys.

use flexstage::cli::reproduce_output as output;
use models::reproduce::{LawKind, RunSettings, run};
use models::scenario::Scenario;

#[test]
fn run_writes_every_file_and_the_summary_keys() {
    let s = Scenario::liaw2005().unwrap();
    let o = run(
        &s,
        LawKind::Sampled,
        RunSettings {
            rate_hz: Some(2000.0),
            ..RunSettings::default()
        },
    )
    .unwrap();
    let dir = std::env::temp_dir().join(format!("flexstage-reproduce-test-{}", std::process::id()));
    output::write(&o, &dir).unwrap();
    for f in ["summary.json", "trace.csv"]
        .iter()
        .chain(output::FIGURES.iter())
    {
        assert!(dir.join(f).metadata().unwrap().len() > 100, "{f}");
    }
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for k in [
        "law",
        "rate_hz",
        "moving_max_abs_error_m",
        "moving_rms_error_m",
        "rest_max_abs_error_m",
        "v_in_min_v",
        "v_in_max_v",
        "v_h_min_v",
        "v_h_max_v",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    let header = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    assert!(header.starts_with("t,x_d,x,e,v_in,v_h,sigma\n"));
    std::fs::remove_dir_all(&dir).ok();
}
