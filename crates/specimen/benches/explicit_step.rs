//! Criterion bench of one explicit step on the seed-scale DC(T) (R = 0.35 mm): bonds and
//! elements evaluated per second (`Throughput::Elements`), for the ligament region (linear
//! bonds outside a band of cohesive bonds) and for cohesive bonds everywhere.
//! `cargo bench -p fracfit-specimen --bench explicit_step`; `RAYON_NUM_THREADS=1` for one core.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fracfit_dem::explicit::{Dynamics, ExplicitSettings};
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::build;

fn one_step(c: &mut Criterion) {
    let text = include_str!("../../../examples/dct_homogeneous.json");
    let mut group = c.benchmark_group("explicit");
    for region in ["ligament", "everywhere"] {
        let set = [format!("fracture_region={region}")];
        let scene = Scene::parse(text, &set).unwrap_or_else(|e| panic!("scene: {e}"));
        let model = build(&scene).unwrap_or_else(|e| panic!("{e}"));
        let mut d = Dynamics::new(
            &model.assembly,
            &model.elements,
            ExplicitSettings::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        // A little motion so the damping and the laws do real work.
        for (k, v) in d.v.y.iter_mut().enumerate() {
            *v = 1e-3 * ((k % 7) as f64 - 3.0);
        }
        let springs = model.assembly.bonds.len() + model.elements.len();
        let counted: usize = d.lattice.element_counts.iter().sum();
        let joining = d.lattice.cross.len() + model.elements.len() - counted;
        eprintln!(
            "{region}: {} blocks, {joining} of {springs} bonds join two blocks",
            d.lattice.blocks.len()
        );
        group.throughput(Throughput::Elements(springs as u64));
        group.bench_function(
            format!(
                "one step, seed DC(T), {region}, {} particles, {springs} bonds ({} cohesive)",
                model.particles,
                model.elements.len()
            ),
            |b| b.iter(|| d.step()),
        );
    }
    group.finish();
}

criterion_group!(benches, one_step);
criterion_main!(benches);
