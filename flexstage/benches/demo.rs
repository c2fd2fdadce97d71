//! Real-time factor of `flexstage demo`: simulated time over wall time for the shipped plans,
//! coupled (rapier) against uncoupled physics, measured side by side in one run.
//!
//! ```text
//! cargo bench -p flexstage --bench demo
//! ```
//!
//! Prints a table after the demos' own output. "plan s" is the plan's duration (planned
//! cycles / rate); the wall time is the whole command as a user waits for it: planning, the
//! bring-up, the loop, the streamed trace and candump files and the plots. (The demo's own
//! last line reports the loop alone.) Absolute times are noisy on a shared machine; compare
//! the rows of one run.

use std::time::Instant;

use clap::Parser;
use flexstage::cli::demo::{DemoArgs, run};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    demo: DemoArgs,
}

/// Repetitions per row; the table shows the median wall time.
const REPEATS: usize = 3;

fn main() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/plans");
    let out = std::env::temp_dir().join(format!("flexstage-bench-demo-{}", std::process::id()));
    let out_arg = out.to_string_lossy().into_owned();
    let mut rows = Vec::new();
    for plan in ["quintic_50um", "circle_20um_rotation", "raster_40um"] {
        let plan_path = format!("{root}/{plan}.toml");
        for physics in ["coupled", "uncoupled"] {
            let args = Cli::parse_from([
                "demo",
                "--plan",
                &plan_path,
                "--physics",
                physics,
                "--out",
                &out_arg,
            ])
            .demo;
            let mut walls = Vec::with_capacity(REPEATS);
            for _ in 0..REPEATS {
                let t = Instant::now();
                run(&args).expect("the shipped plan runs");
                walls.push(t.elapsed().as_secs_f64());
            }
            walls.sort_by(f64::total_cmp);
            let wall = walls[REPEATS / 2];
            let summary: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(out.join("summary.json")).expect("summary written"),
            )
            .expect("summary is JSON");
            let cycles = summary["planned_cycles"].as_f64().unwrap_or(0.0);
            let rate = summary["rate_hz"].as_f64().unwrap_or(f64::NAN);
            let simulated = cycles / rate;
            rows.push(format!(
                "{plan:<28} {physics:>10} {simulated:>10.3} {wall:>10.3} {:>9.2}x",
                simulated / wall
            ));
        }
    }
    std::fs::remove_dir_all(&out).ok();
    println!(
        "\n{:<28} {:>10} {:>10} {:>10} {:>10}",
        "plan", "physics", "plan s", "wall s", "RT factor"
    );
    for r in rows {
        println!("{r}");
    }
}
