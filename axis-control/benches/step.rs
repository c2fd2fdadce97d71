//! ns per control step for each law.

use axis_control::paper::Switching;
use axis_control::{
    LawConfig, PaperLaw, Reference, SampledConfig, SampledController, SampledLaw, ZohLaw,
};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn laws(c: &mut Criterion) {
    let cfg = LawConfig::default();
    let r = Reference {
        x: 25e-6,
        v: 1e-4,
        a: 1e-3,
    };
    let paper = PaperLaw::new(cfg).expect("Table I config is valid");
    c.bench_function("paper_law_29_output", |b| {
        b.iter(|| {
            paper.output(
                black_box(25.01e-6),
                black_box(1e-4),
                black_box(1e-3),
                &r,
                Switching::BoundaryLayer,
            )
        })
    });
    let mut zoh = ZohLaw::new(cfg, 10_000.0).expect("valid");
    let mut y = 0.0;
    c.bench_function("zoh_law_step", |b| {
        b.iter(|| {
            y += 1e-12;
            zoh.step(black_box(y), &r)
        })
    });
    for rate in [2_000.0, 5_000.0] {
        let mut law = SampledLaw::new(
            cfg,
            SampledConfig {
                rate_hz: rate,
                ..SampledConfig::default()
            },
        )
        .expect("valid");
        c.bench_function(&format!("sampled_law_step_{rate}hz"), |b| {
            b.iter(|| {
                y += 1e-12;
                law.step(black_box(y), &r)
            })
        });
    }
}

criterion_group!(benches, laws);
criterion_main!(benches);
