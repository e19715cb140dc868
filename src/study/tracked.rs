//! A closed-loop run set beside its references, sample by sample, and the RMS measures of
//! Section 5 ((48)-(50)) taken from it.

use runtime::MechanicalModel;
use runtime::control::state_from;
use runtime::inversion::Inversion;
use runtime::metrics;
use runtime::simulate::{Run, Termination};
use runtime::trajectory::Side;

use super::StudyError;

/// One run with its references: the state `z` (ordered `(xi, zeta)`, as the controller sees it),
/// the desired state `z_d` of the inversion, and the inputs, on the run's sample times.
#[derive(Clone, Debug)]
pub struct Tracked {
    /// A label for legends and tables, e.g. `"tracking (42)"`.
    pub name: String,
    /// Sample times (s).
    pub t: Vec<f64>,
    /// State samples, `dim` per sample.
    pub z: Vec<f64>,
    /// Desired state samples `z_d(t)`, `dim` per sample.
    pub z_d: Vec<f64>,
    /// Inputs applied, `inputs` per sample.
    pub u: Vec<f64>,
    /// Exogenous generalized forces `v_f`, one per coordinate per sample.
    pub vf: Vec<f64>,
    /// State dimension `2n`.
    pub dim: usize,
    /// Number of inputs `k`.
    pub inputs: usize,
    /// Number of coordinates `n`.
    pub coordinates: usize,
    /// How the run ended.
    pub termination: Termination,
    /// Right-hand side evaluations the integrator spent.
    pub rhs_evaluations: usize,
}

impl Tracked {
    /// Pairs `run` (of a plant with `model`'s coordinates) with the references of `inversion`.
    pub fn new(
        name: &str,
        model: &dyn MechanicalModel,
        run: Run,
        inversion: &Inversion,
    ) -> Result<Tracked, StudyError> {
        let info = model.info();
        let (n, k) = (info.n(), info.k());
        let dim = 2 * n;
        let samples = run.t.len();
        let mut z = vec![0.0; dim * samples];
        let mut z_d = vec![0.0; dim * samples];
        let mut v = vec![0.0; k];
        for (i, &t) in run.t.iter().enumerate() {
            state_from(
                model,
                &run.q[n * i..n * (i + 1)],
                &run.qd[n * i..n * (i + 1)],
                &mut z[dim * i..dim * (i + 1)],
            );
            inversion
                .desired_into(t, Side::After, &mut z_d[dim * i..dim * (i + 1)], &mut v)
                .map_err(|e| StudyError::Numerics(format!("reference at t = {t}: {e}")))?;
        }
        Ok(Tracked {
            name: name.to_string(),
            t: run.t,
            z,
            z_d,
            u: run.u,
            vf: run.vf,
            dim,
            inputs: k,
            coordinates: n,
            termination: run.termination,
            rhs_evaluations: run.stats.rhs_evaluations,
        })
    }

    /// Component `j` of the state, over time.
    pub fn state(&self, j: usize) -> Vec<f64> {
        column(&self.z, self.dim, j)
    }

    /// Component `j` of the desired state, over time.
    pub fn desired(&self, j: usize) -> Vec<f64> {
        column(&self.z_d, self.dim, j)
    }

    /// The tracking error `z_j - z_d,j`, over time.
    pub fn error(&self, j: usize) -> Vec<f64> {
        self.z
            .chunks_exact(self.dim)
            .zip(self.z_d.chunks_exact(self.dim))
            .map(|(z, d)| z[j] - d[j])
            .collect()
    }

    /// Input `i`, over time.
    pub fn input(&self, i: usize) -> Vec<f64> {
        column(&self.u, self.inputs, i)
    }

    /// Exogenous force on coordinate `i`, over time.
    pub fn exogenous(&self, i: usize) -> Vec<f64> {
        column(&self.vf, self.coordinates, i)
    }

    /// When the pendulum fell, if it did.
    pub fn fell_at(&self) -> Option<f64> {
        match self.termination {
            Termination::Completed => None,
            Termination::Fell { t, .. } => Some(t),
        }
    }

    /// The RMS of the position errors of the actuated coordinates over `window`: (49),
    /// `RMS_xe_ye`, for the pendulum. `None` if the run ended before the window did.
    pub fn rms_actuated(&self, window: (f64, f64)) -> Option<f64> {
        let components: Vec<usize> = (0..self.inputs).map(|a| 2 * a).collect();
        self.rms_errors(&components, window)
    }

    /// The RMS of the position errors of the unactuated coordinates over `window`: (50),
    /// `RMS_Xe_Ye`, for the pendulum.
    pub fn rms_unactuated(&self, window: (f64, f64)) -> Option<f64> {
        let components: Vec<usize> = (self.inputs..self.coordinates).map(|c| 2 * c).collect();
        self.rms_errors(&components, window)
    }

    /// `sqrt(sum_j ms(z_j - z_d,j))` over `window` for the state components `components`.
    pub fn rms_errors(&self, components: &[usize], window: (f64, f64)) -> Option<f64> {
        self.covers(window)?;
        let mut sum = 0.0;
        for &j in components {
            sum += metrics::mean_square(&self.t, &self.error(j), window.0, window.1).ok()?;
        }
        Some(sum.sqrt())
    }

    /// The RMS of all inputs over `window`: (48), `RMS_FxFy`, for the pendulum.
    pub fn rms_inputs(&self, window: (f64, f64)) -> Option<f64> {
        self.covers(window)?;
        let mut sum = 0.0;
        for i in 0..self.inputs {
            sum += metrics::mean_square(&self.t, &self.input(i), window.0, window.1).ok()?;
        }
        Some(sum.sqrt())
    }

    /// The transient of the output-error magnitude after `after` (until `until`): its peak and
    /// when it is back below `threshold` for good.
    pub fn output_transient(
        &self,
        outputs: (usize, usize),
        after: f64,
        until: f64,
        threshold: f64,
    ) -> Option<metrics::Transient> {
        let magnitude: Vec<f64> = self
            .error(outputs.0)
            .iter()
            .zip(self.error(outputs.1))
            .map(|(a, b)| a.hypot(b))
            .collect();
        metrics::transient(&self.t, &magnitude, after, until, threshold).ok()
    }

    fn covers(&self, window: (f64, f64)) -> Option<()> {
        let first = *self.t.first()?;
        let last = *self.t.last()?;
        (first <= window.0 && last >= window.1 - 1e-9 && self.fell_at().is_none()).then_some(())
    }
}

/// The label of a law in legends, tables and the report.
pub fn law_name(law: runtime::control::Law) -> &'static str {
    match law {
        runtime::control::Law::Tracking => "tracking (42)",
        runtime::control::Law::FeedbackOnly => "feedback only (43)",
    }
}

/// Column `j` of a row-major table with `width` columns.
pub fn column(table: &[f64], width: usize, j: usize) -> Vec<f64> {
    table.chunks_exact(width).map(|row| row[j]).collect()
}
