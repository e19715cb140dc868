//! Nonlinear stable inversion (Sections 2.3-2.5 and 4.3 of the paper): the bounded, non-causal
//! solution `zeta_d` of the internal dynamics `zeta' = s(zeta, Y_d)` (7), (26) driven by the
//! desired outputs, and with it the desired state `z_d = (xi_d, zeta_d)` and the feedforward
//! `v_ff = y_d''` of (39)-(42), for any [`MechanicalModel`] whose outputs are its actuated
//! coordinates.
//!
//! The steps, each computed from the generated model:
//!
//! 1. `A_zeta = ds/dzeta` at the equilibrium `zeta = 0, xi = 0, v = 0` (27) from the generated
//!    Jacobian, its hyperbolicity check and the real similarity `P` with
//!    `P^-1 A_zeta P = diag(A_s, A_u)` (9), (28)-(29): [`HyperbolicSplit`].
//! 2. In `eta = P^-1 zeta` the dynamics read `eta' = A_eta eta + psi(eta, Y_d)` with
//!    `psi = P^-1 s(P eta, Y_d) - A_eta eta` (30) (ERRATA item 7: `psi` is computed from `P`, not
//!    from the printed formula).
//! 3. The Picard-like iteration (10)-(11), (33)-(34) on a time grid covering the trajectory plus a
//!    pre-actuation and a post-actuation window: `eta_s` flows forward with `e^(A_s (t - tau))`,
//!    `eta_u` backward with `Phi_u(t, tau) = e^(A_u (t - tau))`, which decays for `tau > t`
//!    (ERRATA item 8). Over each grid interval `psi` is taken linear between its end values, and
//!    the convolutions are then integrated exactly:
//!    `eta_s(t+h) = e^(A_s h) eta_s(t) + h (phi_1 - phi_2)(A_s h) psi(t) + h phi_2(A_s h) psi(t+h)`
//!    and, with `B = -A_u`,
//!    `eta_u(t) = e^(B h) eta_u(t+h) - h phi_2(B h) psi(t) - h (phi_1 - phi_2)(B h) psi(t+h)`.
//!    The coefficient matrices are computed once per distinct step; each iteration is O(N).
//!    Outside the window `psi` is taken constant, which gives the end conditions
//!    `eta_s(T0) = -A_s^-1 psi_s(T0)` and `eta_u(T1) = -A_u^-1 psi_u(T1)` (both 0 at rest).
//! 4. Grid nodes sit exactly on the trajectory's breakpoints; at a breakpoint `Y_d` (and so `psi`
//!    and `zeta_d'`) has two one-sided values and each interval uses its own side's.
//! 5. Convergence: the map is a contraction with rate `rho` (Theorem 2.1; about 5e-3 for the
//!    paper's ellipse), so the distance of an iterate from the fixed point is at most
//!    `rho / (1 - rho)` times its last change; the iteration stops when that estimate (with `rho`
//!    measured from consecutive changes) is below the tolerance. It first converges on a grid
//!    [`InversionSettings::coarsening`] times coarser, to the tolerance scaled by the square of
//!    that factor (the coarse grid's discretization error is no smaller), and starts the fine
//!    iteration from its Hermite interpolant: one fine iteration then usually suffices where five
//!    would from zero.
//! 6. Failures are typed and carry the iteration count: leaving the model's domain (from the
//!    model's own evaluations, which check every constraint on `q` built from `xi_d` and
//!    `zeta_d`: the contract of [`MechanicalModel::internal_dynamics`]), growth beyond
//!    [`InversionSettings::max_state`] or non-finite values, a change that stops decreasing
//!    (stalls or cycles), or running out of iterations. Nothing returns NaN.
//!
//! The result interpolates `zeta_d` by cubic Hermite polynomials through the node values with
//! the node derivatives `zeta_d' = s(zeta_d, xi_d, v_ff)`, and reports the residual of the
//! internal dynamics at every interval midpoint, where nothing forces it to vanish.

mod grid;
mod par;
mod picard;
mod residual;
mod split;

use nalgebra::DMatrix;

use crate::model::{EvalError, MechanicalModel};
use crate::trajectory::{Side, Trajectory, TrajectoryError};

use grid::{Grid, fill};
use picard::{Matrices, Start, Work, model_error};
pub use split::HyperbolicSplit;

/// Why stable inversion failed. Failures during the iteration carry the iteration count (the
/// number of Picard iterations started when it happened) and, where one exists, the time.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InversionError {
    /// A setting outside its range.
    #[error("setting `{field}` = {value} is invalid: {reason}")]
    Settings {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The range it must lie in.
        reason: &'static str,
    },
    /// The model's outputs are not its actuated coordinates, or the trajectory has the wrong
    /// number of outputs.
    #[error("model `{model}`: {reason}")]
    Outputs {
        /// The model.
        model: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The trajectory could not be evaluated.
    #[error(transparent)]
    Trajectory(#[from] TrajectoryError),
    /// The model could not be evaluated at the equilibrium `zeta = 0, xi = 0, v = 0`.
    #[error("the internal dynamics cannot be evaluated at the equilibrium: {0}")]
    Equilibrium(EvalError),
    /// `zeta = 0, xi = 0, v = 0` is not an equilibrium of the internal dynamics (Section 2.3).
    #[error("zeta = 0 is not an equilibrium of the internal dynamics: |s(0, 0, 0)| = {residual}")]
    NotAnEquilibrium {
        /// `|s(0, 0, 0)|_inf`.
        residual: f64,
    },
    /// `A_zeta` has an eigenvalue on (within `tolerance` of) the imaginary axis: assumption (9)
    /// fails and the iteration has no bounded fixed point to converge to.
    #[error(
        "A_zeta is not hyperbolic: eigenvalue {re} + {im}i is within {tolerance} of the imaginary axis"
    )]
    NotHyperbolic {
        /// Real part of the offending eigenvalue.
        re: f64,
        /// Its imaginary part.
        im: f64,
        /// The tolerance it was measured against.
        tolerance: f64,
    },
    /// The stable/unstable split could not be computed.
    #[error("cannot split A_zeta into stable and unstable parts: {reason}")]
    Split {
        /// What failed.
        reason: &'static str,
    },
    /// The iterate left the model's domain (for the pendulum: the upper half space U).
    #[error("at t = {t} (iteration {iteration}) the state leaves the model's domain: {constraint}")]
    OutOfDomain {
        /// Where.
        t: f64,
        /// When.
        iteration: usize,
        /// The violated constraint (as the model file writes it, if the model says).
        constraint: &'static str,
    },
    /// The model failed to evaluate the internal dynamics.
    #[error("at t = {t} (iteration {iteration}) the internal dynamics failed: {source}")]
    Model {
        /// Where.
        t: f64,
        /// When.
        iteration: usize,
        /// The model's error.
        source: EvalError,
    },
    /// The iterates grew without bound (or became non-finite).
    #[error(
        "the iteration diverged at iteration {iteration}: change {change} (largest at t = {t})"
    )]
    Diverged {
        /// When.
        iteration: usize,
        /// The sup-norm change of that iteration.
        change: f64,
        /// Where the iterate was largest.
        t: f64,
    },
    /// The change stopped decreasing (the iteration stalls or cycles).
    #[error("the iteration stalled at iteration {iteration}: change {change}, best so far {best}")]
    Stalled {
        /// When.
        iteration: usize,
        /// The last change.
        change: f64,
        /// The smallest change seen.
        best: f64,
    },
    /// `max_iterations` were not enough.
    #[error("no convergence in {iterations} iterations: last change {change}")]
    NotConverged {
        /// The iterations done.
        iterations: usize,
        /// The last change.
        change: f64,
    },
}

/// Settings of [`invert`]; [`Default`] gives validated defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InversionSettings {
    /// Largest grid step in seconds (intervals between breakpoints are divided evenly).
    pub step: f64,
    /// Convergence: the iteration stops when the sup-norm distance of `zeta_d` from the fixed
    /// point, estimated as `rho / (1 - rho)` times the last change (`rho` the observed
    /// contraction rate, once two consecutive rates are below 1/2), or the last change itself,
    /// falls below this.
    pub tolerance: f64,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Pre-actuation window before the trajectory's start, in seconds (the answer is non-causal:
    /// `zeta_d` moves before the outputs do, decaying like `e^(-lambda_u |t|)` backwards).
    pub pre_window: f64,
    /// Post-actuation window after the trajectory's end, in seconds.
    pub post_window: f64,
    /// Relative distance of an eigenvalue of `A_zeta` from the imaginary axis below which the
    /// model counts as non-hyperbolic (relative to `max(1, |A_zeta|_inf)`).
    pub hyperbolicity_tolerance: f64,
    /// `|zeta|_inf` beyond which the iteration counts as diverged.
    pub max_state: f64,
    /// Iterations without a new smallest change (by 0.1 %) after which the iteration counts as
    /// stalled.
    pub stall_iterations: usize,
    /// Whether to evaluate the residual of the internal dynamics at every interval midpoint
    /// (one more pass over the grid).
    pub check_residual: bool,
    /// Coarse-to-fine factor: the iteration first converges on a grid this many times coarser,
    /// whose Hermite interpolant starts the iteration on the fine grid (which then needs one or
    /// two iterations instead of four or five). 1 iterates on the fine grid only.
    pub coarsening: usize,
    /// Threads for the per-node passes (model evaluations, sampling, checks); the two sweeps
    /// are sequential by nature. 0: as many as the machine offers (at most 8). The calling
    /// thread works in every pass, helped by up to `threads - 1` threads of rayon's global pool
    /// (so at most as many as that pool has), blocks of 4,096 nodes at a time; grids of fewer
    /// than 16,384 nodes (such as the coarse grid of a 1 ms inversion of the paper's ellipse)
    /// run on the calling thread only, where waking a helper would cost as much as the pass.
    /// The default is 1: on the two shared vCPUs this was tuned on, a second thread gains
    /// little (the passes run about 1.5 times faster, but a third of the time is sweeps, and
    /// the fused single-thread passes do less work). The result does not depend on it, bit for
    /// bit.
    pub threads: usize,
}

impl Default for InversionSettings {
    /// 1 ms steps, `1e-9` tolerance, 100 iterations, 10 s windows (`e^(-4.95 * 10) ~ 3e-22` for
    /// the pendulum), coarsening 8, one thread, residual checked.
    fn default() -> Self {
        InversionSettings {
            step: 1e-3,
            tolerance: 1e-9,
            max_iterations: 100,
            pre_window: 10.0,
            post_window: 10.0,
            hyperbolicity_tolerance: 1e-6,
            max_state: 1e4,
            stall_iterations: 5,
            check_residual: true,
            coarsening: 8,
            threads: 1,
        }
    }
}

/// Most entries of `zeta` (twice the unactuated coordinates) the kernels handle.
const MAX_STATE: usize = 64;

/// Most grid nodes an inversion may use (memory: about 200 bytes per node for the pendulum).
pub const MAX_NODES: usize = 50_000_000;

impl InversionSettings {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), InversionError> {
        let bad = |field, value: f64, reason| {
            Err(InversionError::Settings {
                field,
                value,
                reason,
            })
        };
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(self.step) {
            return bad("step", self.step, "must be positive and finite");
        }
        if !positive(self.tolerance) {
            return bad("tolerance", self.tolerance, "must be positive and finite");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "must be at least 1");
        }
        if !(self.pre_window.is_finite() && self.pre_window >= 0.0) {
            return bad("pre_window", self.pre_window, "must be finite and >= 0");
        }
        if !(self.post_window.is_finite() && self.post_window >= 0.0) {
            return bad("post_window", self.post_window, "must be finite and >= 0");
        }
        if !positive(self.hyperbolicity_tolerance) {
            return bad(
                "hyperbolicity_tolerance",
                self.hyperbolicity_tolerance,
                "must be positive and finite",
            );
        }
        if !positive(self.max_state) {
            return bad("max_state", self.max_state, "must be positive and finite");
        }
        if self.stall_iterations == 0 {
            return bad("stall_iterations", 0.0, "must be at least 1");
        }
        if self.threads > 256 {
            return bad("threads", self.threads as f64, "must be at most 256");
        }
        if self.coarsening == 0 || self.coarsening > 1000 {
            return bad(
                "coarsening",
                self.coarsening as f64,
                "must be in 1 ..= 1000",
            );
        }
        Ok(())
    }
}

/// How the iteration went.
#[derive(Clone, Debug, PartialEq)]
pub struct ConvergenceReport {
    /// Picard iterations done on the fine grid.
    pub iterations: usize,
    /// Picard iterations done on the coarse grid first (0 without coarsening).
    pub coarse_iterations: usize,
    /// The contraction rate observed (ratio of consecutive changes), if it was measurable.
    pub rate: Option<f64>,
    /// The sup-norm change of `zeta_d` in the last iteration.
    pub change: f64,
    /// The estimated sup-norm distance of the result from the fixed point of the discrete
    /// iteration (see [`InversionSettings::tolerance`]).
    pub error_estimate: f64,
    /// Every fine-grid iteration's change, in order.
    pub history: Vec<f64>,
    /// Every coarse-grid iteration's change, in order.
    pub coarse_history: Vec<f64>,
    /// `max |zeta_d' - s(zeta_d, xi_d, v_ff)|_inf` over the interval midpoints, with `zeta_d'`
    /// the derivative of the Hermite interpolant (NaN if not checked).
    pub residual: f64,
    /// Where that maximum occurs.
    pub residual_t: f64,
    /// Grid nodes used.
    pub nodes: usize,
    /// `|zeta_d|_inf` at the first and last node: what the windows leave.
    pub boundary: (f64, f64),
}

/// Which trajectory output feeds each actuated coordinate, and where coordinates live in `q`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Layout {
    pub k: usize,
    pub nz: usize,
    /// `out_of[a]`: the trajectory output that is actuated coordinate `a` (input order).
    pub out_of: Vec<usize>,
    /// Where each entry of `(xi, v)` (`3k`, as a node record holds them) is in a trajectory
    /// sample `(y, y', y'')`: [`fill_record`](grid::fill_record) gathers with it.
    pub gather: Vec<usize>,
    /// Whether actuated coordinate `a` is output `a` for every `a` (then `gather` is known).
    pub in_order: bool,
    pub actuated: Vec<usize>,
    pub unactuated: Vec<usize>,
    pub n: usize,
}

fn layout_of<M: MechanicalModel + ?Sized>(
    model: &M,
    trajectory: &Trajectory,
) -> Result<Layout, InversionError> {
    let info = model.info();
    let bad = |reason: String| InversionError::Outputs {
        model: info.name,
        reason,
    };
    if trajectory.dim() != info.outputs.len() {
        return Err(bad(format!(
            "the trajectory has {} outputs, the model {}",
            trajectory.dim(),
            info.outputs.len()
        )));
    }
    if info.actuated.len() != info.inputs.len() || info.outputs.len() != info.actuated.len() {
        return Err(bad(
            "stable inversion needs as many outputs as actuated coordinates".to_string(),
        ));
    }
    let out_of = info
        .actuated
        .iter()
        .map(|a| {
            info.outputs.iter().position(|o| o == a).ok_or_else(|| {
                bad(format!(
                    "actuated coordinate `{}` is not an output: the outputs must be the actuated \
                     coordinates (relative degree 2 each, Section 4.2)",
                    info.coordinates.get(*a).copied().unwrap_or("?")
                ))
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    if info.unactuated.is_empty() {
        return Err(bad("the model has no internal dynamics".to_string()));
    }
    if 2 * info.u() > MAX_STATE || info.k() > 32 {
        return Err(bad(format!(
            "at most {} unactuated and 32 actuated coordinates are supported",
            MAX_STATE / 2
        )));
    }
    let m = trajectory.dim();
    let mut gather = vec![0; 3 * out_of.len()];
    for (a, &o) in out_of.iter().enumerate() {
        gather[2 * a] = o;
        gather[2 * a + 1] = m + o;
        gather[2 * out_of.len() + a] = 2 * m + o;
    }
    Ok(Layout {
        k: info.k(),
        nz: 2 * info.u(),
        in_order: out_of.iter().enumerate().all(|(a, &o)| a == o),
        out_of,
        gather,
        actuated: info.actuated.to_vec(),
        unactuated: info.unactuated.to_vec(),
        n: info.n(),
    })
}

impl HyperbolicSplit {
    /// The split of the model's `A_zeta = ds/dzeta` at `zeta = 0, xi = 0, v = 0` (27), from the
    /// generated Jacobian; checks first that this point is an equilibrium.
    pub fn of_model<M: MechanicalModel + ?Sized>(
        model: &M,
        tolerance: f64,
    ) -> Result<HyperbolicSplit, InversionError> {
        let info = model.info();
        let (nz, k, n) = (2 * info.u(), info.k(), info.n());
        let (zeta, xi, v, vf) = (vec![0.0; nz], vec![0.0; 2 * k], vec![0.0; k], vec![0.0; n]);
        let mut s = vec![0.0; nz];
        model
            .internal_dynamics(&zeta, &xi, &v, &vf, &mut s)
            .map_err(InversionError::Equilibrium)?;
        let residual = s.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if !(residual <= 1e-9) {
            return Err(InversionError::NotAnEquilibrium { residual });
        }
        let (mut dz, mut dx, mut dv) =
            (vec![0.0; nz * nz], vec![0.0; nz * 2 * k], vec![0.0; nz * k]);
        model
            .internal_jacobian(&zeta, &xi, &v, &vf, &mut dz, &mut dx, &mut dv)
            .map_err(InversionError::Equilibrium)?;
        HyperbolicSplit::new(DMatrix::from_row_slice(nz, nz, &dz), tolerance)
    }
}

/// Solves the stable inversion problem of Section 2.3 for `model` (its design form: set friction
/// parameters to zero first; disturbance channels are zero, (20)) and the desired outputs
/// `trajectory` (in `info.outputs` order), by the iteration (33)-(34) described in the module
/// documentation.
pub fn invert<M: MechanicalModel + ?Sized>(
    model: &M,
    trajectory: &Trajectory,
    settings: &InversionSettings,
) -> Result<Inversion, InversionError> {
    settings.validate()?;
    let layout = layout_of(model, trajectory)?;
    let split = HyperbolicSplit::of_model(model, settings.hyperbolicity_tolerance)?;
    let mats = Matrices::new(&split)?;

    // Grid marks: the window ends and every breakpoint.
    let t_start = trajectory.start() - settings.pre_window;
    let t_end = trajectory.end() + settings.post_window;
    let mut marks = vec![t_start];
    marks.extend(trajectory.breakpoints().iter().map(|b| b.t));
    marks.push(t_end);
    marks.dedup();

    let threads = par::resolve(settings.threads);
    let mut grid = Grid::new(trajectory, &layout, &split, &marks, settings.step, threads)?;
    let mut coarse_level = None;
    if settings.coarsening > 1 {
        let step = settings.step * settings.coarsening as f64;
        let mut coarse = Grid::new(trajectory, &layout, &split, &marks, step, threads)?;
        let mut cw = Work::new(model, &mut coarse, &mats, &layout, threads, Start::Zero, 1)?;
        // The coarse solution need not be closer to its fixed point than its discretization
        // error is to the fine grid's (it scales like the step squared): the fine iteration
        // corrects both.
        let factor = settings.coarsening as f64;
        let level = cw.converge(settings, settings.tolerance * factor * factor, 1, None)?;
        cw.finish(level.iterations + 1, None)?;
        coarse_level = Some((level, coarse));
    }
    let first = coarse_level.as_ref().map_or(0, |l| l.0.iterations) + 1;
    let prior = coarse_level.as_ref().and_then(|l| l.0.rate);
    let start = coarse_level
        .as_ref()
        .map_or(Start::Zero, |l| Start::Resample(&l.1));
    let mut work = Work::new(model, &mut grid, &mats, &layout, threads, start, first)?;
    let level = work.converge(settings, settings.tolerance, first, prior)?;
    let iteration = first + level.iterations - 1;
    let check = settings.check_residual.then_some((trajectory, &layout));
    let residual = work.finish(iteration + 1, check)?;

    let last = grid.len() - 1;
    let sup = |z: &[f64]| z.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let boundary = (sup(grid.zeta(0)), sup(grid.zeta(last)));
    let (coarse_iterations, coarse_history) = coarse_level
        .map(|l| (l.0.iterations, l.0.history))
        .unwrap_or_default();
    Ok(Inversion {
        trajectory: trajectory.clone(),
        layout,
        split,
        grid,
        report: ConvergenceReport {
            iterations: level.iterations,
            coarse_iterations,
            rate: level.rate,
            change: level.history.last().copied().unwrap_or(f64::NAN),
            error_estimate: level.error_estimate,
            history: level.history,
            coarse_history,
            residual: residual.map_or(f64::NAN, |r| r.0),
            residual_t: residual.map_or(f64::NAN, |r| r.1),
            nodes: last + 1,
            boundary,
        },
    })
}

/// The result of stable inversion: `z_d(t) = (xi_d, zeta_d)` and `v_ff(t)` at any time.
#[derive(Clone, Debug)]
pub struct Inversion {
    trajectory: Trajectory,
    layout: Layout,
    split: HyperbolicSplit,
    grid: Grid,
    report: ConvergenceReport,
}

impl Inversion {
    /// How the iteration went.
    pub fn report(&self) -> &ConvergenceReport {
        &self.report
    }

    /// The stable/unstable split used.
    pub fn split(&self) -> &HyperbolicSplit {
        &self.split
    }

    /// The grid nodes' times (a copy; there is one node on every breakpoint).
    pub fn nodes(&self) -> Vec<f64> {
        (0..self.grid.len()).map(|j| self.grid.t(j)).collect()
    }

    /// The window `[T0, T1]` the grid covers (the trajectory's span plus the pre- and
    /// post-actuation windows). Outside it `zeta_d` is held at its end value.
    pub fn window(&self) -> (f64, f64) {
        (self.grid.t(0), self.grid.t(self.grid.len() - 1))
    }

    /// The desired outputs this inversion is for.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// `zeta_d` at node `j` (`2(n-k)` entries), if there is such a node.
    pub fn node_zeta(&self, j: usize) -> Option<&[f64]> {
        (j < self.grid.len()).then(|| self.grid.zeta(j))
    }

    /// Dimension of `z_d = (xi_d, zeta_d)`: `2n`.
    pub fn state_dim(&self) -> usize {
        2 * self.layout.n
    }

    /// Dimension of `v_ff`: `k`.
    pub fn input_dim(&self) -> usize {
        self.layout.k
    }

    fn buffers(&self, what: &str, expected: usize, got: usize) -> Result<(), InversionError> {
        if expected == got {
            Ok(())
        } else {
            Err(InversionError::Outputs {
                model: "",
                reason: format!("{what} has length {got}, expected {expected}"),
            })
        }
    }

    /// `zeta_d(t)` and `zeta_d'(t)` from the cubic Hermite interpolant (node derivatives
    /// `zeta_d' = s(zeta_d, xi_d, v_ff)`), one-sided at breakpoints; outside the window, the end
    /// value and zero. Allocation-free.
    pub fn zeta_into(
        &self,
        t: f64,
        side: Side,
        zeta: &mut [f64],
        zeta_dot: &mut [f64],
    ) -> Result<(), InversionError> {
        let nz = self.layout.nz;
        self.buffers("zeta", nz, zeta.len())?;
        self.buffers("zeta_dot", nz, zeta_dot.len())?;
        if t.is_nan() {
            return Err(TrajectoryError::NotFinite { t, what: "time" }.into());
        }
        let (t0, t1) = self.window();
        let last = self.grid.len() - 1;
        if t < t0 || (t == t0 && side == Side::Before) {
            zeta.copy_from_slice(self.grid.zeta(0));
            zeta_dot.fill(0.0);
        } else if t > t1 || (t == t1 && side == Side::After) {
            zeta.copy_from_slice(self.grid.zeta(last));
            zeta_dot.fill(0.0);
        } else {
            let (si, j) = self.grid.locate(t, side);
            self.grid.hermite_at(si, j, t, zeta, zeta_dot);
        }
        Ok(())
    }

    /// The desired state `z_d(t) = (xi_d, zeta_d)` (`2n` entries: for the pendulum
    /// `(x_d, x_d', y_d, y_d', X_d, X_d', Y_d, Y_d')` of (42)) and the feedforward
    /// `v_ff(t) = y_d''` (`k` entries, input order), one-sided at breakpoints. Allocation-free.
    pub fn desired_into(
        &self,
        t: f64,
        side: Side,
        z: &mut [f64],
        v_ff: &mut [f64],
    ) -> Result<(), InversionError> {
        let (k, nz) = (self.layout.k, self.layout.nz);
        let nx = 2 * k;
        self.buffers("z", nx + nz, z.len())?;
        self.buffers("v_ff", k, v_ff.len())?;
        let m = self.trajectory.dim();
        // This runs in every right-hand side evaluation of a closed loop: zeroing the
        // worst-case scratch (1.3 kB) there cost more than the interpolation itself, so small
        // models get small scratch.
        let mut y_small = [0.0; 12];
        let mut y_large: [f64; 3 * 32];
        let y: &mut [f64] = if 3 * m <= y_small.len() {
            &mut y_small[..3 * m]
        } else {
            y_large = [0.0; 3 * 32];
            &mut y_large[..3 * m]
        };
        self.trajectory.eval_into(t, side, 2, y)?;
        let (xi, zeta) = z.split_at_mut(nx);
        fill(&self.layout, m, y, xi, v_ff);
        let mut zd_small = [0.0; 16];
        let mut zd_large: [f64; MAX_STATE];
        let zd: &mut [f64] = if nz <= zd_small.len() {
            &mut zd_small[..nz]
        } else {
            zd_large = [0.0; MAX_STATE];
            &mut zd_large[..nz]
        };
        self.zeta_into(t, side, zeta, zd)
    }

    /// [`desired_into`](Self::desired_into), allocated: `(z_d, v_ff)`.
    pub fn desired(&self, t: f64, side: Side) -> Result<(Vec<f64>, Vec<f64>), InversionError> {
        let mut z = vec![0.0; self.state_dim()];
        let mut v = vec![0.0; self.input_dim()];
        self.desired_into(t, side, &mut z, &mut v)?;
        Ok((z, v))
    }

    /// The feedforward input `u_ff = H11^-1 (v_ff - H12)` of (42) at `z_d(t)` (inputs order):
    /// the model's partial feedback linearization (23) with zero disturbance channels. `model`
    /// should be the design model the inversion was computed for.
    pub fn feedforward_input<M: MechanicalModel + ?Sized>(
        &self,
        model: &M,
        t: f64,
        side: Side,
        u: &mut [f64],
    ) -> Result<(), InversionError> {
        let (z, v) = self.desired(t, side)?;
        let n = self.layout.n;
        let nx = 2 * self.layout.k;
        let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
        for (a, &c) in self.layout.actuated.iter().enumerate() {
            q[c] = z[2 * a];
            qd[c] = z[2 * a + 1];
        }
        for (b, &c) in self.layout.unactuated.iter().enumerate() {
            q[c] = z[nx + 2 * b];
            qd[c] = z[nx + 2 * b + 1];
        }
        model
            .input_for(&q, &qd, &v, &vec![0.0; n], u)
            .map_err(|e| model_error(e, t, self.report.iterations))
    }
}
