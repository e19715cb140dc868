//! The pendulum animation: one self-contained HTML page (inline CSS, JavaScript and data) that
//! replays simulated runs side by side, each as a top view and a perspective view.
//!
//! The page needs nothing but a browser: no server, no network, so it can be mailed or opened
//! from a results folder as it is.

mod data;
mod page;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

/// What the page animates: runs of one pendulum on a common clock, and the cursor they follow.
#[derive(Debug, Clone, PartialEq)]
pub struct Animation {
    /// The page's heading.
    pub title: String,
    /// `L` (m): the centre of mass is `L` from the pivot, the beam is `2 L` long.
    pub half_length: f64,
    /// The sample times (s), non-decreasing, shared by the cursor and every run.
    pub t: Vec<f64>,
    /// The desired output `(x_d, y_d)` (m) at each sample.
    pub cursor: Vec<[f64; 2]>,
    /// The runs, shown side by side in this order.
    pub runs: Vec<AnimatedRun>,
}

/// One simulated run of the pendulum.
#[derive(Debug, Clone, PartialEq)]
pub struct AnimatedRun {
    /// The column heading, e.g. `"tracking (42)"`.
    pub name: String,
    /// The pivot `(x, y)` (m) at each sample.
    pub pivot: Vec<[f64; 2]>,
    /// The tilt `(X, Y)` (m) at each sample: the centre of mass is at
    /// `(x + X, y + Y, sqrt(L^2 - X^2 - Y^2))`, the beam's top at twice that offset from the pivot.
    /// A non-finite sample repeats the last finite one.
    pub tilt: Vec<[f64; 2]>,
    /// When the run fell, if it did: the page says so and freezes the run's pose from then on.
    pub fell_at: Option<f64>,
}

/// Why the page could not be written.
#[derive(Debug, thiserror::Error)]
pub enum AnimationError {
    /// There is nothing to animate.
    #[error("animation `{title}`: {what}")]
    Empty {
        /// The animation's title.
        title: String,
        /// What is missing.
        what: &'static str,
    },
    /// The half length is not a positive, finite number.
    #[error("animation `{title}`: the half length L must be finite and positive, not {value}")]
    BadLength {
        /// The animation's title.
        title: String,
        /// The value given.
        value: f64,
    },
    /// A per-sample list has a different length than `t`.
    #[error("animation `{title}`: {what} has {len} samples but t has {expected}")]
    LengthMismatch {
        /// The animation's title.
        title: String,
        /// Which list, e.g. "cursor" or "run `tracking (42)` pivot".
        what: String,
        /// Its length.
        len: usize,
        /// The length of `t`.
        expected: usize,
    },
    /// The sample times are not finite and non-decreasing, or a fall time is not finite.
    #[error("animation `{title}`: {what}")]
    BadTime {
        /// The animation's title.
        title: String,
        /// What is wrong, with the index.
        what: String,
    },
    /// The page could not be written.
    #[error("writing {}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
}

/// Writes the animation page to `path` (its directory must exist). The same animation always
/// gives the same bytes.
pub fn write_html(anim: &Animation, path: &Path) -> Result<(), AnimationError> {
    validate(anim)?;
    let html = page::html(anim);
    std::fs::write(path, html).map_err(|source| AnimationError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn validate(anim: &Animation) -> Result<(), AnimationError> {
    let title = || anim.title.clone();
    if !(anim.half_length.is_finite() && anim.half_length > 0.0) {
        return Err(AnimationError::BadLength {
            title: title(),
            value: anim.half_length,
        });
    }
    if anim.t.is_empty() {
        return Err(AnimationError::Empty {
            title: title(),
            what: "there are no samples (t is empty)",
        });
    }
    if anim.runs.is_empty() {
        return Err(AnimationError::Empty {
            title: title(),
            what: "there are no runs",
        });
    }
    let n = anim.t.len();
    let check = |what: String, len: usize| {
        if len == n {
            Ok(())
        } else {
            Err(AnimationError::LengthMismatch {
                title: title(),
                what,
                len,
                expected: n,
            })
        }
    };
    check("cursor".into(), anim.cursor.len())?;
    for run in &anim.runs {
        check(format!("run `{}` pivot", run.name), run.pivot.len())?;
        check(format!("run `{}` tilt", run.name), run.tilt.len())?;
        if let Some(f) = run.fell_at
            && !f.is_finite()
        {
            return Err(AnimationError::BadTime {
                title: title(),
                what: format!("run `{}` fell at a non-finite time {f}", run.name),
            });
        }
    }
    if let Some(i) = anim.t.iter().position(|t| !t.is_finite()) {
        return Err(AnimationError::BadTime {
            title: title(),
            what: format!("t[{i}] = {} is not finite", anim.t[i]),
        });
    }
    if let Some(i) = anim.t.windows(2).position(|w| w[1] < w[0]) {
        return Err(AnimationError::BadTime {
            title: title(),
            what: format!(
                "t decreases from t[{i}] = {} to t[{}] = {}",
                anim.t[i],
                i + 1,
                anim.t[i + 1]
            ),
        });
    }
    Ok(())
}
