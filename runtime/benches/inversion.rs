//! Stable inversion of the paper's ellipse (35) on the spherical pendulum (Section 5.1) on a 1 ms
//! grid with 15 s pre- and post-actuation windows: about 80,000 nodes. Prints the convergence
//! report (iterations, estimated error, midpoint residual) once before timing.

use criterion::{Criterion, criterion_group, criterion_main};
use runtime::MechanicalModel;
use runtime::inversion::{InversionSettings, invert};
use runtime::trajectory::Trajectory;

fn bench(c: &mut Criterion) {
    let mut model = generated::spherical_pendulum::Model::default();
    for p in ["Cx", "Cy", "CX", "CY"] {
        model
            .set_parameter(p, 0.0)
            .unwrap_or_else(|e| panic!("{e}"));
    }
    let traj = Trajectory::paper_ellipse();
    let settings = InversionSettings {
        step: 1e-3,
        pre_window: 15.0,
        post_window: 15.0,
        ..InversionSettings::default()
    };
    let inv = invert(&model, &traj, &settings).unwrap_or_else(|e| panic!("{e}"));
    let r = inv.report();
    println!(
        "paper ellipse, 1 ms grid: {} nodes; {} coarse + {} fine iterations (rate {:.1e}); \
         last change {:.2e}, estimated error {:.1e}; midpoint residual {:.2e} at t = {:.3}",
        r.nodes,
        r.coarse_iterations,
        r.iterations,
        r.rate.unwrap_or(f64::NAN),
        r.change,
        r.error_estimate,
        r.residual,
        r.residual_t
    );
    let dynamic: &dyn MechanicalModel = &model;
    let no_residual = InversionSettings {
        check_residual: false,
        ..settings
    };
    let two_threads = InversionSettings {
        threads: 2,
        ..settings
    };
    let mut group = c.benchmark_group("inversion");
    group.sample_size(40);
    group.bench_function("paper_ellipse_1ms", |b| {
        b.iter(|| invert(&model, &traj, &settings))
    });
    group.bench_function("paper_ellipse_1ms_no_residual_check", |b| {
        b.iter(|| invert(&model, &traj, &no_residual))
    });
    group.bench_function("paper_ellipse_1ms_dyn", |b| {
        b.iter(|| invert(dynamic, &traj, &settings))
    });
    group.bench_function("paper_ellipse_1ms_2_threads", |b| {
        b.iter(|| invert(&model, &traj, &two_threads))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
