//! `--sweep N`: the same run on N plants drawn uniformly inside the bounds (12).

use crate::pea::PeaParams;
use crate::scenario::Scenario;
use axis_control::{Bounds, PlantEstimate};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use super::simulate::{LawKind, ReproduceError, RunSettings, prepare, simulate};

/// One plant of a sweep and what it gave.
#[derive(Debug, Clone, Serialize)]
pub struct SweepCase {
    /// The plant drawn.
    pub plant: PeaParamsOut,
    /// max |e| while moving, m (NaN if the run failed).
    pub moving_max_abs_error_m: f64,
    /// max |e| at rest, m.
    pub rest_max_abs_error_m: f64,
    /// Lowest and highest v_in, V.
    pub v_in_range_v: [f64; 2],
    /// Why the run failed, if it did.
    pub failure: Option<String>,
}

/// Serializable copy of a plant.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PeaParamsOut {
    /// V·s²/m.
    pub m: f64,
    /// V·s/m.
    pub b: f64,
    /// V/m.
    pub k: f64,
}

/// The sweep's result (written as `sweep.json`).
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    /// The law swept.
    pub law: String,
    /// Plants run.
    pub plants: usize,
    /// Seed of the draw.
    pub seed: u64,
    /// Runs that failed or diverged.
    pub failures: usize,
    /// Worst moving max |e| over the plants that ran, m.
    pub worst_moving_max_abs_error_m: f64,
    /// Worst rest max |e|, m.
    pub worst_rest_max_abs_error_m: f64,
    /// The plant behind the worst moving error.
    pub worst_plant: Option<PeaParamsOut>,
    /// Every case.
    pub cases: Vec<SweepCase>,
}

/// One plant drawn uniformly inside the bounds (12) around `e`: m̂ ± δm, b̂ ± δb (not below 0),
/// k̂ ± δk, so [`axis_control::bound_violations`] finds nothing in it.
pub fn draw_plant(rng: &mut StdRng, e: &PlantEstimate, b: &Bounds) -> PeaParams {
    let mut draw = |c: f64, d: f64| {
        if d > 0.0 {
            rng.random_range(c - d..=c + d)
        } else {
            c
        }
    };
    PeaParams {
        m: draw(e.m, b.dm),
        b: draw(e.b, b.db).max(0.0),
        k: draw(e.k, b.dk),
    }
}

/// Runs `law` on `n` plants drawn inside (12) around the estimates. The scenario's own checks
/// (including the stability check at its vertices) run first, so a refused configuration
/// fails the whole sweep before any plant is drawn.
pub fn sweep(
    scenario: &Scenario,
    law: LawKind,
    settings: RunSettings,
    n: usize,
    seed: u64,
    mut progress: impl FnMut(usize),
) -> Result<SweepReport, ReproduceError> {
    // Checks once, before any plant is drawn: a refused configuration fails the whole sweep.
    let prepared = prepare(scenario, law, settings)?;
    let mut rng = StdRng::seed_from_u64(seed);
    let mut cases = Vec::with_capacity(n);
    for i in 0..n {
        let plant = draw_plant(&mut rng, &scenario.law.estimate, &scenario.law.bounds);
        let out = PeaParamsOut {
            m: plant.m,
            b: plant.b,
            k: plant.k,
        };
        cases.push(match simulate(&prepared, Some(plant)) {
            Ok(o) => SweepCase {
                plant: out,
                // A missing window (none in the scenario) reads as NaN: `null` in sweep.json.
                moving_max_abs_error_m: o.summary.moving_max_abs_error_m.unwrap_or(f64::NAN),
                rest_max_abs_error_m: o.summary.rest_max_abs_error_m.unwrap_or(f64::NAN),
                v_in_range_v: [o.summary.v_in_min_v, o.summary.v_in_max_v],
                failure: (!o.summary.voltage_within_limits)
                    .then(|| "voltage reached an amplifier limit".into()),
            },
            Err(err) => SweepCase {
                plant: out,
                moving_max_abs_error_m: f64::NAN,
                rest_max_abs_error_m: f64::NAN,
                v_in_range_v: [f64::NAN, f64::NAN],
                failure: Some(err.to_string()),
            },
        });
        progress(i + 1);
    }
    let ok = cases
        .iter()
        .filter(|c| c.moving_max_abs_error_m.is_finite());
    let worst = ok.clone().max_by(|a, b| {
        a.moving_max_abs_error_m
            .total_cmp(&b.moving_max_abs_error_m)
    });
    Ok(SweepReport {
        law: law.name().into(),
        plants: n,
        seed,
        failures: cases.iter().filter(|c| c.failure.is_some()).count(),
        worst_moving_max_abs_error_m: worst.map_or(f64::NAN, |c| c.moving_max_abs_error_m),
        worst_rest_max_abs_error_m: ok.map(|c| c.rest_max_abs_error_m).fold(0.0, f64::max),
        worst_plant: worst.map(|c| c.plant),
        cases,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_drawn_plant_is_inside_the_bounds() {
        let law = axis_control::LawConfig::default();
        // Table I, and a box whose damping interval reaches below 0 (b is then clamped to 0).
        let wide = Bounds {
            db: 20.0,
            ..law.bounds
        };
        let mut rng = StdRng::seed_from_u64(2005);
        for bounds in [law.bounds, wide] {
            for _ in 0..20_000 {
                let p = draw_plant(&mut rng, &law.estimate, &bounds);
                let plant = PlantEstimate {
                    m: p.m,
                    b: p.b,
                    k: p.k,
                };
                let v = axis_control::bound_violations(&plant, &law.estimate, &bounds);
                assert!(v.is_empty(), "{p:?}: {:?}", v.iter().collect::<Vec<_>>());
            }
        }
    }
}
