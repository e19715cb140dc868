//! The paper's simulation study (Section 5) as one job: the inversion of Section 5.1, Case 1 and
//! Case 2 of Section 5.2 under (42) and (43), the robustness sweep of Section 5.3, then Figures
//! 3-12 with their data, an animation and a report that sets the numbers beside the paper's.
//!
//! The three scenarios come from `scenarios/{case1,case2,sweep}.toml` (compiled in, so the job
//! runs from any directory; [`StudyOptions`] can point at other files).

pub mod figs;
pub mod report;
pub mod summary;
pub mod sweep;
pub mod tracked;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use runtime::control::Law;
use runtime::inversion::Inversion;

use crate::animation::{AnimatedRun, Animation, AnimationError};
use crate::figures::{FigureError, render};
use crate::progress::Progress;
use crate::scenario::{Scenario, ScenarioError, Setup};
use crate::table::TableError;
use summary::{CaseSummary, Summary, Timings};
use tracked::{Tracked, law_name};

/// The paper's Case 1 (Section 5.2), as shipped.
pub const CASE1: (&str, &str) = (
    "scenarios/case1.toml",
    include_str!("../../scenarios/case1.toml"),
);
/// The paper's Case 2 (Section 5.2), as shipped.
pub const CASE2: (&str, &str) = (
    "scenarios/case2.toml",
    include_str!("../../scenarios/case2.toml"),
);
/// The robustness sweep of Section 5.3, as shipped.
pub const SWEEP: (&str, &str) = (
    "scenarios/sweep.toml",
    include_str!("../../scenarios/sweep.toml"),
);

/// What the study job reads and where it writes.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// The output folder (created if missing).
    pub out: PathBuf,
    /// Case 1's scenario file; the shipped one if `None`.
    pub case1: Option<PathBuf>,
    /// Case 2's scenario file; the shipped one if `None`.
    pub case2: Option<PathBuf>,
    /// The sweep's scenario file; the shipped one if `None`.
    pub sweep: Option<PathBuf>,
    /// Progress output.
    pub progress: Progress,
}

impl Default for StudyOptions {
    fn default() -> Self {
        StudyOptions {
            out: PathBuf::from("out"),
            case1: None,
            case2: None,
            sweep: None,
            progress: Progress::Auto,
        }
    }
}

/// Why the study could not be completed (a falling pendulum is a result, not an error).
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A scenario is unusable, or its setup failed.
    #[error("{0}")]
    Scenario(#[from] ScenarioError),
    /// A computation on the results failed.
    #[error("{0}")]
    Numerics(String),
    /// A figure could not be drawn.
    #[error("{0}")]
    Figure(#[from] FigureError),
    /// A table could not be written.
    #[error("{0}")]
    Table(#[from] TableError),
    /// The animation could not be written.
    #[error("{0}")]
    Animation(#[from] AnimationError),
    /// A scenario's model does not have the pendulum's structure the paper's figures assume.
    #[error(
        "{origin}: the Section 5 study draws the pendulum's figures (two tracked outputs, a two-coordinate tilt, a half length `L`), but model `{model}` {why}; run it with `upright simulate` or `upright sweep` instead"
    )]
    NotThePendulum {
        /// The scenario file.
        origin: String,
        /// Its model.
        model: String,
        /// What is missing.
        why: String,
    },
    /// `upright sweep` was given a scenario without a `[sweep]` table.
    #[error(
        "{origin}: no [sweep] table; add one, e.g. `[sweep]` with `levels = {{ from = 0.05, to = 2.5, count = 30 }}` and `seeds = [0, 1, 2]`"
    )]
    NoSweep {
        /// The scenario file.
        origin: String,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// Writes `text` to `path`, with the path in the error.
pub fn write_file(path: &Path, text: &str) -> Result<(), StudyError> {
    std::fs::write(path, text).map_err(|source| StudyError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Creates the output folder.
pub fn create_dir(path: &Path) -> Result<(), StudyError> {
    std::fs::create_dir_all(path).map_err(|source| StudyError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// The levels and seeds of `setup`'s `[sweep]` table.
pub fn sweep_plan(setup: &Setup) -> Result<(Vec<f64>, Vec<u64>), StudyError> {
    let spec = setup
        .scenario
        .sweep
        .as_ref()
        .ok_or_else(|| StudyError::NoSweep {
            origin: setup.scenario.origin().to_string(),
        })?;
    Ok((spec.levels.values(), spec.seeds.clone()))
}

/// The study's figures index the state as `(x, x', y, y', X, X', Y, Y')` and draw a beam of
/// half length `L`: a scenario on another model gets an error here instead of a wrong picture.
fn pendulum_shaped(scenario: &Scenario) -> Result<(), StudyError> {
    let model = scenario.plant_model()?;
    let info = model.info();
    let why = if info.k() != 2 || info.n() != 4 {
        Some(format!(
            "has {} coordinates and {} inputs, not 4 and 2",
            info.n(),
            info.k()
        ))
    } else if model.parameter("L").is_err() {
        Some("has no parameter `L`".to_string())
    } else {
        None
    };
    match why {
        Some(why) => Err(StudyError::NotThePendulum {
            origin: scenario.origin().to_string(),
            model: info.name.to_string(),
            why,
        }),
        None => Ok(()),
    }
}

fn load(path: &Option<PathBuf>, shipped: (&str, &str)) -> Result<Scenario, StudyError> {
    Ok(match path {
        Some(p) => Scenario::load(p)?,
        None => Scenario::from_toml(shipped.1, shipped.0)?,
    })
}

/// One scenario's runs under (42) and (43).
pub struct Case {
    /// Its setup.
    pub setup: Setup,
    /// Its inversion.
    pub inversion: Inversion,
    /// Under the tracking law (42).
    pub tracking: Tracked,
    /// Under feedback alone (43).
    pub feedback: Tracked,
}

fn case(setup: Setup, inversion: Inversion) -> Result<Case, StudyError> {
    let one = |law: Law| -> Result<Tracked, StudyError> {
        let run = setup.simulate(&inversion, law, &setup.disturbances)?;
        Tracked::new(law_name(law), setup.plant.as_ref(), run, &inversion)
    };
    let (tracking, feedback) = rayon::join(|| one(Law::Tracking), || one(Law::FeedbackOnly));
    Ok(Case {
        tracking: tracking?,
        feedback: feedback?,
        setup,
        inversion,
    })
}

/// Runs the whole study and writes everything into `options.out`; returns the headline numbers
/// (also written as `summary.json`).
pub fn run(options: &StudyOptions) -> Result<Summary, StudyError> {
    let start = Instant::now();
    let progress = options.progress;
    let out = &options.out;
    create_dir(out)?;
    let scenarios = [
        load(&options.case1, CASE1)?,
        load(&options.case2, CASE2)?,
        load(&options.sweep, SWEEP)?,
    ];

    for scenario in &scenarios {
        pendulum_shaped(scenario)?;
    }

    progress.phase("stable inversion (Section 5.1)");
    let clock = Instant::now();
    let [s1, s2, s3] = scenarios.each_ref().map(Scenario::build);
    let (s1, s2, s3) = (s1?, s2?, s3?);
    let ((i1, i2), i3) = rayon::join(
        || rayon::join(|| s1.invert(), || s2.invert()),
        || s3.invert(),
    );
    let (i1, i2, i3) = (i1?, i2?, i3?);
    let inversion_s = clock.elapsed().as_secs_f64();

    progress.phase("Case 1 and Case 2 under (42) and (43) (Section 5.2)");
    let clock = Instant::now();
    let (c1, c2) = rayon::join(|| case(s1, i1), || case(s2, i2));
    let (c1, c2) = (c1?, c2?);
    let simulations_s = clock.elapsed().as_secs_f64();

    progress.phase("robustness sweep (Section 5.3)");
    let clock = Instant::now();
    let (levels, seeds) = sweep_plan(&s3)?;
    let sweep = sweep::run(&s3, &i3, &levels, &seeds, &progress)?;
    let sweep_s = clock.elapsed().as_secs_f64();

    progress.phase("figures, tables and animation");
    let clock = Instant::now();
    let t_end = c1.setup.sim.t_end;
    let coordinates = c1.setup.plant.info().coordinates;
    let labels = figs::generic_labels(c1.setup.plant.info());
    let plates = vec![
        figs::fig03(&c1.inversion, t_end)?,
        figs::fig04(&c1.inversion, c1.setup.design.as_ref())?,
        figs::fig05(
            &[
                ("Case 1", &c1.setup.disturbances),
                ("Case 2", &c2.setup.disturbances),
            ],
            coordinates,
            t_end,
        )?,
        figs::fig06(&[&c1.tracking, &c1.feedback], "Case 1"),
        figs::states(
            &c1.tracking,
            &labels,
            "fig07_states_case1",
            "Figure 7: states (solid) and references (dashed) in Case 1 under (42)",
        ),
        figs::transients(
            &c1.tracking,
            &labels,
            "fig08_transients_case1",
            "Figure 8: transients after t = 0 and t = 16 pi in Case 1 under (42)",
        ),
        figs::fig09(&[&c1.tracking, &c1.feedback], 4.0),
        figs::states(
            &c2.tracking,
            &labels,
            "fig10_states_case2",
            "Figure 10: states (solid) and references (dashed) in Case 2 under (42)",
        ),
        figs::transients(
            &c2.tracking,
            &labels,
            "fig11_transients_case2",
            "Figure 11: transients after t = 0 and t = 16 pi in Case 2 under (42)",
        ),
        figs::fig12(&sweep),
    ];
    plates
        .par_iter()
        .map(|p| -> Result<(), StudyError> {
            render(&p.figure, out)?;
            p.table.write(out, &p.figure.stem)?;
            Ok(())
        })
        .collect::<Result<Vec<()>, _>>()?;
    write_animation(&c1, &out.join("animation.html"))?;
    let figures_s = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    let mut summary = Summary {
        gain: summary::Gain::of(&c1.setup),
        r_v: summary::Rv::of(&c1.inversion)?,
        inversion: summary::InversionSummary::of(&c1.inversion),
        case1: CaseSummary::of(&c1),
        case2: CaseSummary::of(&c2),
        sweep: summary::SweepSummary::of(&sweep),
        timings: Timings {
            inversion_s,
            simulations_s,
            sweep_s,
            figures_s,
            report_s: 0.0,
            total_s: 0.0,
        },
    };
    let report_s = clock.elapsed().as_secs_f64();
    summary.timings.report_s = report_s;
    summary.timings.total_s = start.elapsed().as_secs_f64();
    report::write(out, &summary, &plates, &[&c1.setup, &c2.setup, &s3])?;
    Ok(summary)
}

/// The animation of Case 1, (42) beside (43), on a common clock.
fn write_animation(c: &Case, path: &Path) -> Result<(), StudyError> {
    let length = c
        .setup
        .plant
        .parameter("L")
        .map_err(|e| StudyError::Numerics(format!("animation: {e}")))?;
    let runs = [&c.tracking, &c.feedback];
    let samples = runs.iter().map(|r| r.t.len()).max().unwrap_or(0);
    let longest = runs
        .iter()
        .find(|r| r.t.len() == samples)
        .ok_or_else(|| StudyError::Numerics("animation: no runs".into()))?;
    let t = longest.t.clone();
    let cursor = (0..samples)
        .map(|i| {
            [
                longest.z_d[i * longest.dim],
                longest.z_d[i * longest.dim + 2],
            ]
        })
        .collect();
    let animated = runs
        .iter()
        .map(|r| {
            // A fallen run holds its last pose to the end of the clip.
            let at = |i: usize, j: usize| r.z[i.min(r.t.len() - 1) * r.dim + j];
            AnimatedRun {
                name: r.name.clone(),
                pivot: (0..samples).map(|i| [at(i, 0), at(i, 2)]).collect(),
                tilt: (0..samples).map(|i| [at(i, 4), at(i, 6)]).collect(),
                fell_at: r.fell_at(),
            }
        })
        .collect();
    crate::animation::write_html(
        &Animation {
            title: "Case 1: the spherical pendulum following the cursor".into(),
            half_length: length,
            t,
            cursor,
            runs: animated,
        },
        path,
    )?;
    Ok(())
}
