//! One evaluation of the generated spherical pendulum's functions, at a typical point inside U.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use generated::spherical_pendulum as sp;

fn equations(c: &mut Criterion) {
    let p = sp::Params::default();
    let q = [0.3, -0.2, 0.05, -0.03];
    let qd = [0.4, 0.1, -0.2, 0.15];
    let u = [0.7, -0.4];
    let vf = [0.01, -0.02, 0.003, 0.001];
    let zeta = [q[2], qd[2], q[3], qd[3]];
    let xi = [q[0], qd[0], q[1], qd[1]];
    let v = [0.5, -0.3];
    let mut g = c.benchmark_group("spherical_pendulum");
    // The harness's own cost, to read the others against: a function of the accelerations'
    // signature that only reads its inputs, with the same `black_box`es around it.
    g.bench_function("harness_floor", |b| {
        b.iter(|| {
            floor(
                black_box(&p),
                black_box(&q),
                black_box(&qd),
                black_box(&u),
                black_box(&vf),
            )
        })
    });
    g.bench_function("accelerations", |b| {
        b.iter(|| {
            sp::accelerations(
                black_box(&p),
                black_box(&q),
                black_box(&qd),
                black_box(&u),
                black_box(&vf),
            )
        })
    });
    g.bench_function("input_for", |b| {
        b.iter(|| {
            sp::input_for(
                black_box(&p),
                black_box(&q),
                black_box(&qd),
                black_box(&v),
                black_box(&vf),
            )
        })
    });
    g.bench_function("internal_dynamics", |b| {
        b.iter(|| {
            sp::internal_dynamics(
                black_box(&p),
                black_box(&zeta),
                black_box(&xi),
                black_box(&v),
                black_box(&vf),
            )
        })
    });
    g.bench_function("internal_jacobian", |b| {
        b.iter(|| {
            sp::internal_jacobian(
                black_box(&p),
                black_box(&zeta),
                black_box(&xi),
                black_box(&v),
                black_box(&vf),
            )
        })
    });
    g.bench_function("h_blocks", |b| {
        b.iter(|| sp::h_blocks(black_box(&p), black_box(&q), black_box(&qd), black_box(&vf)))
    });
    g.finish();
}

/// Reads one value of each input and does one addition with each, as cheaply as a function of
/// the accelerations' signature can still depend on all of them.
fn floor(
    p: &sp::Params,
    q: &[f64; 4],
    qd: &[f64; 4],
    u: &[f64; 2],
    vf: &[f64; 4],
) -> Result<[f64; 4], runtime::EvalError> {
    Ok([p.m + q[2], qd[2] + u[0], vf[2] + q[3], qd[3]])
}

criterion_group!(benches, equations);
criterion_main!(benches);
