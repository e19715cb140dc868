//! Time to parse, derive and emit everything for the spherical pendulum, on one thread as the
//! build script does it and on two: each iteration in a fresh thread, so that the expression arena
//! starts empty every time, and with the build script's allocator. On two threads each iteration
//! finds the helper its predecessor's left standing by (only the warm-up's first spawns one).

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};

// As in `generated/build.rs`, which this measures.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The time `iters` runs of `run(source)` take, each in a fresh thread (a fresh arena), thread
/// start excluded.
fn in_fresh_threads(
    iters: u64,
    source: &str,
    run: impl Fn(&str) + Copy + Send + 'static,
) -> Duration {
    (0..iters)
        .map(|_| {
            let src = source.to_string();
            std::thread::spawn(move || {
                let start = Instant::now();
                run(&src);
                start.elapsed()
            })
            .join()
            .expect("bench thread")
        })
        .sum()
}

fn pipeline(c: &mut Criterion) {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../model-dsl/models/spherical_pendulum.model");
    let source = std::fs::read_to_string(&path).expect("the model file");
    let mut group = c.benchmark_group("spherical_pendulum");
    for threads in [1, 2] {
        let name = format!("parse+derive+emit (fresh arena, {threads} thread(s))");
        let run = move |src: &str| generate(src, threads);
        group.bench_function(name, |b| {
            b.iter_custom(|n| in_fresh_threads(n, &source, run))
        });
    }
    group.bench_function("parse+derive (fresh arena)", |b| {
        b.iter_custom(|n| {
            in_fresh_threads(n, &source, |src| {
                let model =
                    model_dsl::parse_model(src, "spherical_pendulum.model").expect("parses");
                let eq = codegen::Equations::derive(&model).expect("derives");
                std::hint::black_box(eq.mass_matrix.len());
            })
        })
    });
    group.finish();
}

fn generate(src: &str, threads: usize) {
    let g =
        codegen::generate_from_source(src, "spherical_pendulum.model", threads).expect("generates");
    std::hint::black_box(g.code.len());
}

criterion_group!(benches, pipeline);
criterion_main!(benches);
