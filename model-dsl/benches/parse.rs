//! Parsing the spherical pendulum's model file and deriving its energies from the beam.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use model_dsl::parse_model;

const SPHERICAL_PENDULUM: &str = include_str!("../models/spherical_pendulum.model");

fn parse_and_derive(c: &mut Criterion) {
    c.bench_function("spherical_pendulum: parse + energies", |b| {
        b.iter(|| {
            let model =
                parse_model(black_box(SPHERICAL_PENDULUM), "spherical_pendulum.model").unwrap();
            let energies = model.energies().unwrap();
            // Each parse adds its text to proc-macro2's per-thread source map; without this the
            // map (and the benchmark's memory) grows with every iteration.
            proc_macro2::extra::invalidate_current_thread_spans();
            energies
        });
    });
}

criterion_group!(benches, parse_and_derive);
criterion_main!(benches);
