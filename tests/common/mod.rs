//! Shared test support: a deterministic random source and the paper's formulas, transcribed by hand
//! (never produced by the engine) as oracles.
#![allow(dead_code, non_snake_case)]

/// SplitMix64: a tiny deterministic generator, so that failures reproduce.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// A point (X, Y) with sqrt(X^2 + Y^2) < frac * L: inside U.
    pub fn in_disc(&mut self, radius: f64) -> (f64, f64) {
        loop {
            let (a, b) = (self.uniform(-radius, radius), self.uniform(-radius, radius));
            if a * a + b * b < radius * radius {
                return (a, b);
            }
        }
    }

    /// A random pendulum state inside U (up to 0.95 L from upright) with random velocities,
    /// inputs and disturbance channels: `(q, q', u, v_f)`.
    #[allow(clippy::type_complexity)]
    pub fn pendulum_point(&mut self, l: f64) -> ([f64; 4], [f64; 4], [f64; 2], [f64; 4]) {
        let (x, y) = self.in_disc(0.95 * l);
        let q = [self.uniform(-3.0, 3.0), self.uniform(-3.0, 3.0), x, y];
        let qd = [
            self.uniform(-2.0, 2.0),
            self.uniform(-2.0, 2.0),
            self.uniform(-1.0, 1.0),
            self.uniform(-1.0, 1.0),
        ];
        let u = [self.uniform(-5.0, 5.0), self.uniform(-5.0, 5.0)];
        let vf = [
            self.uniform(-0.5, 0.5),
            self.uniform(-0.5, 0.5),
            self.uniform(-0.1, 0.1),
            self.uniform(-0.1, 0.1),
        ];
        (q, qd, u, vf)
    }
}

/// Relative error with an absolute floor of `scale` (for entries that are near zero).
pub fn rel_err(a: f64, b: f64, scale: f64) -> f64 {
    (a - b).abs() / b.abs().max(scale)
}

/// The spherical pendulum's parameters as the paper names them.
#[derive(Clone, Copy, Debug)]
pub struct Pendulum {
    pub m: f64,
    pub L: f64,
    pub g: f64,
}

impl Pendulum {
    /// Table 1.
    pub fn table1() -> Pendulum {
        Pendulum {
            m: 0.35,
            L: 0.3,
            g: 9.8,
        }
    }

    /// The bracketed "input-free" force terms of Appendix A for X and Y, with gravity
    /// (ERRATA item 1) and the disturbance added (ERRATA item 2: `... + v_f3`, not a product).
    fn brackets(&self, X: f64, Y: f64, Xd: f64, Yd: f64, vf3: f64, vf4: f64) -> (f64, f64) {
        let Pendulum { m, L, g } = *self;
        let h2 = L * L - X * X - Y * Y;
        let k = L * L * (Xd * Xd + Yd * Yd) - (Xd * Y - Yd * X).powi(2);
        let fx = -4.0 * m * X * k / (3.0 * h2 * h2) + m * g * X / h2.sqrt() + vf3;
        let fy = -4.0 * m * Y * k / (3.0 * h2 * h2) + m * g * Y / h2.sqrt() + vf4;
        (fx, fy)
    }

    /// Appendix A: (x'', y'', X'', Y'') for q = (x, y, X, Y), inputs (Fx, Fy) and generalized
    /// disturbances vf (which include friction in the plant, eq. (44)).
    pub fn appendix_a(&self, q: [f64; 4], qd: [f64; 4], f: [f64; 2], vf: [f64; 4]) -> [f64; 4] {
        let Pendulum { m, L, .. } = *self;
        let [_, _, X, Y] = q;
        let [_, _, Xd, Yd] = qd;
        let (fx_in, fy_in) = (f[0] + vf[0], f[1] + vf[1]);
        let (bx, by) = self.brackets(X, Y, Xd, Yd, vf[2], vf[3]);
        let den = m * (L * L + 3.0 * (X * X + Y * Y));
        let a = L * L - X * X + 3.0 * Y * Y;
        let b = L * L + 3.0 * X * X - Y * Y;
        let c = 12.0 * X * Y;
        [
            (4.0 * (L * L + 3.0 * Y * Y) * fx_in - c * fy_in - 3.0 * a * bx + c * by) / den,
            (-c * fx_in + 4.0 * (L * L + 3.0 * X * X) * fy_in + c * bx - 3.0 * b * by) / den,
            (-3.0 * a * fx_in + c * fy_in + 3.0 * a * bx - c * by) / den,
            (c * fx_in - 3.0 * b * fy_in - c * bx + 3.0 * b * by) / den,
        ]
    }

    /// Appendix B, corrected (ERRATA item 1: H12 and H22 include gravity): (H11, H12, H21, H22).
    #[allow(clippy::type_complexity)]
    pub fn appendix_b(
        &self,
        q: [f64; 4],
        qd: [f64; 4],
    ) -> ([[f64; 2]; 2], [f64; 2], [[f64; 2]; 2], [f64; 2]) {
        let Pendulum { m, L, .. } = *self;
        let [_, _, X, Y] = q;
        let [_, _, Xd, Yd] = qd;
        let (gx, gy) = self.brackets(X, Y, Xd, Yd, 0.0, 0.0);
        let den = m * (L * L + 3.0 * (X * X + Y * Y));
        let a = L * L - X * X + 3.0 * Y * Y;
        let b = L * L + 3.0 * X * X - Y * Y;
        let c = 12.0 * X * Y;
        let h11 = [
            [4.0 * (L * L + 3.0 * Y * Y) / den, -c / den],
            [-c / den, 4.0 * (L * L + 3.0 * X * X) / den],
        ];
        let h21 = [[-3.0 * a / den, c / den], [c / den, -3.0 * b / den]];
        let h12 = [(c * gy - 3.0 * a * gx) / den, (c * gx - 3.0 * b * gy) / den];
        let h22 = [(3.0 * a * gx - c * gy) / den, (3.0 * b * gy - c * gx) / den];
        (h11, h12, h21, h22)
    }

    /// f6 and f8 of (25): the internal dynamics' accelerations for zeta = (z5, z6, z7, z8).
    pub fn f6_f8(&self, z: [f64; 4], v: [f64; 2]) -> [f64; 2] {
        let Pendulum { L, g, .. } = *self;
        let [z5, z6, z7, z8] = z;
        let h2 = L * L - z5 * z5 - z7 * z7;
        let fterm = -4.0 * (L * L * (z6 * z6 + z8 * z8) - (z6 * z7 - z8 * z5).powi(2))
            / (3.0 * h2 * h2)
            + g / h2.sqrt();
        let l2 = 4.0 * L * L;
        [
            3.0 * (L * L - z5 * z5) / l2 * (z5 * fterm - v[0])
                - 3.0 * z5 * z7 / l2 * (z7 * fterm - v[1]),
            3.0 * (L * L - z7 * z7) / l2 * (z7 * fterm - v[1])
                - 3.0 * z5 * z7 / l2 * (z5 * fterm - v[0]),
        ]
    }
}
