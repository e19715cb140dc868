//! The named trajectories: the paper's ellipse (35)-(37), ellipses and circles with an abrupt or
//! smooth start, and constant-speed lines (Remark 1 of Section 4.3).

use super::{Ease, Extension, Piece, Trajectory, TrajectoryError, finite};

/// `W(u) = int_0^u S`, `S` the degree-9 smoothstep: coefficients of `u^0 ..= u^10`. `W(1) = 1/2`,
/// `W' = S` vanishes to order 4 at 0 and equals 1 (with derivatives 1..4 zero) at 1.
const RAMP: [f64; 11] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 21.0, -60.0, 67.5, -35.0, 7.0];

fn positive(x: f64, what: &'static str, t: f64) -> Result<f64, TrajectoryError> {
    finite(x, t, what)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(TrajectoryError::Invalid {
            what,
            value: x,
            reason: "must be positive",
            t,
        })
    }
}

/// One piece of a phase: `(start, end, origin, unit, coefficients)` of the polynomial phase
/// `theta = sum_j c_j ((t - origin) / unit)^j` on `[start, end]`.
type PhasePiece = (f64, f64, f64, f64, Vec<f64>);

/// The phase `theta(t)` of a path traversed at angular speed `omega` for `duration` seconds of
/// full-speed-equivalent time from `t0`.
fn phase_pieces(
    omega: f64,
    phase0: f64,
    t0: f64,
    duration: f64,
    ease: Ease,
) -> Result<Vec<PhasePiece>, TrajectoryError> {
    match ease {
        Ease::Abrupt => Ok(vec![(t0, t0 + duration, t0, 1.0, vec![phase0, omega])]),
        Ease::Smooth { ramp } => {
            let ramp = positive(ramp, "ramp", t0)?;
            if ramp > duration {
                return Err(TrajectoryError::Invalid {
                    what: "ramp",
                    value: ramp,
                    reason: "must not exceed the duration",
                    t: t0,
                });
            }
            let te = t0 + duration + ramp;
            let up: Vec<f64> = RAMP
                .iter()
                .enumerate()
                .map(|(j, w)| if j == 0 { phase0 } else { omega * ramp * w })
                .collect();
            // Run backwards from the end (unit -ramp), so the ramp-down mirrors the ramp-up.
            let down: Vec<f64> = RAMP
                .iter()
                .enumerate()
                .map(|(j, w)| {
                    if j == 0 {
                        phase0 + omega * duration
                    } else {
                        -omega * ramp * w
                    }
                })
                .collect();
            let mut out = vec![(t0, t0 + ramp, t0, ramp, up)];
            if duration > ramp {
                out.push((
                    t0 + ramp,
                    te - ramp,
                    t0 + ramp,
                    1.0,
                    vec![phase0 + omega * ramp / 2.0, omega],
                ));
            }
            out.push((te - ramp, te, te, -ramp, down));
            Ok(out)
        }
    }
}

impl Trajectory {
    /// The desired outputs (35)-(37) of the paper: `x_d = a (1 - cos(omega t))`,
    /// `y_d = b sin(omega t)` on `[0, 16 pi]` with `a = 2`, `b = 4`, `omega = 0.5 rad/s`
    /// (ERRATA item 5), at rest at the origin outside. `y_d'` jumps by `b omega = 2` at both
    /// ends and `x_d''` by `a omega^2 = 0.5`: both ends are breakpoints of jump order 1.
    pub fn paper_ellipse() -> Trajectory {
        Trajectory::ellipse(
            2.0,
            4.0,
            0.5,
            0.0,
            16.0 * std::f64::consts::PI,
            Ease::Abrupt,
        )
        .unwrap_or_else(|_| unreachable!("the paper's ellipse has valid parameters"))
    }

    /// The paper's ellipse (same size, same four laps) with a C^5 start and stop: the phase
    /// speed ramps up over the first `4 pi` seconds and down over the last (see [`Ease::Smooth`]),
    /// so the motion lasts `20 pi` s instead of `16 pi`. Smooth enough (C^4) for exact tracking.
    pub fn paper_ellipse_smooth() -> Trajectory {
        let pi = std::f64::consts::PI;
        Trajectory::ellipse(
            2.0,
            4.0,
            0.5,
            0.0,
            16.0 * pi,
            Ease::Smooth { ramp: 4.0 * pi },
        )
        .unwrap_or_else(|_| unreachable!("the smooth ellipse has valid parameters"))
    }

    /// The ellipse of (35) in general: `x_d = a (1 - cos theta)`, `y_d = b sin theta` with
    /// `theta = omega (t - t0)` (or its eased version), for `duration` seconds of full-speed
    /// phase, at rest at the origin before and at the final point after.
    pub fn ellipse(
        a: f64,
        b: f64,
        omega: f64,
        t0: f64,
        duration: f64,
        ease: Ease,
    ) -> Result<Trajectory, TrajectoryError> {
        finite(a, t0, "a")?;
        finite(b, t0, "b")?;
        finite(omega, t0, "omega")?;
        finite(t0, t0, "t0")?;
        positive(duration, "duration", t0)?;
        harmonic_path(
            [a, 0.0],
            [-a, 0.0],
            [0.0, b],
            omega,
            0.0,
            t0,
            duration,
            ease,
        )
    }

    /// A circle of `radius` about `center`, `(cx + r cos theta, cy + r sin theta)` with
    /// `theta = phase0 + omega (t - t0)` (or its eased version; negative `omega` runs clockwise),
    /// for `duration` seconds of full-speed phase, at rest at its start and end points outside.
    #[allow(clippy::too_many_arguments)]
    pub fn circle(
        center: [f64; 2],
        radius: f64,
        omega: f64,
        phase0: f64,
        t0: f64,
        duration: f64,
        ease: Ease,
    ) -> Result<Trajectory, TrajectoryError> {
        finite(center[0], t0, "center")?;
        finite(center[1], t0, "center")?;
        positive(radius, "radius", t0)?;
        finite(omega, t0, "omega")?;
        finite(phase0, t0, "phase0")?;
        finite(t0, t0, "t0")?;
        positive(duration, "duration", t0)?;
        harmonic_path(
            center,
            [radius, 0.0],
            [0.0, radius],
            omega,
            phase0,
            t0,
            duration,
            ease,
        )
    }

    /// A straight line at constant `velocity` forever (Remark 1: always achievable), at rest at
    /// `start` before `t0` and leaving it abruptly or along the C^5 ramp of [`Ease::Smooth`]
    /// (`y_d = start + velocity ramp W((t - t0) / ramp)`, then `start + velocity (t - t0 -
    /// ramp / 2)`). `t1 > t0` only marks the end of the interesting part (the span).
    pub fn line(
        start: &[f64],
        velocity: &[f64],
        t0: f64,
        t1: f64,
        ease: Ease,
    ) -> Result<Trajectory, TrajectoryError> {
        line_checks(start, velocity, t0, t1)?;
        let mut pieces = Vec::new();
        let mut t_cruise = t0;
        let mut offset = 0.0;
        if let Ease::Smooth { ramp } = ease {
            let ramp = positive(ramp, "ramp", t0)?;
            if t0 + ramp >= t1 {
                return Err(TrajectoryError::Invalid {
                    what: "ramp",
                    value: ramp,
                    reason: "must end before t1",
                    t: t0,
                });
            }
            let coeffs: Vec<Vec<f64>> = start
                .iter()
                .zip(velocity)
                .map(|(&p, &v)| {
                    RAMP.iter()
                        .enumerate()
                        .map(|(j, w)| if j == 0 { p } else { v * ramp * w })
                        .collect()
                })
                .collect();
            pieces.push(Piece::polynomial(t0, t0 + ramp, t0, ramp, &coeffs)?);
            t_cruise = t0 + ramp;
            offset = ramp / 2.0;
        }
        let coeffs: Vec<Vec<f64>> = start
            .iter()
            .zip(velocity)
            .map(|(&p, &v)| vec![p + v * offset, v])
            .collect();
        pieces.push(Piece::polynomial(t_cruise, t1, t_cruise, 1.0, &coeffs)?);
        Trajectory::from_pieces(pieces, Extension::Rest, Extension::Continue, Some(0))
    }

    /// The pure ramp `y_d = point + velocity (t - t0)` for all `t` (from minus infinity, so the
    /// internal dynamics never leave their equilibrium); `[t0, t1]` is its span.
    pub fn ramp(
        point: &[f64],
        velocity: &[f64],
        t0: f64,
        t1: f64,
    ) -> Result<Trajectory, TrajectoryError> {
        line_checks(point, velocity, t0, t1)?;
        let coeffs: Vec<Vec<f64>> = point
            .iter()
            .zip(velocity)
            .map(|(&p, &v)| vec![p, v])
            .collect();
        let piece = Piece::polynomial(t0, t1, t0, 1.0, &coeffs)?;
        Trajectory::from_pieces(
            vec![piece],
            Extension::Continue,
            Extension::Continue,
            Some(crate::trajectory::MAX_ORDER),
        )
    }
}

fn line_checks(start: &[f64], velocity: &[f64], t0: f64, t1: f64) -> Result<(), TrajectoryError> {
    finite(t0, t0, "t0")?;
    finite(t1, t0, "t1")?;
    super::all_finite(start, t0, "start")?;
    super::all_finite(velocity, t0, "velocity")?;
    if velocity.len() != start.len() || start.is_empty() {
        return Err(TrajectoryError::Dimension {
            what: "velocity",
            expected: start.len().max(1),
            got: velocity.len(),
            t: t0,
        });
    }
    if t1 <= t0 {
        return Err(TrajectoryError::NotIncreasing {
            index: 1,
            previous: t0,
            t: t1,
        });
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn harmonic_path(
    center: [f64; 2],
    cos_amp: [f64; 2],
    sin_amp: [f64; 2],
    omega: f64,
    phase0: f64,
    t0: f64,
    duration: f64,
    ease: Ease,
) -> Result<Trajectory, TrajectoryError> {
    let pieces = phase_pieces(omega, phase0, t0, duration, ease)?
        .into_iter()
        .map(|(s, e, origin, unit, phase)| {
            Piece::harmonic(s, e, origin, unit, &center, &cos_amp, &sin_amp, &phase)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let required = match ease {
        Ease::Abrupt => Some(0),
        Ease::Smooth { .. } => Some(crate::trajectory::MAX_ORDER),
    };
    Trajectory::from_pieces(pieces, Extension::Rest, Extension::Rest, required)
}
