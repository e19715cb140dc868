//! The headline numbers of the study, beside the paper's: what `summary.json` holds and the
//! report's table is made of.

use serde::Serialize;

use runtime::inversion::Inversion;
use runtime::trajectory::Side;

use super::figs::KINK;
use super::sweep::Sweep;
use super::{Case, StudyError};
use crate::scenario::Setup;

/// The LQR gain (41), corrected by ERRATA item 4: `K = [[-10, -10.433, 0, 0, -177.785,
/// -36.139, 0, 0], [0, 0, -10, -10.433, 0, 0, -177.785, -36.139]]`.
pub const ERRATA_GAIN: [[f64; 8]; 2] = [
    [-10.0, -10.433, 0.0, 0.0, -177.785, -36.139, 0.0, 0.0],
    [0.0, 0.0, -10.0, -10.433, 0.0, 0.0, -177.785, -36.139],
];

/// The LQR design of Section 4.4.
#[derive(Clone, Debug, Serialize)]
pub struct Gain {
    /// `K` of `v = -K z`, row by row.
    pub k: Vec<Vec<f64>>,
    /// The closed-loop eigenvalues of `A - B K`, as `(re, im)`.
    pub closed_loop_eigenvalues: Vec<(f64, f64)>,
    /// The largest `|K - K_errata|` over `max |K_errata|` (when the shapes match).
    pub relative_difference_to_errata: Option<f64>,
    /// The relative Riccati residual of the solution.
    pub riccati_residual: f64,
}

impl Gain {
    /// The gain of `setup`'s design.
    pub fn of(setup: &Setup) -> Gain {
        let k = &setup.lqr.k;
        let rows: Vec<Vec<f64>> = (0..k.nrows())
            .map(|i| (0..k.ncols()).map(|j| k[(i, j)]).collect())
            .collect();
        let difference = (k.nrows() == 2 && k.ncols() == 8).then(|| {
            let mut worst: f64 = 0.0;
            for (i, row) in ERRATA_GAIN.iter().enumerate() {
                for (j, &e) in row.iter().enumerate() {
                    worst = worst.max((k[(i, j)] - e).abs());
                }
            }
            let scale = ERRATA_GAIN
                .iter()
                .flatten()
                .fold(0.0_f64, |m, x| m.max(x.abs()));
            worst / scale
        });
        Gain {
            k: rows,
            closed_loop_eigenvalues: setup
                .lqr
                .closed_loop_eigenvalues
                .iter()
                .map(|l| (l.re, l.im))
                .collect(),
            relative_difference_to_errata: difference,
            riccati_residual: setup.lqr.residual,
        }
    }
}

/// The bound `r_v` on the feedforward of Section 4.3 (ERRATA items 5 and 10).
#[derive(Clone, Debug, Serialize)]
pub struct Rv {
    /// `sup_t |v_ff(t)|` (m/s^2): the true bound.
    pub sup_norm: f64,
    /// `sqrt(sum_i (sup_t |v_ff,i|)^2)` (m/s^2): the componentwise bound the paper prints as 1.12.
    pub componentwise: f64,
}

impl Rv {
    /// Both bounds over the inversion's window, sampled every millisecond.
    pub fn of(inversion: &Inversion) -> Result<Rv, StudyError> {
        let (t0, t1) = inversion.window();
        let (mut z, mut v) = (
            vec![0.0; inversion.state_dim()],
            vec![0.0; inversion.input_dim()],
        );
        let mut sup: f64 = 0.0;
        let mut per = vec![0.0_f64; v.len()];
        let steps = ((t1 - t0) / 1e-3).ceil() as usize;
        for i in 0..=steps {
            let t = t0 + (t1 - t0) * i as f64 / steps as f64;
            for side in [Side::Before, Side::After] {
                inversion
                    .desired_into(t, side, &mut z, &mut v)
                    .map_err(|e| StudyError::Numerics(format!("r_v at t = {t}: {e}")))?;
                sup = sup.max(v.iter().map(|x| x * x).sum::<f64>().sqrt());
                for (p, x) in per.iter_mut().zip(&v) {
                    *p = p.max(x.abs());
                }
            }
        }
        Ok(Rv {
            sup_norm: sup,
            componentwise: per.iter().map(|x| x * x).sum::<f64>().sqrt(),
        })
    }
}

/// The inversion's convergence, from its report.
#[derive(Clone, Debug, Serialize)]
pub struct InversionSummary {
    /// Picard iterations on the fine grid.
    pub iterations: usize,
    /// Iterations on the coarse grid before them.
    pub coarse_iterations: usize,
    /// Observed contraction rate, if measurable.
    pub rate: Option<f64>,
    /// Last change between iterates (sup norm).
    pub change: f64,
    /// Estimated distance to the fixed point.
    pub error_estimate: f64,
    /// Largest residual of `zeta_d' = s(zeta_d, xi_d, v_ff)` at interval midpoints.
    pub residual: f64,
    /// Grid nodes.
    pub nodes: usize,
    /// The pre- and post-actuation window `(t_start, t_end)` (s).
    pub window: (f64, f64),
    /// Eigenvalues of the internal dynamics' linearization `(re, im)`, (27)-(29).
    pub internal_eigenvalues: Vec<(f64, f64)>,
}

impl InversionSummary {
    /// From the inversion's report.
    pub fn of(inversion: &Inversion) -> InversionSummary {
        let r = inversion.report();
        InversionSummary {
            iterations: r.iterations,
            coarse_iterations: r.coarse_iterations,
            rate: r.rate,
            change: r.change,
            error_estimate: r.error_estimate,
            residual: r.residual,
            nodes: r.nodes,
            window: inversion.window(),
            internal_eigenvalues: inversion.split().eigenvalues.clone(),
        }
    }
}

/// One law's run in one case.
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// The law's label.
    pub law: String,
    /// `RMS_xe_ye` (49) over the metrics window (m).
    pub rms_outputs: Option<f64>,
    /// `RMS_Xe_Ye` (50) (m).
    pub rms_tilt: Option<f64>,
    /// `RMS_FxFy` (48) (N).
    pub rms_inputs: Option<f64>,
    /// When it fell, if it did (s).
    pub fell_at: Option<f64>,
    /// The output-error transient after `t = 0`.
    pub transient_start: Option<TransientSummary>,
    /// The same after the kink at `16 pi`.
    pub transient_kink: Option<TransientSummary>,
    /// Right-hand side evaluations the integrator spent.
    pub rhs_evaluations: usize,
}

/// A transient of the output error `|(x_e, y_e)|` (Figures 8, 11).
#[derive(Clone, Debug, Serialize)]
pub struct TransientSummary {
    /// Its peak (m).
    pub peak: f64,
    /// When the peak occurs (s).
    pub peak_time: f64,
    /// The band it must return to (m): twice the run's `RMS_xe_ye`, at least 1 mm, because
    /// under disturbances the error never settles to zero.
    pub threshold: f64,
    /// How long after the instant it is first back inside the band after its peak (s), if it
    /// is (later disturbance bursts may leave the band again; that is not the transient).
    pub settles_after: Option<f64>,
}

/// A case under both laws.
#[derive(Clone, Debug, Serialize)]
pub struct CaseSummary {
    /// The scenario's name.
    pub scenario: String,
    /// The metrics window (s).
    pub window: (f64, f64),
    /// Under (42).
    pub tracking: RunSummary,
    /// Under (43).
    pub feedback: RunSummary,
}

impl CaseSummary {
    /// The numbers of both runs of `case`.
    pub fn of(case: &Case) -> CaseSummary {
        let window = case.setup.window;
        let t_end = case.setup.sim.t_end;
        let one = |r: &super::tracked::Tracked| {
            let threshold = r.rms_actuated(window).map_or(1e-3, |x| (2.0 * x).max(1e-3));
            let transient = |after: f64, until: f64| {
                (until > after)
                    .then(|| r.output_transient((0, 2), after, until, threshold))
                    .flatten()
                    .map(|tr| TransientSummary {
                        peak: tr.peak,
                        peak_time: tr.peak_time,
                        threshold,
                        settles_after: tr.below_after_peak.map(|t| t - after),
                    })
            };
            RunSummary {
                law: r.name.clone(),
                rms_outputs: r.rms_actuated(window),
                rms_tilt: r.rms_unactuated(window),
                rms_inputs: r.rms_inputs(window),
                fell_at: r.fell_at(),
                transient_start: transient(0.0, KINK.min(t_end)),
                transient_kink: transient(KINK, t_end),
                rhs_evaluations: r.rhs_evaluations,
            }
        };
        CaseSummary {
            scenario: case.setup.scenario.name.clone(),
            window,
            tracking: one(&case.tracking),
            feedback: one(&case.feedback),
        }
    }
}

/// The robustness sweep's summary.
#[derive(Clone, Debug, Serialize)]
pub struct SweepSummary {
    /// Runs in the sweep.
    pub runs: usize,
    /// Disturbance levels.
    pub levels: usize,
    /// Seeds per level.
    pub seeds: usize,
    /// Of which fell.
    pub fell: usize,
    /// Slope of `RMS_xe_ye` against `RMS_Delta12,22` (47) below 0.9 N (m/N); paper: about 0.75.
    pub slope_outputs: Option<f64>,
    /// Slope of `RMS_Xe_Ye` (m/N); paper: about 0.046.
    pub slope_tilt: Option<f64>,
    /// Lowest `RMS_Delta12,22` (47) at which some seed fell (N); paper: about 1.6.
    pub first_fall: Option<f64>,
    /// Lowest `RMS_Delta12,22` from which every run fell (N).
    pub all_fall: Option<f64>,
    /// Largest `RMS_Xe_Ye` of a run that stayed up (m).
    pub largest_tilt_standing: Option<f64>,
}

impl SweepSummary {
    /// From the sweep.
    pub fn of(sweep: &Sweep) -> SweepSummary {
        let mut levels: Vec<f64> = sweep.points.iter().map(|p| p.level).collect();
        levels.dedup();
        let mut seeds: Vec<u64> = sweep.points.iter().map(|p| p.seed).collect();
        seeds.sort_unstable();
        seeds.dedup();
        SweepSummary {
            runs: sweep.points.len(),
            levels: levels.len(),
            seeds: seeds.len(),
            fell: sweep.points.iter().filter(|p| p.fell_at.is_some()).count(),
            slope_outputs: sweep.slope_outputs,
            slope_tilt: sweep.slope_tilt,
            first_fall: sweep.first_fall,
            all_fall: sweep.all_fall,
            largest_tilt_standing: sweep.largest_tilt_standing,
        }
    }
}

/// Wall time of the job's phases (s).
#[derive(Clone, Debug, Serialize)]
pub struct Timings {
    /// Building the setups and inverting.
    pub inversion_s: f64,
    /// Case 1 and Case 2 runs.
    pub simulations_s: f64,
    /// The robustness sweep.
    pub sweep_s: f64,
    /// Figures, tables and the animation.
    pub figures_s: f64,
    /// Collecting the summary.
    pub report_s: f64,
    /// The whole job.
    pub total_s: f64,
}

/// Everything the report quotes.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// The LQR gain.
    pub gain: Gain,
    /// The feedforward bound.
    pub r_v: Rv,
    /// The inversion of Case 1's trajectory.
    pub inversion: InversionSummary,
    /// Case 1.
    pub case1: CaseSummary,
    /// Case 2.
    pub case2: CaseSummary,
    /// The sweep.
    pub sweep: SweepSummary,
    /// Wall times.
    pub timings: Timings,
}
