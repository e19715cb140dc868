//! The engine's cost on a real derivation: the Euler-Lagrange terms of the spherical pendulum on a
//! cart (four coordinates), from its kinetic energy
//! `T = m/2 (xd^2 + yd^2) + m (xd Xd + yd Yd) + 2m/3 (Xd^2 + Yd^2 + (X Xd + Y Yd)^2 / (L^2 - X^2 - Y^2))`.
//!
//! "cold" runs each derivation in a fresh thread, so the arena starts empty and every node is
//! built and interned for the first time (the cost of one `upright` run); "warm" repeats it in one
//! thread, where every node already exists and the constructors end in hash-consing hits.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use symbolic::{Expr, Symbol, dag_size, frac, partial, time_derivative};

/// The Euler-Lagrange terms `d/dt dT/dq'_i` and `dT/dq_i` for the four coordinates.
fn derive() -> Vec<Expr> {
    let (m, l) = (Symbol::parameter("m").expr(), Symbol::parameter("L").expr());
    let q: Vec<Symbol> = ["x", "y", "X", "Y"]
        .iter()
        .map(|n| Symbol::coordinate(n))
        .collect();
    let qd: Vec<Symbol> = q
        .iter()
        .map(|s| s.derivative().expect("a coordinate"))
        .collect();
    let [x, y, xx, yy] = [q[0].expr(), q[1].expr(), q[2].expr(), q[3].expr()];
    let [xd, yd, xxd, yyd] = [qd[0].expr(), qd[1].expr(), qd[2].expr(), qd[3].expr()];
    let _ = (x, y);
    let t = m / 2 * (xd.powi(2) + yd.powi(2))
        + m * (xd * xxd + yd * yyd)
        + frac(2, 3).expect("nonzero")
            * m
            * (xxd.powi(2)
                + yyd.powi(2)
                + (xx * xxd + yy * yyd).powi(2) / (l.powi(2) - xx.powi(2) - yy.powi(2)));
    let mut out = Vec::with_capacity(8);
    for i in 0..4 {
        out.push(time_derivative(partial(t, qd[i])).expect("no inputs in T"));
        out.push(partial(t, q[i]));
    }
    out
}

fn engine(c: &mut Criterion) {
    let mut group = c.benchmark_group("spherical_pendulum_euler_lagrange");
    group.bench_function("cold", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                total += std::thread::spawn(|| {
                    let start = Instant::now();
                    let terms = derive();
                    let elapsed = start.elapsed();
                    black_box(terms);
                    elapsed
                })
                .join()
                .expect("the derivation does not panic");
            }
            total
        })
    });
    group.bench_function("warm", |b| b.iter(|| black_box(derive())));
    group.finish();
    let terms = derive();
    println!(
        "result: {} terms, {} distinct nodes",
        terms.len(),
        dag_size(&terms)
    );
}

criterion_group!(benches, engine);
criterion_main!(benches);
