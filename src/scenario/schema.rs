//! The scenario file as written: serde structs that mirror the TOML keys one to one, every key
//! optional unless the schema requires it, unknown keys refused. Defaults and checks that need
//! the model come after, in [`spec`](super::spec).

use std::collections::BTreeMap;
use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, Visitor};

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScenario {
    pub name: Option<String>,
    pub description: Option<String>,
    pub model: String,
    #[serde(default)]
    pub parameters: BTreeMap<String, f64>,
    pub design: Option<RawDesign>,
    pub trajectory: RawTrajectory,
    #[serde(default)]
    pub inversion: RawInversion,
    #[serde(default)]
    pub controller: RawController,
    #[serde(default)]
    pub disturbances: RawDisturbances,
    #[serde(default)]
    pub initial: RawInitial,
    #[serde(default)]
    pub simulation: RawSimulation,
    #[serde(default)]
    pub metrics: RawMetrics,
    pub sweep: Option<RawSweep>,
    #[serde(default)]
    pub output: RawOutput,
}

/// `[output]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawOutput {
    pub dir: Option<std::path::PathBuf>,
}

/// `[design]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDesign {
    pub parameters: Option<BTreeMap<String, f64>>,
}

/// The trajectory kinds, as `trajectory.kind` spells them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum TrajectoryKind {
    /// (35)-(37) with the paper's values.
    PaperEllipse,
    /// The paper's ellipse with a C^5 start and stop.
    PaperEllipseSmooth,
    /// (35) with any size, speed and start.
    Ellipse,
    /// A circle.
    Circle,
    /// A constant-speed line leaving rest (Remark 1).
    Line,
    /// A constant-speed line for all time.
    Ramp,
    /// A minimum-snap C^4 profile through waypoints, at rest at both ends.
    MinimumSnap,
}

impl TrajectoryKind {
    /// The name as written in the file.
    pub(crate) fn name(self) -> &'static str {
        match self {
            TrajectoryKind::PaperEllipse => "paper_ellipse",
            TrajectoryKind::PaperEllipseSmooth => "paper_ellipse_smooth",
            TrajectoryKind::Ellipse => "ellipse",
            TrajectoryKind::Circle => "circle",
            TrajectoryKind::Line => "line",
            TrajectoryKind::Ramp => "ramp",
            TrajectoryKind::MinimumSnap => "minimum_snap",
        }
    }

    /// The `[trajectory]` keys this kind takes besides `kind`.
    pub(crate) fn fields(self) -> &'static [&'static str] {
        match self {
            TrajectoryKind::PaperEllipse | TrajectoryKind::PaperEllipseSmooth => &[],
            TrajectoryKind::Ellipse => &["a", "b", "omega", "t0", "duration", "ease"],
            TrajectoryKind::Circle => &[
                "center", "radius", "omega", "phase0", "t0", "duration", "ease",
            ],
            TrajectoryKind::Line => &["start", "velocity", "t0", "t1", "ease"],
            TrajectoryKind::Ramp => &["start", "velocity", "t0", "t1"],
            TrajectoryKind::MinimumSnap => &["times", "points", "degree", "max_acceleration"],
        }
    }
}

/// `[trajectory]`: one flat table for every kind, so that each key keeps its own position for
/// messages (an internally tagged enum would buffer the table and lose them); which keys a kind
/// accepts is checked afterwards.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTrajectory {
    pub kind: TrajectoryKind,
    pub a: Option<f64>,
    pub b: Option<f64>,
    pub omega: Option<f64>,
    pub t0: Option<f64>,
    pub duration: Option<f64>,
    pub ease: Option<RawEase>,
    pub center: Option<[f64; 2]>,
    pub radius: Option<f64>,
    pub phase0: Option<f64>,
    pub start: Option<Vec<f64>>,
    pub velocity: Option<Vec<f64>>,
    pub t1: Option<f64>,
    pub times: Option<Vec<f64>>,
    pub points: Option<Vec<Vec<f64>>>,
    pub degree: Option<usize>,
    pub max_acceleration: Option<f64>,
}

impl RawTrajectory {
    /// The keys present, for the per-kind check.
    pub(crate) fn present(&self) -> Vec<&'static str> {
        let flags = [
            ("a", self.a.is_some()),
            ("b", self.b.is_some()),
            ("omega", self.omega.is_some()),
            ("t0", self.t0.is_some()),
            ("duration", self.duration.is_some()),
            ("ease", self.ease.is_some()),
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("phase0", self.phase0.is_some()),
            ("start", self.start.is_some()),
            ("velocity", self.velocity.is_some()),
            ("t1", self.t1.is_some()),
            ("times", self.times.is_some()),
            ("points", self.points.is_some()),
            ("degree", self.degree.is_some()),
            ("max_acceleration", self.max_acceleration.is_some()),
        ];
        flags
            .into_iter()
            .filter_map(|(k, on)| on.then_some(k))
            .collect()
    }
}

/// `trajectory.ease`: `"abrupt"` or `{ smooth_ramp = <seconds> }`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RawEase {
    Abrupt,
    SmoothRamp(f64),
}

/// `[inversion]`: the fields of `runtime::inversion::InversionSettings`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawInversion {
    pub step: Option<f64>,
    pub tolerance: Option<f64>,
    pub max_iterations: Option<usize>,
    pub pre_window: Option<f64>,
    pub post_window: Option<f64>,
    pub hyperbolicity_tolerance: Option<f64>,
    pub max_state: Option<f64>,
    pub stall_iterations: Option<usize>,
    pub check_residual: Option<bool>,
    pub coarsening: Option<usize>,
    pub threads: Option<usize>,
}

/// `controller.law`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RawLaw {
    Tracking,
    FeedbackOnly,
}

/// `[controller]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawController {
    pub law: Option<RawLaw>,
    pub q: Option<Vec<f64>>,
    pub r: Option<Vec<f64>>,
}

/// `[disturbances]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawDisturbances {
    pub rms_multiplicative: Option<f64>,
    pub rms_additive: Option<f64>,
    pub seed: Option<u64>,
}

/// `[initial]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawInitial {
    pub q: Option<Vec<f64>>,
    pub qd: Option<Vec<f64>>,
}

/// `[simulation]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSimulation {
    pub t_start: Option<RawStart>,
    pub t_end: Option<f64>,
    pub sample_dt: Option<f64>,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    pub fall_tilt: Option<f64>,
}

/// `simulation.t_start`: a time, or `"window"`.
#[derive(Clone, Copy, Debug)]
pub(crate) enum RawStart {
    At(f64),
    Window,
}

impl<'de> Deserialize<'de> for RawStart {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct StartVisitor;
        impl Visitor<'_> for StartVisitor {
            type Value = RawStart;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a time in seconds or the string \"window\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<RawStart, E> {
                Ok(RawStart::At(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<RawStart, E> {
                Ok(RawStart::At(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<RawStart, E> {
                Ok(RawStart::At(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RawStart, E> {
                if v == "window" {
                    Ok(RawStart::Window)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
        }
        deserializer.deserialize_any(StartVisitor)
    }
}

/// `[metrics]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMetrics {
    pub window: Option<[f64; 2]>,
}

/// `[sweep]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawSweep {
    pub levels: Option<RawLevels>,
    pub seeds: Option<Vec<u64>>,
}

/// `sweep.levels`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLevels {
    pub from: f64,
    pub to: f64,
    pub count: usize,
}
