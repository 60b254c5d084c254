//! Criterion bench of reading a test machine's export of 10⁵ rows (hold, toe, ripple,
//! negative force, time and temperature columns): `MeasuredCurve::read` against the
//! baseline of the `csv` crate only tokenising the same text, in the same run.
//! `cargo bench -p fracfit-calib --bench records`.

use criterion::{Criterion, criterion_group, criterion_main};
use fracfit_calib::curve::{MeasuredCurve, ReadOptions};
use fracfit_calib::twin::{LabRecord, lab_record};

/// A DC(T)-like curve: a line to 3.3 kN at 0.2 mm, a smooth peak, an exponential tail to
/// 3.2 mm.
fn curve() -> Vec<[f64; 2]> {
    (0..=4000)
        .map(|i| {
            let c = 3.2 * f64::from(i) / 4000.0;
            let x = c / 0.2;
            [c, 3300.0 * x * (1.0 - x).exp()]
        })
        .collect()
}

fn records(c: &mut Criterion) {
    let text = lab_record(
        &curve(),
        &LabRecord {
            sample_hz: 600.0,
            ..LabRecord::default()
        },
    );
    assert!(text.lines().count() > 100_000);
    let mut group = c.benchmark_group("lab record, 1e5 rows");
    group.sample_size(10);
    group.bench_function("baseline: csv tokenising only", |b| {
        b.iter(|| {
            let mut r = csv::ReaderBuilder::new()
                .delimiter(b'\t')
                .flexible(true)
                .has_headers(false)
                .from_reader(text.as_bytes());
            r.records().count()
        });
    });
    group.bench_function("MeasuredCurve::read", |b| {
        b.iter(|| {
            MeasuredCurve::read(&text, &ReadOptions::default())
                .map(|c| c.cmod_mm.len())
                .unwrap_or(0)
        });
    });
    group.finish();
}

criterion_group!(benches, records);
criterion_main!(benches);
