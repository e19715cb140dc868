//! The default job (`upright report`) end to end: three inversions, four 70 s closed-loop
//! runs, the 150-run robustness sweep, ten figures as SVG and PNG, the animation and the report.

use criterion::{Criterion, criterion_group, criterion_main};
use upright::progress::Progress;
use upright::study::{StudyOptions, run};

fn study(c: &mut Criterion) {
    let out = std::env::temp_dir().join(format!("upright-bench-study-{}", std::process::id()));
    let options = StudyOptions {
        out: out.clone(),
        progress: Progress::Quiet,
        ..StudyOptions::default()
    };
    c.bench_function("default job (Section 5 study)", |b| {
        b.iter(|| run(&options).expect("the study runs"))
    });
    let summary = run(&options).expect("the study runs");
    let t = &summary.timings;
    println!(
        "split of the last run: inversion {:.3} s, simulations {:.3} s, sweep {:.3} s, figures {:.3} s, total {:.3} s",
        t.inversion_s, t.simulations_s, t.sweep_s, t.figures_s, t.total_s
    );
    let _ = std::fs::remove_dir_all(out);
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = study
}
criterion_main!(benches);
