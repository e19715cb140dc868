//! The parsed scenario: every key resolved to its value or its default (see
//! [`defaults`]), and every check that needs the model, with the file position
//! of the key at fault.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use runtime::MechanicalModel;
use runtime::control::Law;
use runtime::inversion::{InversionError, InversionSettings};
use runtime::trajectory::{AccelerationBound, Ease, MinimumSnap, Trajectory, TrajectoryError};

use super::defaults;
use super::errors::ScenarioError;
use super::schema::{RawEase, RawLaw, RawScenario, RawStart, RawTrajectory, TrajectoryKind};
use super::source::Source;

/// Most output samples a run may ask for (`(t_end - t0) / sample_dt`): beyond this a typo in
/// `sample_dt` would exhaust memory rather than fail.
pub const MAX_SAMPLES: f64 = 1e7;

/// Most grid nodes a stable inversion may use (`window / inversion.step`; the paper's ellipse
/// takes 70 000): beyond this a long trajectory or a tiny step would exhaust memory.
pub const MAX_INVERSION_NODES: f64 = 5e6;

/// Most levels a sweep may have.
pub const MAX_LEVELS: usize = 100_000;

/// One closed-loop simulation job, as a scenario file describes it, with every default filled in
/// and every value checked against the model. Change fields freely (e.g. a shorter `t_end`):
/// [`build`](Scenario::build) checks them again.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// `name`: a short identifier for outputs (default: the file's stem).
    pub name: String,
    /// `description`: free text (default: empty).
    pub description: String,
    /// `model`: the generated model (one of `generated::MODEL_NAMES`).
    pub model: String,
    /// `[parameters]`: overrides of the model file's parameter values for the plant (the model
    /// file holds Table 1 for the pendulum).
    pub parameters: BTreeMap<String, f64>,
    /// `[design]`: how the controller's model differs from the plant.
    pub design: DesignSpec,
    /// `[trajectory]`: the desired outputs.
    pub trajectory: TrajectorySpec,
    /// `[inversion]`: settings of stable inversion (default: `InversionSettings::default()`).
    pub inversion: InversionSettings,
    /// `[controller]`: the law and the LQR weights.
    pub controller: ControllerSpec,
    /// `[disturbances]`: the exogenous inputs (44)-(45).
    pub disturbances: DisturbanceSpec,
    /// `[initial]`: the plant's initial state.
    pub initial: InitialSpec,
    /// `[simulation]`: horizon, output grid, tolerances, fall threshold.
    pub simulation: SimulationSpec,
    /// `[metrics]`: the RMS window of (48)-(50).
    pub metrics: MetricsSpec,
    /// `[sweep]`: the robustness study of Figure 12, if the file has one.
    pub sweep: Option<SweepSpec>,
    /// `output.dir`: where `simulate`, `invert` and `sweep` write (default `out/<name>`; the
    /// command line's `--out` wins).
    pub output_dir: std::path::PathBuf,
    source: Arc<Source>,
}

/// `[design]`: the design model (20) is the plant with these parameter overrides on top of
/// `[parameters]`.
#[derive(Clone, Debug, PartialEq)]
pub struct DesignSpec {
    /// `design.parameters` (default: every friction parameter zeroed, as in (20); an explicit
    /// table, even an empty one, replaces the default).
    pub parameters: BTreeMap<String, f64>,
}

/// `[trajectory]`: the desired outputs `y_d(t)`, one variant per `kind`. Times in s, positions
/// in the outputs' units (m for the pendulum), angular speeds in rad/s.
#[derive(Clone, Debug, PartialEq)]
pub enum TrajectorySpec {
    /// `kind = "paper_ellipse"`: (35)-(37) with `a = 2`, `b = 4`, `omega = 0.5` on `[0, 16 pi]`
    /// (ERRATA item 5).
    PaperEllipse,
    /// `kind = "paper_ellipse_smooth"`: the paper's ellipse with C^5 ramps of `4 pi` s.
    PaperEllipseSmooth,
    /// `kind = "ellipse"`: `x_d = a (1 - cos theta)`, `y_d = b sin theta`, `theta = omega (t -
    /// t0)`; defaults are the paper's values (Section 4.3, below (37)).
    Ellipse {
        /// `a` (default 2).
        a: f64,
        /// `b` (default 4).
        b: f64,
        /// `omega` (default 0.5 rad/s).
        omega: f64,
        /// `t0` (default 0).
        t0: f64,
        /// `duration` of full-speed phase (default `16 pi`).
        duration: f64,
        /// `ease` (default `"abrupt"`, as in (35)).
        ease: Ease,
    },
    /// `kind = "circle"`: `(cx + r cos theta, cy + r sin theta)`, `theta = phase0 + omega (t -
    /// t0)`.
    Circle {
        /// `center` (default `[0, 0]`).
        center: [f64; 2],
        /// `radius` (required).
        radius: f64,
        /// `omega` (required; negative runs clockwise).
        omega: f64,
        /// `phase0` (default 0).
        phase0: f64,
        /// `t0` (default 0).
        t0: f64,
        /// `duration` (required).
        duration: f64,
        /// `ease` (default `"abrupt"`).
        ease: Ease,
    },
    /// `kind = "line"`: at rest at `start` before `t0`, then constant `velocity` (Remark 1).
    Line {
        /// `start` (default: the origin).
        start: Vec<f64>,
        /// `velocity` (required).
        velocity: Vec<f64>,
        /// `t0` (default 0).
        t0: f64,
        /// `t1`: the end of the interesting part (required).
        t1: f64,
        /// `ease` (default `"abrupt"`).
        ease: Ease,
    },
    /// `kind = "ramp"`: `start + velocity (t - t0)` for all `t`.
    Ramp {
        /// `start`: the position at `t0` (default: the origin).
        start: Vec<f64>,
        /// `velocity` (required).
        velocity: Vec<f64>,
        /// `t0` (default 0).
        t0: f64,
        /// `t1`: the end of the span (required).
        t1: f64,
    },
    /// `kind = "minimum_snap"`: a C^4 profile through waypoints, at rest at the first and the
    /// last (the splines Section 5.2 suggests for smooth transitions).
    MinimumSnap {
        /// `times` of the waypoints, increasing (required).
        times: Vec<f64>,
        /// `points`: one position per time (required).
        points: Vec<Vec<f64>>,
        /// `degree` per piece, 9..=13 (default 9).
        degree: usize,
        /// `max_acceleration`: the achievability bound `r_v` of Section 4.3 on `max_i |y_i''|`
        /// (default: none).
        max_acceleration: Option<f64>,
    },
}

impl TrajectorySpec {
    /// The `kind` as written in the file.
    pub fn kind_name(&self) -> &'static str {
        match self {
            TrajectorySpec::PaperEllipse => "paper_ellipse",
            TrajectorySpec::PaperEllipseSmooth => "paper_ellipse_smooth",
            TrajectorySpec::Ellipse { .. } => "ellipse",
            TrajectorySpec::Circle { .. } => "circle",
            TrajectorySpec::Line { .. } => "line",
            TrajectorySpec::Ramp { .. } => "ramp",
            TrajectorySpec::MinimumSnap { .. } => "minimum_snap",
        }
    }

    /// The runtime trajectory.
    pub fn build(&self) -> Result<Trajectory, TrajectoryError> {
        match self {
            TrajectorySpec::PaperEllipse => Ok(Trajectory::paper_ellipse()),
            TrajectorySpec::PaperEllipseSmooth => Ok(Trajectory::paper_ellipse_smooth()),
            TrajectorySpec::Ellipse {
                a,
                b,
                omega,
                t0,
                duration,
                ease,
            } => Trajectory::ellipse(*a, *b, *omega, *t0, *duration, *ease),
            TrajectorySpec::Circle {
                center,
                radius,
                omega,
                phase0,
                t0,
                duration,
                ease,
            } => Trajectory::circle(*center, *radius, *omega, *phase0, *t0, *duration, *ease),
            TrajectorySpec::Line {
                start,
                velocity,
                t0,
                t1,
                ease,
            } => Trajectory::line(start, velocity, *t0, *t1, *ease),
            TrajectorySpec::Ramp {
                start,
                velocity,
                t0,
                t1,
            } => Trajectory::ramp(start, velocity, *t0, *t1),
            TrajectorySpec::MinimumSnap {
                times,
                points,
                degree,
                max_acceleration,
            } => Trajectory::minimum_snap(
                times,
                points,
                &MinimumSnap {
                    degree: *degree,
                    acceleration_bound: max_acceleration.map(AccelerationBound::max_norm),
                },
            ),
        }
    }
}

/// `[controller]`: the law of Section 4.4 and the LQR weights of (41).
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSpec {
    /// `law`: `"tracking"` (42) or `"feedback_only"` (43) (default `"tracking"`).
    pub law: Law,
    /// `q`: the diagonal of Q, one weight per entry of the state `z` of (40), which lists the
    /// actuated coordinates in input order, each followed by its velocity, then the unactuated
    /// ones likewise (`x, x', y, y', X, X', Y, Y'` for the pendulum). Default: 100 per coordinate,
    /// 20 per velocity, the paper's `diag(100, 20, ...)`.
    pub q: Vec<f64>,
    /// `r`: the diagonal of R, one weight per input (default: 1 each, the paper's `diag(1, 1)`).
    pub r: Vec<f64>,
}

/// `[disturbances]`: the exogenous inputs of (44), with RMS values as defined by (45). Channels:
/// one multiplicative `Delta_i1` per coordinate (`v_f,i += Delta_i1 q'_i`), then one additive
/// `Delta_i2` per actuated coordinate (`v_f,i += Delta_i2`), for any model; for the pendulum this
/// is exactly (44).
#[derive(Clone, Debug, PartialEq)]
pub struct DisturbanceSpec {
    /// `rms_multiplicative`: RMS of every `Delta_i1` (N s/m for the pendulum; default 0).
    pub rms_multiplicative: f64,
    /// `rms_additive`: RMS of every `Delta_i2` (N; default 0).
    pub rms_additive: f64,
    /// `seed` of the phases (default 0).
    pub seed: u64,
}

/// `[initial]`: the plant's state at the start time.
#[derive(Clone, Debug, PartialEq)]
pub struct InitialSpec {
    /// `q`: the coordinates, in the model's coordinate order (default: zeros, as in (52)).
    pub q: Vec<f64>,
    /// `qd`: the velocities (default: zeros).
    pub qd: Vec<f64>,
}

/// `simulation.t_start`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimStart {
    /// A time in s.
    At(f64),
    /// `"window"`: the start of the inversion's pre-actuation window, `trajectory start -
    /// inversion.pre_window`, from which the tracking is exact if the plant starts on `z_d`.
    Window,
}

/// `[simulation]`.
#[derive(Clone, Debug, PartialEq)]
pub struct SimulationSpec {
    /// `t_start` (default 0).
    pub t_start: SimStart,
    /// `t_end` in s (default: 70 for the paper's pendulum, else the end of the inversion window;
    /// see [`defaults::PAPER_T_END`]).
    pub t_end: f64,
    /// `sample_dt`: spacing of the output samples in s (default 0.01).
    pub sample_dt: f64,
    /// `rtol`: DOP853's relative tolerance (default 1e-9).
    pub rtol: f64,
    /// `atol`: DOP853's absolute tolerance (default 1e-12).
    pub atol: f64,
    /// `fall_tilt`: the run stops as fallen when the Euclidean norm of the unactuated
    /// coordinates reaches this, or when the state leaves the model's domain (default: `0.99 L`
    /// for the pendulum, `inf` = the domain only, for other models).
    pub fall_tilt: f64,
}

/// `[metrics]`.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsSpec {
    /// `window`: `[from, to]` in s, the interval of the RMS values (48)-(50) (default `[5, 50]`
    /// for the pendulum, Section 5.3; else the whole horizon).
    pub window: (f64, f64),
}

/// `[sweep]`: the robustness study of Figure 12 (Section 5.3), for `upright sweep`.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepSpec {
    /// `levels`: the per-channel RMS of the additive disturbances `Delta_12 = Delta_22` (N).
    pub levels: Levels,
    /// `seeds`: every level is run once per seed (default `[0]`).
    pub seeds: Vec<u64>,
}

/// `sweep.levels = { from, to, count }`: `count >= 2` linearly spaced values from `from` to `to`
/// (default 0.05 to 2.5 N, 30 levels).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Levels {
    /// The first level.
    pub from: f64,
    /// The last level.
    pub to: f64,
    /// How many.
    pub count: usize,
}

impl Levels {
    /// The levels, `from` and `to` included.
    pub fn values(&self) -> Vec<f64> {
        let last = self.count.saturating_sub(1).max(1) as f64;
        (0..self.count)
            .map(|i| self.from + (self.to - self.from) * (i as f64 / last))
            .collect()
    }
}

impl Scenario {
    /// Parses and checks a scenario file's text; `origin` names the file in messages (and its
    /// stem is the default `name`).
    pub fn from_toml(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let source = Arc::new(Source::new(origin, text));
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            ScenarioError::Parse {
                at: Box::new(source.location(span.clone())),
                key: source.path_at(&span),
                message: e.message().to_string(),
            }
        })?;
        let scenario = resolve(raw, source)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Reads and parses a scenario file.
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Scenario::from_toml(&text, &path.display().to_string())
    }

    /// The file this scenario came from, as named in messages.
    pub fn origin(&self) -> &str {
        self.source.origin()
    }

    /// A new plant model: the generated model with `[parameters]` applied.
    pub fn plant_model(&self) -> Result<Box<dyn MechanicalModel>, ScenarioError> {
        let mut model = generated::by_name(&self.model)
            .ok_or_else(|| unknown_model(&self.source, &self.model))?;
        apply(&self.source, model.as_mut(), "parameters", &self.parameters)?;
        Ok(model)
    }

    /// A new design model (20): the plant with `design.parameters` applied on top.
    pub fn design_model(&self) -> Result<Box<dyn MechanicalModel>, ScenarioError> {
        let mut model = self.plant_model()?;
        apply(
            &self.source,
            model.as_mut(),
            "design.parameters",
            &self.design.parameters,
        )?;
        Ok(model)
    }

    /// The simulation's start time for `trajectory` (resolving `t_start = "window"`).
    pub fn start_time(&self, trajectory: &Trajectory) -> f64 {
        match self.simulation.t_start {
            SimStart::At(t) => t,
            SimStart::Window => trajectory.start() - self.inversion.pre_window,
        }
    }

    /// The runtime trajectory, checked against the model's outputs.
    pub fn build_trajectory(&self) -> Result<Trajectory, ScenarioError> {
        let model = generated::by_name(&self.model)
            .ok_or_else(|| unknown_model(&self.source, &self.model))?;
        self.trajectory_for(model.info())
    }

    /// Checks every value against its range and against the model (vector lengths, parameter
    /// names, the horizon, the initial state in the safe region, ...). [`from_toml`] and
    /// [`build`] call it; call it after changing fields to get the error without building.
    ///
    /// [`from_toml`]: Scenario::from_toml
    /// [`build`]: Scenario::build
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let plant = self.plant_model()?;
        self.design_model()?;
        let info = plant.info();
        let (n, k) = (info.n(), info.k());
        let trajectory = self.trajectory_for(info)?;
        self.check_inversion(&trajectory)?;

        let names = state_names(plant.as_ref());
        let z = format!("one per entry of z = ({})", names.join(", "));
        self.check_vector(
            "controller.q",
            &self.controller.q,
            2 * n,
            &z,
            &names,
            |x| x.is_finite() && x >= 0.0,
            "a weight of Q must be finite and >= 0",
        )?;
        let inputs: Vec<String> = info.inputs.iter().map(|s| s.to_string()).collect();
        let u = format!("one per input ({})", inputs.join(", "));
        self.check_vector(
            "controller.r",
            &self.controller.r,
            k,
            &u,
            &inputs,
            |x| x.is_finite() && x > 0.0,
            "a weight of R must be finite and > 0",
        )?;

        for (key, rms) in [
            (
                "disturbances.rms_multiplicative",
                self.disturbances.rms_multiplicative,
            ),
            ("disturbances.rms_additive", self.disturbances.rms_additive),
        ] {
            if !(rms.is_finite() && rms >= 0.0) {
                return Err(self.invalid(key, format!("an RMS must be finite and >= 0, not {rms}")));
            }
        }

        let t0 = self.check_horizon(&trajectory)?;
        self.check_initial(plant.as_ref())?;
        self.check_window(t0)?;
        self.check_sweep()
    }

    /// An [`ScenarioError::Invalid`] about `key`, located at its value (or the nearest enclosing
    /// table the file writes).
    pub(crate) fn invalid(&self, key: &str, message: String) -> ScenarioError {
        self.invalid_at(&[key], key, message)
    }

    /// Like [`invalid`](Self::invalid), located at the first of `paths` the file writes.
    pub(crate) fn invalid_at(&self, paths: &[&str], key: &str, message: String) -> ScenarioError {
        ScenarioError::Invalid {
            at: Box::new(self.source.value_of(paths)),
            key: key.to_string(),
            message,
        }
    }

    fn trajectory_for(&self, info: &runtime::ModelInfo) -> Result<Trajectory, ScenarioError> {
        let m = info.outputs.len();
        let outputs: Vec<&str> = info
            .outputs
            .iter()
            .map(|&i| info.coordinates.get(i).copied().unwrap_or("?"))
            .collect();
        let outputs = outputs.join(", ");
        let per_output = |key: &str, v: &[f64]| {
            if v.len() == m {
                Ok(())
            } else {
                Err(self.invalid(
                    key,
                    format!(
                        "expected {m} entries, one per output of `{}` ({outputs}), got {}",
                        self.model,
                        v.len()
                    ),
                ))
            }
        };
        match &self.trajectory {
            TrajectorySpec::Line {
                start, velocity, ..
            }
            | TrajectorySpec::Ramp {
                start, velocity, ..
            } => {
                per_output("trajectory.start", start)?;
                per_output("trajectory.velocity", velocity)?;
            }
            TrajectorySpec::MinimumSnap { points, .. } => {
                for (i, p) in points.iter().enumerate() {
                    per_output(&format!("trajectory.points[{i}]"), p)?;
                }
            }
            _ => {}
        }
        let trajectory = self.trajectory.build().map_err(|source| {
            let key = trajectory_key(&self.trajectory, &source);
            ScenarioError::Trajectory {
                at: Box::new(self.source.value_of(&[&key, "trajectory.kind"])),
                key,
                source,
            }
        })?;
        if trajectory.dim() != m {
            return Err(self.invalid(
                "trajectory.kind",
                format!(
                    "a `{}` trajectory has {} outputs, but model `{}` tracks {m} ({outputs})",
                    self.trajectory.kind_name(),
                    trajectory.dim(),
                    self.model
                ),
            ));
        }
        Ok(trajectory)
    }

    fn check_inversion(&self, trajectory: &Trajectory) -> Result<(), ScenarioError> {
        match self.inversion.validate() {
            Ok(()) => {}
            Err(InversionError::Settings {
                field,
                value,
                reason,
            }) => {
                return Err(self.invalid(
                    &format!("inversion.{field}"),
                    format!("{value} is invalid: {reason}"),
                ));
            }
            Err(other) => return Err(self.invalid("inversion", other.to_string())),
        }
        let s = &self.inversion;
        let span = trajectory.end() - trajectory.start() + s.pre_window + s.post_window;
        let nodes = span / s.step;
        if nodes.is_nan() || nodes > MAX_INVERSION_NODES {
            return Err(self.invalid_at(
                &["inversion.step", "trajectory"],
                "inversion.step",
                format!(
                    "a {span} s window at {} s per step is {nodes:.3e} grid nodes, more than \
                     {MAX_INVERSION_NODES:e} (about 200 bytes each)",
                    s.step
                ),
            ));
        }
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn check_vector(
        &self,
        key: &str,
        v: &[f64],
        expected: usize,
        what: &str,
        names: &[String],
        valid: impl Fn(f64) -> bool,
        range: &str,
    ) -> Result<(), ScenarioError> {
        if v.len() != expected {
            return Err(self.invalid(
                key,
                format!(
                    "expected {expected} entries for model `{}`, {what}; got {}",
                    self.model,
                    v.len()
                ),
            ));
        }
        if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !valid(**x)) {
            let element = format!("{key}[{i}]");
            let name = names.get(i).map_or(String::new(), |n| format!(" ({n})"));
            return Err(self.invalid_at(
                &[&element, key],
                &element,
                format!("entry {i}{name} is {x}: {range}"),
            ));
        }
        Ok(())
    }

    /// Checks the horizon and the integrator settings; returns the start time.
    fn check_horizon(&self, trajectory: &Trajectory) -> Result<f64, ScenarioError> {
        let sim = &self.simulation;
        let t0 = self.start_time(trajectory);
        if !t0.is_finite() {
            return Err(self.invalid(
                "simulation.t_start",
                format!("the start time must be finite, not {t0}"),
            ));
        }
        if !(sim.t_end.is_finite() && sim.t_end > t0) {
            let start = match sim.t_start {
                SimStart::At(_) => String::new(),
                SimStart::Window => " (the start of the inversion window)".to_string(),
            };
            return Err(self.invalid_at(
                &["simulation.t_end", "simulation.t_start"],
                "simulation.t_end",
                format!(
                    "t_end = {} must be finite and after the start time t_start = {t0}{start}",
                    sim.t_end
                ),
            ));
        }
        if !(sim.sample_dt.is_finite() && sim.sample_dt > 0.0) {
            return Err(self.invalid(
                "simulation.sample_dt",
                format!(
                    "the sample step must be positive and finite, not {}",
                    sim.sample_dt
                ),
            ));
        }
        let samples = (sim.t_end - t0) / sim.sample_dt;
        if samples > MAX_SAMPLES {
            return Err(self.invalid(
                "simulation.sample_dt",
                format!(
                    "{} s at {} s per sample is {samples:.3e} samples, more than {MAX_SAMPLES:e}",
                    sim.t_end - t0,
                    sim.sample_dt
                ),
            ));
        }
        let settings = runtime::integrate::Settings::with_tolerances(sim.rtol, sim.atol);
        if let Err(e) = settings.validate() {
            let key = match e {
                runtime::integrate::SettingsError::Atol(_) => "simulation.atol",
                _ => "simulation.rtol",
            };
            return Err(self.invalid(
                key,
                format!(
                    "{e} (tolerances must be finite and >= 0, and rtol >= 10 eps when atol = 0)"
                ),
            ));
        }
        if sim.fall_tilt.is_nan() || sim.fall_tilt <= 0.0 {
            return Err(self.invalid(
                "simulation.fall_tilt",
                format!(
                    "the fall threshold must be > 0 (inf for none), not {}",
                    sim.fall_tilt
                ),
            ));
        }
        Ok(t0)
    }

    fn check_initial(&self, plant: &dyn MechanicalModel) -> Result<(), ScenarioError> {
        let info = plant.info();
        let n = info.n();
        let coords: Vec<String> = info.coordinates.iter().map(|s| s.to_string()).collect();
        let velocities: Vec<String> = coords.iter().map(|c| format!("{c}'")).collect();
        let list = format!("one per coordinate ({})", coords.join(", "));
        let finite = "must be finite";
        self.check_vector(
            "initial.q",
            &self.initial.q,
            n,
            &list,
            &coords,
            f64::is_finite,
            finite,
        )?;
        self.check_vector(
            "initial.qd",
            &self.initial.qd,
            n,
            &list,
            &velocities,
            f64::is_finite,
            finite,
        )?;
        if !plant.in_domain(&self.initial.q) {
            return Err(self.invalid(
                "initial.q",
                format!(
                    "the initial coordinates are outside the domain of `{}` ({})",
                    self.model,
                    info.domain.join(", ")
                ),
            ));
        }
        let tilt = tilt(info, &self.initial.q);
        if tilt.is_nan() || tilt >= self.simulation.fall_tilt {
            return Err(self.invalid_at(
                &["initial.q", "simulation.fall_tilt"],
                "initial.q",
                format!(
                    "the initial state has already fallen: the norm of the unactuated \
                     coordinates is {tilt}, simulation.fall_tilt is {}",
                    self.simulation.fall_tilt
                ),
            ));
        }
        Ok(())
    }

    fn check_window(&self, t0: f64) -> Result<(), ScenarioError> {
        let (w0, w1) = self.metrics.window;
        let t_end = self.simulation.t_end;
        let given = self.source.has("metrics.window");
        let inside = w0.is_finite() && w1.is_finite() && w0 < w1 && w0 >= t0 && w1 <= t_end;
        if inside {
            return Ok(());
        }
        let message = if given {
            format!(
                "the RMS window [{w0}, {w1}] must be an interval inside the simulated horizon \
                 [{t0}, {t_end}]"
            )
        } else {
            format!(
                "the RMS window of (48)-(50) defaults to [{w0}, {w1}], which is not inside the \
                 simulated horizon [{t0}, {t_end}]; set metrics.window"
            )
        };
        Err(self.invalid_at(
            &["metrics.window", "simulation.t_end"],
            "metrics.window",
            message,
        ))
    }

    fn check_sweep(&self) -> Result<(), ScenarioError> {
        let Some(sweep) = &self.sweep else {
            return Ok(());
        };
        let l = sweep.levels;
        if !(l.count >= 2 && l.count <= MAX_LEVELS) {
            return Err(self.invalid(
                "sweep.levels.count",
                format!("a sweep needs 2 ..= {MAX_LEVELS} levels, not {}", l.count),
            ));
        }
        if !(l.from.is_finite() && l.from >= 0.0) {
            return Err(self.invalid(
                "sweep.levels.from",
                format!("an RMS level must be finite and >= 0, not {}", l.from),
            ));
        }
        if !(l.to.is_finite() && l.to > l.from) {
            return Err(self.invalid(
                "sweep.levels.to",
                format!(
                    "the last level must be finite and above from = {}, not {}",
                    l.from, l.to
                ),
            ));
        }
        if sweep.seeds.is_empty() {
            return Err(self.invalid("sweep.seeds", "at least one seed is needed".to_string()));
        }
        Ok(())
    }
}

/// `sqrt(sum q_u^2)`: how far the unactuated coordinates are from upright.
pub(crate) fn tilt(info: &runtime::ModelInfo, q: &[f64]) -> f64 {
    info.unactuated
        .iter()
        .map(|&i| q.get(i).copied().unwrap_or(f64::NAN))
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt()
}

/// The names of the entries of the state `z` of (40): actuated coordinates (input order) then
/// unactuated ones, each followed by its velocity.
pub(crate) fn state_names(model: &dyn MechanicalModel) -> Vec<String> {
    let info = model.info();
    info.actuated
        .iter()
        .chain(info.unactuated)
        .flat_map(|&i| {
            let c = info.coordinates.get(i).copied().unwrap_or("?");
            [c.to_string(), format!("{c}'")]
        })
        .collect()
}

fn unknown_model(source: &Source, name: &str) -> ScenarioError {
    ScenarioError::UnknownModel {
        at: Box::new(source.value_of(&["model"])),
        name: name.to_string(),
        known: generated::MODEL_NAMES
            .iter()
            .map(|s| s.to_string())
            .collect(),
    }
}

fn apply(
    source: &Source,
    model: &mut dyn MechanicalModel,
    table: &str,
    overrides: &BTreeMap<String, f64>,
) -> Result<(), ScenarioError> {
    for (name, &value) in overrides {
        let key = format!("{table}.{name}");
        if !value.is_finite() {
            return Err(ScenarioError::Invalid {
                at: Box::new(source.value_of(&[&key])),
                key,
                message: format!("a parameter must be finite, not {value}"),
            });
        }
        if model.set_parameter(name, value).is_err() {
            let info = model.info();
            return Err(ScenarioError::UnknownParameter {
                at: Box::new(source.key_of(&[&key])),
                key,
                model: info.name.to_string(),
                name: name.clone(),
                known: info.parameters.iter().map(|p| p.name.to_string()).collect(),
            });
        }
    }
    Ok(())
}

/// The `[trajectory]` key a runtime trajectory error is about, if the kind has it.
fn trajectory_key(spec: &TrajectorySpec, e: &TrajectoryError) -> String {
    let field = match e {
        TrajectoryError::Invalid { what, .. }
        | TrajectoryError::NotFinite { what, .. }
        | TrajectoryError::Dimension { what, .. } => match *what {
            "ramp" => "ease",
            "waypoints" => "points",
            other => other,
        },
        TrajectoryError::NotIncreasing { .. } => match spec {
            TrajectorySpec::MinimumSnap { .. } => "times",
            _ => "t1",
        },
        TrajectoryError::Infeasible { .. } => "max_acceleration",
        _ => "",
    };
    let kind = kind_of(spec);
    if kind.fields().contains(&field) {
        format!("trajectory.{field}")
    } else {
        "trajectory".to_string()
    }
}

fn kind_of(spec: &TrajectorySpec) -> TrajectoryKind {
    match spec {
        TrajectorySpec::PaperEllipse => TrajectoryKind::PaperEllipse,
        TrajectorySpec::PaperEllipseSmooth => TrajectoryKind::PaperEllipseSmooth,
        TrajectorySpec::Ellipse { .. } => TrajectoryKind::Ellipse,
        TrajectorySpec::Circle { .. } => TrajectoryKind::Circle,
        TrajectorySpec::Line { .. } => TrajectoryKind::Line,
        TrajectorySpec::Ramp { .. } => TrajectoryKind::Ramp,
        TrajectorySpec::MinimumSnap { .. } => TrajectoryKind::MinimumSnap,
    }
}

/// Fills in the defaults of a deserialized file.
fn resolve(raw: RawScenario, source: Arc<Source>) -> Result<Scenario, ScenarioError> {
    let mut plant =
        generated::by_name(&raw.model).ok_or_else(|| unknown_model(&source, &raw.model))?;
    apply(&source, plant.as_mut(), "parameters", &raw.parameters)?;
    let info = plant.info();
    let (n, k, m) = (info.n(), info.k(), info.outputs.len());

    let name = raw.name.unwrap_or_else(|| {
        Path::new(source.origin()).file_stem().map_or_else(
            || "scenario".to_string(),
            |s| s.to_string_lossy().into_owned(),
        )
    });
    let design = DesignSpec {
        parameters: raw
            .design
            .and_then(|d| d.parameters)
            .unwrap_or_else(|| defaults::design_overrides(plant.as_ref())),
    };
    let trajectory = resolve_trajectory(&raw.trajectory, m, &source)?;

    let d = InversionSettings::default();
    let ri = raw.inversion;
    let inversion = InversionSettings {
        step: ri.step.unwrap_or(d.step),
        tolerance: ri.tolerance.unwrap_or(d.tolerance),
        max_iterations: ri.max_iterations.unwrap_or(d.max_iterations),
        pre_window: ri.pre_window.unwrap_or(d.pre_window),
        post_window: ri.post_window.unwrap_or(d.post_window),
        hyperbolicity_tolerance: ri
            .hyperbolicity_tolerance
            .unwrap_or(d.hyperbolicity_tolerance),
        max_state: ri.max_state.unwrap_or(d.max_state),
        stall_iterations: ri.stall_iterations.unwrap_or(d.stall_iterations),
        check_residual: ri.check_residual.unwrap_or(d.check_residual),
        coarsening: ri.coarsening.unwrap_or(d.coarsening),
        threads: ri.threads.unwrap_or(d.threads),
    };

    let controller = ControllerSpec {
        law: match raw.controller.law {
            None | Some(RawLaw::Tracking) => Law::Tracking,
            Some(RawLaw::FeedbackOnly) => Law::FeedbackOnly,
        },
        q: raw.controller.q.unwrap_or_else(|| defaults::q_weights(n)),
        r: raw.controller.r.unwrap_or_else(|| defaults::r_weights(k)),
    };
    let disturbances = DisturbanceSpec {
        rms_multiplicative: raw.disturbances.rms_multiplicative.unwrap_or(0.0),
        rms_additive: raw.disturbances.rms_additive.unwrap_or(0.0),
        seed: raw.disturbances.seed.unwrap_or(0),
    };
    let initial = InitialSpec {
        q: raw.initial.q.unwrap_or_else(|| vec![0.0; n]),
        qd: raw.initial.qd.unwrap_or_else(|| vec![0.0; n]),
    };

    let paper = defaults::is_paper_model(&raw.model);
    let rs = raw.simulation;
    let t_start = match rs.t_start {
        None => SimStart::At(0.0),
        Some(RawStart::At(t)) => SimStart::At(t),
        Some(RawStart::Window) => SimStart::Window,
    };
    let t_end = match rs.t_end {
        Some(t) => t,
        None if paper => defaults::PAPER_T_END,
        None => {
            // The trajectory's errors are reported by `validate`; here only its end is needed.
            let end = trajectory.build().map_or(f64::NAN, |t| t.end());
            end + inversion.post_window
        }
    };
    let simulation = SimulationSpec {
        t_start,
        t_end,
        sample_dt: rs.sample_dt.unwrap_or(defaults::SAMPLE_DT),
        rtol: rs.rtol.unwrap_or(defaults::RTOL),
        atol: rs.atol.unwrap_or(defaults::ATOL),
        fall_tilt: rs
            .fall_tilt
            .unwrap_or_else(|| defaults::fall_tilt(plant.as_ref())),
    };
    let window = match raw.metrics.window {
        Some([w0, w1]) => (w0, w1),
        None if paper => defaults::PAPER_WINDOW,
        None => {
            let t0 = match t_start {
                SimStart::At(t) => t,
                SimStart::Window => {
                    let start = trajectory.build().map_or(f64::NAN, |t| t.start());
                    start - inversion.pre_window
                }
            };
            (t0, t_end)
        }
    };
    let sweep = raw.sweep.map(|s| {
        let (from, to, count) = defaults::SWEEP_LEVELS;
        SweepSpec {
            levels: s.levels.map_or(Levels { from, to, count }, |l| Levels {
                from: l.from,
                to: l.to,
                count: l.count,
            }),
            seeds: s.seeds.unwrap_or_else(|| vec![0]),
        }
    });

    let output_dir = raw
        .output
        .dir
        .unwrap_or_else(|| std::path::Path::new("out").join(&name));
    Ok(Scenario {
        name,
        description: raw.description.unwrap_or_default(),
        model: raw.model,
        parameters: raw.parameters,
        design,
        trajectory,
        inversion,
        controller,
        disturbances,
        initial,
        simulation,
        metrics: MetricsSpec { window },
        sweep,
        output_dir,
        source,
    })
}

fn resolve_trajectory(
    raw: &RawTrajectory,
    outputs: usize,
    source: &Source,
) -> Result<TrajectorySpec, ScenarioError> {
    let kind = raw.kind;
    let allowed = kind.fields();
    if let Some(extra) = raw.present().into_iter().find(|f| !allowed.contains(f)) {
        let key = format!("trajectory.{extra}");
        let takes = if allowed.is_empty() {
            "it takes no other keys".to_string()
        } else {
            format!("its keys are: {}", allowed.join(", "))
        };
        return Err(ScenarioError::Invalid {
            at: Box::new(source.key_of(&[&key])),
            key,
            message: format!(
                "`{extra}` does not apply to kind = \"{}\" ({takes})",
                kind.name()
            ),
        });
    }
    let need = |field: &str, value: Option<f64>| value.ok_or_else(|| missing(source, kind, field));
    let ease = |e: Option<RawEase>| match e {
        None | Some(RawEase::Abrupt) => Ease::Abrupt,
        Some(RawEase::SmoothRamp(ramp)) => Ease::Smooth { ramp },
    };
    let origin = || vec![0.0; outputs];
    let velocity = || {
        raw.velocity
            .clone()
            .ok_or_else(|| missing(source, kind, "velocity"))
    };
    Ok(match kind {
        TrajectoryKind::PaperEllipse => TrajectorySpec::PaperEllipse,
        TrajectoryKind::PaperEllipseSmooth => TrajectorySpec::PaperEllipseSmooth,
        TrajectoryKind::Ellipse => TrajectorySpec::Ellipse {
            a: raw.a.unwrap_or(2.0),
            b: raw.b.unwrap_or(4.0),
            omega: raw.omega.unwrap_or(0.5),
            t0: raw.t0.unwrap_or(0.0),
            duration: raw.duration.unwrap_or(16.0 * std::f64::consts::PI),
            ease: ease(raw.ease),
        },
        TrajectoryKind::Circle => TrajectorySpec::Circle {
            center: raw.center.unwrap_or([0.0, 0.0]),
            radius: need("radius", raw.radius)?,
            omega: need("omega", raw.omega)?,
            phase0: raw.phase0.unwrap_or(0.0),
            t0: raw.t0.unwrap_or(0.0),
            duration: need("duration", raw.duration)?,
            ease: ease(raw.ease),
        },
        TrajectoryKind::Line => TrajectorySpec::Line {
            start: raw.start.clone().unwrap_or_else(origin),
            velocity: velocity()?,
            t0: raw.t0.unwrap_or(0.0),
            t1: need("t1", raw.t1)?,
            ease: ease(raw.ease),
        },
        TrajectoryKind::Ramp => TrajectorySpec::Ramp {
            start: raw.start.clone().unwrap_or_else(origin),
            velocity: velocity()?,
            t0: raw.t0.unwrap_or(0.0),
            t1: need("t1", raw.t1)?,
        },
        TrajectoryKind::MinimumSnap => TrajectorySpec::MinimumSnap {
            times: raw
                .times
                .clone()
                .ok_or_else(|| missing(source, kind, "times"))?,
            points: raw
                .points
                .clone()
                .ok_or_else(|| missing(source, kind, "points"))?,
            degree: raw.degree.unwrap_or(MinimumSnap::default().degree),
            max_acceleration: raw.max_acceleration,
        },
    })
}

fn missing(source: &Source, kind: TrajectoryKind, field: &str) -> ScenarioError {
    let key = format!("trajectory.{field}");
    ScenarioError::Invalid {
        at: Box::new(source.value_of(&[&key])),
        key,
        message: format!("kind = \"{}\" needs `{field}`", kind.name()),
    }
}
