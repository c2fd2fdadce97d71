//! Real-time factor of the demo's co-simulation ([`flexstage::cosim`]): simulated time over
//! wall time for the shipped plans, coupled (rapier) against uncoupled physics, measured side
//! by side in one run.
//!
//! ```text
//! cargo bench -p flexstage --bench demo
//! ```
//!
//! Prints a table. "plan s" is the plan's duration (planned cycles / rate); the wall time is
//! the co-simulation as the library runs it: planning and its checks, the bring-up and the
//! loop, with the trace and candump streams discarded (`flexstage demo` also writes them and
//! the plots). Absolute times are noisy on a shared machine; compare the rows of one run.

use std::path::Path;
use std::time::Instant;

use flexstage::cli::load_stage;
use flexstage::cosim::{CoSimConfig, co_simulate};
use manipulator::planner::Plan;
use manipulator::runtime::RunStreams;
use virtual_stage::PhysicsModel;

/// Repetitions per row; the table shows the median wall time.
const REPEATS: usize = 3;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/plans");
    let stage = load_stage("--stage", None).expect("the embedded stage loads");
    let mut rows = Vec::new();
    for name in ["quintic_50um", "circle_20um_rotation", "raster_40um"] {
        let plan = Plan::from_file(&root.join(format!("{name}.toml"))).expect("the plan loads");
        for (physics, model) in [
            ("coupled", PhysicsModel::Coupled),
            ("uncoupled", PhysicsModel::Uncoupled),
        ] {
            let mut config = CoSimConfig::new(stage.clone(), plan.clone());
            config.node.physics.model = model;
            let mut walls = Vec::with_capacity(REPEATS);
            let mut planned_cycles = 0;
            for _ in 0..REPEATS {
                let t = Instant::now();
                let run = co_simulate(config.clone(), RunStreams::discard())
                    .expect("the shipped plan runs");
                walls.push(t.elapsed().as_secs_f64());
                planned_cycles = run.record.summary.planned_cycles;
            }
            walls.sort_by(f64::total_cmp);
            let wall = walls[REPEATS / 2];
            let simulated = planned_cycles as f64 / config.controller.rate_hz;
            rows.push(format!(
                "{name:<28} {physics:>10} {simulated:>10.3} {wall:>10.3} {:>9.2}x",
                simulated / wall
            ));
        }
    }
    println!(
        "\n{:<28} {:>10} {:>10} {:>10} {:>10}",
        "plan", "physics", "plan s", "wall s", "RT factor"
    );
    for r in rows {
        println!("{r}");
    }
}
