//! From a checked [`Scenario`] to the runtime objects of one closed-loop job, wired as in
//! Section 5 (and `runtime/tests/case1.rs`): the plant (44) with its friction, the design model
//! (20) without, the LQR gain (41) on the design model's linearization (40), stable inversion,
//! the controllers (42)/(43), the disturbances (44)-(45), and the run.

use nalgebra::{DMatrix, DVector};
use runtime::MechanicalModel;
use runtime::control::{Controller, Law, linearize};
use runtime::disturbance::{ChannelMap, Disturbances};
use runtime::inversion::{Inversion, InversionSettings, invert};
use runtime::lqr::{Lqr, lqr};
use runtime::simulate::{Run, SimSettings, simulate};
use runtime::trajectory::Trajectory;

use super::errors::ScenarioError;
use super::spec::{Scenario, tilt};

/// Everything a closed-loop run of a scenario needs, built once; [`Setup::invert`] and
/// [`Setup::simulate`] do the work. `Sync`, so that a sweep can run it from many threads.
pub struct Setup {
    /// The scenario it was built from.
    pub scenario: Scenario,
    /// The plant: the full model with `[parameters]` (friction included), as in (44).
    pub plant: Box<dyn MechanicalModel>,
    /// The design model (20): the plant with `design.parameters` on top.
    pub design: Box<dyn MechanicalModel>,
    /// The desired outputs.
    pub trajectory: Trajectory,
    /// The stable inversion's settings.
    pub inversion_settings: InversionSettings,
    /// The LQR design on (40): `lqr.k` is the gain kappa of (41)/(42) (ERRATA item 4).
    pub lqr: Lqr,
    /// `A` of the linearization (40) of the design model.
    pub a: DMatrix<f64>,
    /// `B` of (40).
    pub b: DMatrix<f64>,
    /// The state weight Q.
    pub q: DMatrix<f64>,
    /// The input weight R.
    pub r: DMatrix<f64>,
    /// The disturbances (44)-(45) of `[disturbances]`.
    pub disturbances: Disturbances,
    /// The plant's initial coordinates.
    pub q0: Vec<f64>,
    /// The plant's initial velocities.
    pub qd0: Vec<f64>,
    /// The run's settings, with `t0` resolved (`t_start = "window"` is the start of the
    /// inversion's window, `trajectory.start() - pre_window`).
    pub sim: SimSettings,
    /// The fall threshold on the norm of the unactuated coordinates.
    pub fall_tilt: f64,
    /// The RMS window of (48)-(50).
    pub window: (f64, f64),
}

impl Scenario {
    /// Checks the scenario again ([`Scenario::validate`]) and creates its models, trajectory,
    /// gain and disturbances.
    pub fn build(&self) -> Result<Setup, ScenarioError> {
        self.validate()?;
        let origin = self.origin().to_string();
        let plant = self.plant_model()?;
        let design = self.design_model()?;
        let trajectory = self.build_trajectory()?;
        let (a, b) = linearize(design.as_ref()).map_err(|source| ScenarioError::Model {
            origin: origin.clone(),
            context: "linearizing the design model at the origin (40)".to_string(),
            source,
        })?;
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&self.controller.q));
        let r = DMatrix::from_diagonal(&DVector::from_column_slice(&self.controller.r));
        let lqr = lqr(&a, &b, &q, &r).map_err(|source| ScenarioError::Lqr {
            origin: origin.clone(),
            source,
        })?;
        let d = &self.disturbances;
        let disturbances =
            disturbances_for(plant.as_ref(), d.rms_multiplicative, d.rms_additive, d.seed)
                .map_err(|source| ScenarioError::Disturbances { origin, source })?;
        let sim = SimSettings {
            t0: self.start_time(&trajectory),
            t_end: self.simulation.t_end,
            sample_dt: self.simulation.sample_dt,
            integrator: runtime::integrate::Settings::with_tolerances(
                self.simulation.rtol,
                self.simulation.atol,
            ),
        };
        Ok(Setup {
            scenario: self.clone(),
            plant,
            design,
            trajectory,
            inversion_settings: self.inversion,
            lqr,
            a,
            b,
            q,
            r,
            disturbances,
            q0: self.initial.q.clone(),
            qd0: self.initial.qd.clone(),
            sim,
            fall_tilt: self.simulation.fall_tilt,
            window: self.metrics.window,
        })
    }
}

/// The disturbances (44) for any model: channel `i` (0-based) is the multiplicative
/// `Delta_(i+1),1` on coordinate `i` (RMS `rms_multiplicative`), then channel `n + j` the
/// additive `Delta_(j+1),2` on the `j`-th actuated coordinate (RMS `rms_additive`). For the
/// pendulum this is `Disturbances::paper(rms_multiplicative, rms_additive, seed)`.
pub fn disturbances_for(
    model: &dyn MechanicalModel,
    rms_multiplicative: f64,
    rms_additive: f64,
    seed: u64,
) -> Result<Disturbances, runtime::disturbance::DisturbanceError> {
    let info = model.info();
    let n = info.n();
    let mut map: Vec<ChannelMap> = (0..n)
        .map(|i| ChannelMap {
            multiplicative: Some(i),
            additive: None,
        })
        .collect();
    for (j, &a) in info.actuated.iter().enumerate() {
        if let Some(m) = map.get_mut(a) {
            m.additive = Some(n + j);
        }
    }
    let mut rms = vec![rms_multiplicative; n];
    rms.extend(std::iter::repeat_n(rms_additive, info.actuated.len()));
    Disturbances::new(rms, seed, map)
}

impl Setup {
    fn origin(&self) -> String {
        self.scenario.origin().to_string()
    }

    /// Stable inversion of the trajectory on the design model (Sections 2.3-2.5, 4.3): the
    /// desired state `z_d` and feedforward `v_ff` of (42).
    pub fn invert(&self) -> Result<Inversion, ScenarioError> {
        invert(
            self.design.as_ref(),
            &self.trajectory,
            &self.inversion_settings,
        )
        .map_err(|source| ScenarioError::Inversion {
            origin: self.origin(),
            source,
        })
    }

    /// A controller applying `law` ((42) or (43)) with the LQR gain, on a fresh design model.
    pub fn controller(&self, law: Law) -> Result<Controller, ScenarioError> {
        let design = self.scenario.design_model()?;
        Controller::new(design, self.lqr.k.clone(), law).map_err(|source| ScenarioError::Model {
            origin: self.origin(),
            context: "creating the controller".to_string(),
            source,
        })
    }

    /// The scenario's disturbances with another additive RMS (`Delta_i2`, N) and seed: one
    /// point of the sweep of Figure 12.
    pub fn disturbances_with(
        &self,
        rms_additive: f64,
        seed: u64,
    ) -> Result<Disturbances, ScenarioError> {
        disturbances_for(
            self.plant.as_ref(),
            self.scenario.disturbances.rms_multiplicative,
            rms_additive,
            seed,
        )
        .map_err(|source| ScenarioError::Disturbances {
            origin: self.origin(),
            source,
        })
    }

    /// The safe-region margin of the run: `fall_tilt - |q_u|` (the unactuated coordinates'
    /// Euclidean norm), and negative where the plant's domain constraints fail (or `q` is not a
    /// state of the plant).
    pub fn margin(&self) -> impl Fn(&[f64]) -> f64 + '_ {
        let info = self.plant.info();
        move |q: &[f64]| {
            if q.len() != info.n() || !self.plant.in_domain(q) {
                return -1.0;
            }
            let m = self.fall_tilt - tilt(info, q);
            // A NaN margin would count as "not fallen" in the integrator's sign test.
            if m.is_nan() { -1.0 } else { m }
        }
    }

    /// One closed-loop run: the plant from `(q0, qd0)` at `sim.t0` under `law` tracking
    /// `inversion`, with the exogenous forces of `disturbances` (46). A fall ends the run and is
    /// reported in its `termination`, not as an error.
    pub fn simulate(
        &self,
        inversion: &Inversion,
        law: Law,
        disturbances: &Disturbances,
    ) -> Result<Run, ScenarioError> {
        let n = self.plant.info().n();
        if disturbances.coordinates() != n {
            return Err(ScenarioError::Disturbances {
                origin: self.origin(),
                source: runtime::disturbance::DisturbanceError::Dimension {
                    argument: "disturbances",
                    expected: n,
                    got: disturbances.coordinates(),
                },
            });
        }
        let mut controller = self.controller(law)?;
        let exogenous = |t: f64, _q: &[f64], qd: &[f64], out: &mut [f64]| {
            // The lengths were checked above; a failure could only leave `out` unset.
            if disturbances.generalized_forces_into(t, qd, out).is_err() {
                out.fill(0.0);
            }
        };
        let margin = self.margin();
        simulate(
            self.plant.as_ref(),
            &mut controller,
            inversion,
            &exogenous,
            &margin,
            &self.q0,
            &self.qd0,
            &self.sim,
        )
        .map_err(|source| ScenarioError::Simulation {
            origin: self.origin(),
            source,
        })
    }
}
