//! Wall time of the continuous reproduction (0.8 s simulated) and of the sampled law's run.

use criterion::{Criterion, criterion_group, criterion_main};
use models::reproduce::{LawKind, RunSettings, run};
use models::scenario::Scenario;

fn reproduce(c: &mut Criterion) {
    let s = Scenario::liaw2005().expect("embedded scenario parses");
    let mut g = c.benchmark_group("reproduce_0.8s_simulated");
    g.sample_size(10);
    g.bench_function("continuous_rk45", |b| {
        b.iter(|| run(&s, LawKind::Continuous, RunSettings::default()))
    });
    g.bench_function("sampled_2khz", |b| {
        b.iter(|| {
            run(
                &s,
                LawKind::Sampled,
                RunSettings {
                    rate_hz: Some(2000.0),
                    ..RunSettings::default()
                },
            )
        })
    });
    g.finish();
}

criterion_group!(benches, reproduce);
criterion_main!(benches);
