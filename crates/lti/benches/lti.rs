//! Benchmarks mirroring `src`: c2d (ZOH via expm), Van Loan, Lyapunov, DARE and RST design.
//!
//! Run briefly with `cargo bench -p ultrapose-lti --bench lti -- --quick`.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use std::hint::black_box;
use ultrapose_lti::*;

/// A fixed, well-conditioned stable n x n test matrix (deterministic, no RNG needed).
fn test_matrix(n: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| {
        let x = ((i * 7 + j * 13) % 11) as f64 / 11.0 - 0.5;
        if i == j { x - 2.0 } else { 0.6 * x }
    })
}

fn bench_c2d(c: &mut Criterion) {
    let g = TransferFunction::continuous(&[1.0], &[1.0, 0.0, 0.0]).unwrap();
    c.bench_function("c2d_zoh_tf_double_integrator", |b| {
        b.iter(|| black_box(&g).c2d(0.02, Method::ZeroOrderHold).unwrap())
    });
    let a = test_matrix(6);
    let sys = StateSpace::new(
        a,
        DMatrix::from_element(6, 2, 0.3),
        DMatrix::from_element(2, 6, 1.0),
        DMatrix::zeros(2, 2),
        TimeBase::Continuous,
    )
    .unwrap();
    c.bench_function("c2d_zoh_ss_6x2", |b| {
        b.iter(|| black_box(&sys).c2d(0.02, Method::ZeroOrderHold).unwrap())
    });
    let q = DMatrix::identity(6, 6);
    c.bench_function("van_loan_6", |b| {
        b.iter(|| van_loan(black_box(&sys.a), black_box(&q), 0.02).unwrap())
    });
}

fn bench_lyap_dare(c: &mut Criterion) {
    let a = test_matrix(6);
    let q = DMatrix::identity(6, 6);
    c.bench_function("lyap_continuous_6", |b| {
        b.iter(|| lyap_continuous(black_box(&a), black_box(&q)).unwrap())
    });
    let ad = van_loan(&a, &q, 0.1).unwrap();
    c.bench_function("lyap_discrete_6", |b| {
        b.iter(|| lyap_discrete(black_box(&ad.ad), black_box(&q)).unwrap())
    });
    let b_in = DMatrix::from_fn(6, 2, |i, j| ((i + 2 * j) % 3) as f64 - 1.0);
    let r = DMatrix::identity(2, 2);
    // Make it open-loop unstable so the DARE does real work.
    let a_unst = &ad.ad * 1.3;
    c.bench_function("dare_6x2", |b| {
        b.iter(|| dare(black_box(&a_unst), black_box(&b_in), &q, &r).unwrap())
    });
    let c_out = DMatrix::from_fn(3, 6, |i, j| if i == j % 3 { 1.0 } else { 0.0 });
    let rr = DMatrix::identity(3, 3) * 0.01;
    c.bench_function("kalman_6x3", |b| {
        b.iter(|| kalman_discrete(black_box(&ad.ad), black_box(&c_out), &ad.qd, &rr).unwrap())
    });
}

fn bench_rst(c: &mut Criterion) {
    // The thesis's inner design (Sec. 3.2.3) as an lti-only benchmark.
    let ts = 0.02;
    let plant =
        TransferFunction::discrete(&[ts * ts / 2.0, ts * ts / 2.0], &[1.0, -2.0, 1.0, 0.0], ts)
            .unwrap();
    let zc = (-2.0 * std::f64::consts::PI * 2.0 * ts).exp();
    let am = &Poly::monomial(1) * &Poly::from_roots(&[zc, zc]);
    let ao = &Poly::monomial(1) * &Poly::from_roots(&[(-8.0 * ts).exp()]);
    let spec = RstSpec::new(am, ao);
    c.bench_function("rst_place_inner_thesis", |b| {
        b.iter(|| rst_place(black_box(&plant), black_box(&spec)).unwrap())
    });
    let p = Poly::from_roots(&[0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7, 0.8]);
    c.bench_function("poly_roots_deg8", |b| {
        b.iter(|| black_box(&p).roots().unwrap())
    });
}

fn bench_filter(c: &mut Criterion) {
    let tf =
        TransferFunction::discrete(&[296.89, -278.63, 0.0], &[1.0, -0.4077, 0.0557], 0.02).unwrap();
    let f = DiscreteFilter::from_tf(&tf).unwrap();
    let mut s = f.new_state();
    c.bench_function("df2t_step_order2", |b| {
        b.iter(|| f.step(&mut s, black_box(0.1)))
    });
}

criterion_group!(benches, bench_c2d, bench_lyap_dare, bench_rst, bench_filter);
criterion_main!(benches);
