//! Criterion benches of the quasi-static levels on the coarse homogeneous DC(T) (R = 1.0 mm):
//! the one-time condensation, one reduced forward run after it, and one full forward run.
//! `cargo bench -p fracfit-specimen`. Speed is compared as ratios within one run of these
//! benches (the machines are noisy); `fracfit bench` prints the same comparison with errors.

use criterion::{Criterion, criterion_group, criterion_main};
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{CondensationCache, build, simulate_cached};

fn scene(level: &str) -> Scene {
    let text = include_str!("../../../examples/dct_homogeneous.json");
    let set = vec![
        "packing.radius_mm=1.0".to_string(),
        format!("solver.level=\"{level}\""),
    ];
    Scene::parse(text, &set).unwrap_or_else(|e| panic!("scene: {e}"))
}

fn condensation(c: &mut Criterion) {
    let s = scene("reduced");
    c.bench_function("condense DC(T) R=1.0", |b| {
        b.iter(|| {
            let model = build(&s).unwrap_or_else(|e| panic!("{e}"));
            let problem = fracfit_dem::quasi_static::Problem {
                assembly: &model.assembly,
                elements: &model.elements,
                constraints: &model.constraints,
                load_group: model.load_group,
                gauge: &model.gauge,
            };
            fracfit_dem::reduced::condense(&problem).unwrap_or_else(|e| panic!("{e}"))
        });
    });
}

fn reduced_run(c: &mut Criterion) {
    let s = scene("reduced");
    let mut cache = CondensationCache::default();
    simulate_cached(&s, &mut cache, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    c.bench_function("reduced forward run DC(T) R=1.0 (condensed)", |b| {
        b.iter(|| simulate_cached(&s, &mut cache, &mut |_| {}).unwrap_or_else(|e| panic!("{e}")));
    });
}

fn full_run(c: &mut Criterion) {
    let s = scene("full");
    let mut group = c.benchmark_group("full");
    group.sample_size(10);
    group.bench_function("full forward run DC(T) R=1.0", |b| {
        b.iter(|| {
            simulate_cached(&s, &mut CondensationCache::default(), &mut |_| {})
                .unwrap_or_else(|e| panic!("{e}"))
        });
    });
    group.finish();
}

criterion_group!(benches, condensation, reduced_run, full_run);
criterion_main!(benches);
