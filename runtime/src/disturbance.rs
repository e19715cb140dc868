//! The deterministic exogenous disturbances of Section 5, (44)-(45).
//!
//! The paper gives the form of the disturbances, sums of sines, but not their frequencies and
//! phases; the project fixes them so that every run is reproducible. Channel `c = 1, 2, ...` is
//!
//! ```text
//! Delta_c(t) = A_c sum_{k=1..5} sin(w_ck t + p_ck),    A_c = RMS_c sqrt(2/5),
//! w_ck = 0.4 k + 0.15 c  [rad/s],
//! p_ck = 2 pi frac(0.6180339887 (5 (c - 1) + k) + 0.7548776662 seed),
//! ```
//!
//! so that, by (45), `RMS(Delta_c) = sqrt(1/2 sum_k A_c^2) = RMS_c`. The frequencies of one
//! channel are distinct, which is what (45) needs; the phases are a low-discrepancy (golden
//! ratio) sequence, shifted by the seed with the plastic number's reciprocal.
//!
//! For the pendulum, channels 1..6 are `Delta_11, Delta_21, Delta_31, Delta_41, Delta_12,
//! Delta_22` and (44) gives the disturbance forces
//! `v_f = (Delta_11 x' + Delta_12, Delta_21 y' + Delta_22, Delta_31 X', Delta_41 Y')`.
//! The viscous friction `-C q'` of (44) is not included here: the generated models carry it
//! (parameters `Cx, Cy, CX, CY`). Other models map channels to coordinates with [`ChannelMap`].

/// The number of sines per channel (M in (44)).
pub const HARMONICS: usize = 5;

/// The frequency `w_ck = 0.4 k + 0.15 c` (rad/s) of harmonic `k = 1..=5` of channel `c = 1, 2,
/// ...` (1-based, as in the formula of the module documentation).
pub fn frequency(c: usize, k: usize) -> f64 {
    0.4 * k as f64 + 0.15 * c as f64
}

/// The phase `p_ck = 2 pi frac(0.6180339887 (5 (c - 1) + k) + 0.7548776662 seed)` of harmonic
/// `k = 1..=5` of channel `c = 1, 2, ...` (1-based).
pub fn phase(c: usize, k: usize, seed: u64) -> f64 {
    let index = (5 * c.saturating_sub(1) + k) as f64;
    let x = 0.6180339887 * index + 0.7548776662 * seed as f64;
    2.0 * std::f64::consts::PI * (x - x.floor())
}

/// How the generalized force on one coordinate takes the disturbance channels:
/// `v_f,i = Delta_multiplicative(t) q'_i + Delta_additive(t)` (channel indices are 0-based;
/// `None` for no such term).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ChannelMap {
    /// The channel multiplying the coordinate's velocity (a friction-like disturbance,
    /// `Delta_i1` in (44)).
    pub multiplicative: Option<usize>,
    /// The channel added as a force (`Delta_i2` in (44)).
    pub additive: Option<usize>,
}

/// Invalid disturbance specifications or arguments.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DisturbanceError {
    /// An RMS value is negative or not finite.
    #[error("channel {channel}: invalid RMS {rms}")]
    Rms {
        /// The 0-based channel.
        channel: usize,
        /// The value given.
        rms: f64,
    },
    /// A coordinate's map names a channel that does not exist.
    #[error("coordinate {coordinate} refers to channel {channel}, but there are only {channels}")]
    UnknownChannel {
        /// The coordinate.
        coordinate: usize,
        /// The channel named.
        channel: usize,
        /// The number of channels.
        channels: usize,
    },
    /// A slice has the wrong length.
    #[error("argument `{argument}` has length {got}, expected {expected}")]
    Dimension {
        /// The argument.
        argument: &'static str,
        /// The length needed.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

/// A set of disturbance channels and their map onto a model's coordinates ((44) for the
/// pendulum, see [`Disturbances::paper`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Disturbances {
    rms: Vec<f64>,
    seed: u64,
    map: Vec<ChannelMap>,
    /// `A_c` per channel.
    amplitude: Vec<f64>,
    /// The channels in blocks of [`LANES`], laid out for evaluation (see [`Block`]).
    blocks: Vec<Block>,
}

/// Channels evaluated side by side: independent lanes let the compiler vectorize the harmonic
/// recurrences, which are otherwise a chain of dependent rotations. Six, the pendulum's channel
/// count, wastes no lane there (8 lanes cost 4 % more instructions per closed-loop run, 4 lanes
/// 1.6 %).
const LANES: usize = 6;

/// `LANES` channels' amplitudes and `sin p_ck`, `cos p_ck` (zero in the padding lanes past the
/// last channel).
#[derive(Clone, Debug, PartialEq)]
struct Block {
    amplitude: [f64; LANES],
    sin_phase: [[f64; LANES]; HARMONICS],
    cos_phase: [[f64; LANES]; HARMONICS],
}

impl Disturbances {
    /// Channels with the given RMS values (45), phases from `seed`, and a map with one entry per
    /// coordinate of the model.
    pub fn new(rms: Vec<f64>, seed: u64, map: Vec<ChannelMap>) -> Result<Self, DisturbanceError> {
        for (channel, &r) in rms.iter().enumerate() {
            if !(r.is_finite() && r >= 0.0) {
                return Err(DisturbanceError::Rms { channel, rms: r });
            }
        }
        let channels = rms.len();
        for (coordinate, m) in map.iter().enumerate() {
            for channel in [m.multiplicative, m.additive].into_iter().flatten() {
                if channel >= channels {
                    return Err(DisturbanceError::UnknownChannel {
                        coordinate,
                        channel,
                        channels,
                    });
                }
            }
        }
        let amplitude: Vec<f64> = rms
            .iter()
            .map(|r| r * (2.0 / HARMONICS as f64).sqrt())
            .collect();
        let blocks = (0..channels.div_ceil(LANES))
            .map(|b| {
                let mut block = Block {
                    amplitude: [0.0; LANES],
                    sin_phase: [[0.0; LANES]; HARMONICS],
                    cos_phase: [[0.0; LANES]; HARMONICS],
                };
                for lane in 0..LANES {
                    let ci = b * LANES + lane;
                    if ci >= channels {
                        break;
                    }
                    block.amplitude[lane] = amplitude[ci];
                    for k in 0..HARMONICS {
                        let (sp, cp) = phase(ci + 1, k + 1, seed).sin_cos();
                        block.sin_phase[k][lane] = sp;
                        block.cos_phase[k][lane] = cp;
                    }
                }
                block
            })
            .collect();
        Ok(Disturbances {
            rms,
            seed,
            map,
            amplitude,
            blocks,
        })
    }

    /// The pendulum's disturbances of Section 5: channels 1..6 are `Delta_11, Delta_21,
    /// Delta_31, Delta_41` (RMS `rms_i1`, in N s/m) and `Delta_12, Delta_22` (RMS `rms_i2`, in N),
    /// mapped onto `q = (x, y, X, Y)` as in (44). Case 1 is `paper(0.01, 0.02, 0)`, Case 2
    /// `paper(0.05, 0.1, 0)`.
    pub fn paper(rms_i1: f64, rms_i2: f64, seed: u64) -> Result<Self, DisturbanceError> {
        let map = vec![
            ChannelMap {
                multiplicative: Some(0),
                additive: Some(4),
            },
            ChannelMap {
                multiplicative: Some(1),
                additive: Some(5),
            },
            ChannelMap {
                multiplicative: Some(2),
                additive: None,
            },
            ChannelMap {
                multiplicative: Some(3),
                additive: None,
            },
        ];
        Disturbances::new(
            vec![rms_i1, rms_i1, rms_i1, rms_i1, rms_i2, rms_i2],
            seed,
            map,
        )
    }

    /// No disturbance at all, for a model with `coordinates` coordinates.
    pub fn none(coordinates: usize) -> Self {
        Disturbances {
            rms: Vec::new(),
            seed: 0,
            map: vec![ChannelMap::default(); coordinates],
            amplitude: Vec::new(),
            blocks: Vec::new(),
        }
    }

    /// The nominal RMS of each channel, (45).
    pub fn rms(&self) -> &[f64] {
        &self.rms
    }

    /// The seed of the phases.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The map onto the model's coordinates.
    pub fn map(&self) -> &[ChannelMap] {
        &self.map
    }

    /// The number of channels.
    pub fn channels(&self) -> usize {
        self.rms.len()
    }

    /// The number of coordinates the map covers.
    pub fn coordinates(&self) -> usize {
        self.map.len()
    }

    /// The amplitude `A_c = RMS_c sqrt(2/5)` of every sine of channel `channel` (0-based), if it
    /// exists.
    pub fn amplitude(&self, channel: usize) -> Option<f64> {
        self.amplitude.get(channel).copied()
    }

    /// All channels at time `t`, into `out` (one entry per channel).
    pub fn delta_into(&self, t: f64, out: &mut [f64]) -> Result<(), DisturbanceError> {
        if out.len() != self.channels() {
            return Err(DisturbanceError::Dimension {
                argument: "out",
                expected: self.channels(),
                got: out.len(),
            });
        }
        // w_ck t = 0.4 t + c (0.15 t) + (k - 1) (0.4 t): rotations by 0.15 t from channel to
        // channel and by 0.4 t from harmonic to harmonic, and both rotations from one sin_cos,
        // since 0.4 = 8 x 0.05 and 0.15 = 3 x 0.05: e^(i 0.4 t) = w^8 (three squarings) and
        // e^(i 0.15 t) = w^3 with w = e^(i 0.05 t). The rounding this adds (about one ulp per
        // rotation or squaring) is far below any tolerance in use, and it cuts the six pendulum
        // channels from 30 sines to one sin_cos, which matters because the disturbances sit in
        // every RHS evaluation. `frequency` states the same 0.4 and 0.15.
        let (s1, c1) = (0.05 * t).sin_cos();
        let square = |(s, c): (f64, f64)| (2.0 * s * c, c * c - s * s);
        let (s2, c2) = square((s1, c1));
        let (s_chan, c_chan) = (s2 * c1 + c2 * s1, c2 * c1 - s2 * s1);
        let (s_step, c_step) = square(square((s2, c2)));
        let (mut s_base, mut c_base) = (s_step, c_step);
        for (block, out) in self.blocks.iter().zip(out.chunks_mut(LANES)) {
            let mut s = [0.0; LANES];
            let mut c = [0.0; LANES];
            for lane in 0..LANES {
                (s_base, c_base) = (
                    s_base * c_chan + c_base * s_chan,
                    c_base * c_chan - s_base * s_chan,
                );
                s[lane] = s_base;
                c[lane] = c_base;
            }
            // Harmonic k + 1 from k and k - 1 by the three-term recurrence
            // sin(x + X) = 2 cos X sin x - sin(x - X) (and likewise for cos): two operations per
            // value where a rotation takes three. The second harmonic comes by rotation.
            let mut sum = [0.0; LANES];
            let (mut s_prev, mut c_prev) = ([0.0; LANES], [0.0; LANES]);
            let twice_cos = 2.0 * c_step;
            for k in 0..HARMONICS {
                let (sp, cp) = (&block.sin_phase[k], &block.cos_phase[k]);
                for lane in 0..LANES {
                    sum[lane] += s[lane] * cp[lane] + c[lane] * sp[lane];
                }
                if k + 1 == HARMONICS {
                    break;
                }
                for lane in 0..LANES {
                    let (sn, cn) = if k == 0 {
                        (
                            s[lane] * c_step + c[lane] * s_step,
                            c[lane] * c_step - s[lane] * s_step,
                        )
                    } else {
                        (
                            twice_cos * s[lane] - s_prev[lane],
                            twice_cos * c[lane] - c_prev[lane],
                        )
                    };
                    (s_prev[lane], c_prev[lane]) = (s[lane], c[lane]);
                    (s[lane], c[lane]) = (sn, cn);
                }
            }
            for ((o, v), a) in out.iter_mut().zip(&sum).zip(&block.amplitude) {
                *o = a * v;
            }
        }
        Ok(())
    }

    /// All channels at time `t` (for the pendulum: `[Delta_11, Delta_21, Delta_31, Delta_41,
    /// Delta_12, Delta_22]`).
    pub fn delta(&self, t: f64) -> Vec<f64> {
        let mut out = vec![0.0; self.channels()];
        // The length matches by construction.
        let _ = self.delta_into(t, &mut out);
        out
    }

    /// The disturbance forces `v_f` of (44) (without the viscous friction, which the generated
    /// models include) at time `t` and velocities `qd`, into `out` (one entry per coordinate).
    pub fn generalized_forces_into(
        &self,
        t: f64,
        qd: &[f64],
        out: &mut [f64],
    ) -> Result<(), DisturbanceError> {
        let n = self.coordinates();
        if qd.len() != n {
            return Err(DisturbanceError::Dimension {
                argument: "qd",
                expected: n,
                got: qd.len(),
            });
        }
        if out.len() != n {
            return Err(DisturbanceError::Dimension {
                argument: "out",
                expected: n,
                got: out.len(),
            });
        }
        // Channels are few (6 for the pendulum): a stack buffer avoids an allocation per RHS
        // call; larger sets fall back to the heap.
        let mut stack = [0.0; 16];
        let mut heap = Vec::new();
        let delta: &mut [f64] = if self.channels() <= stack.len() {
            &mut stack[..self.channels()]
        } else {
            heap.resize(self.channels(), 0.0);
            &mut heap
        };
        self.delta_into(t, delta)?;
        for ((o, m), &v) in out.iter_mut().zip(&self.map).zip(qd) {
            let mult = m.multiplicative.map_or(0.0, |c| delta[c] * v);
            let add = m.additive.map_or(0.0, |c| delta[c]);
            *o = mult + add;
        }
        Ok(())
    }

    /// The disturbance forces `v_f` of (44) at time `t` and velocities `qd`.
    pub fn generalized_forces(&self, t: f64, qd: &[f64]) -> Result<Vec<f64>, DisturbanceError> {
        let mut out = vec![0.0; self.coordinates()];
        self.generalized_forces_into(t, qd, &mut out)?;
        Ok(out)
    }

    /// The combined nominal RMS of the additive channels, (47) for the pendulum
    /// (`RMS_Delta12,22 = sqrt(RMS_12^2 + RMS_22^2)`).
    pub fn additive_rms(&self) -> f64 {
        let mut seen = vec![false; self.channels()];
        let mut sum = 0.0;
        for c in self.map.iter().filter_map(|m| m.additive) {
            if !seen[c] {
                seen[c] = true;
                sum += self.rms[c] * self.rms[c];
            }
        }
        sum.sqrt()
    }
}
