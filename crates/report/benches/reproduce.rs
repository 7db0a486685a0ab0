//! The whole reproduction report (`ultrapose reproduce` without the file writes): every
//! experiment, all figures and the page. Run: `cargo bench -p ultrapose-report`.
//! The target is at most 20 s on a 2-core machine (docs/benchmarks.md).

use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("report");
    g.sample_size(10);
    g.measurement_time(std::time::Duration::from_secs(60));
    g.bench_function("build (all experiments, figures, HTML)", |b| {
        b.iter(|| {
            let r = ultrapose_report::build().expect("report");
            std::hint::black_box(r.html.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
