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

/// How closely a plant without friction or disturbances follows the stable inversion of a
/// trajectory under the tracking law (42), from rest at the start of the pre-actuation window.
pub struct ExactRun {
    /// The largest `|q_a - y_d|` over the run, over every actuated coordinate.
    pub worst_output: f64,
    /// The largest `|q_u|` before `t = -0.05`: how far the internal states move before the
    /// outputs do.
    pub early_unactuated: f64,
}

/// Inverts `trajectory` on the model `name` with its dissipation parameters zeroed, designs the
/// LQR gain of (40)-(41) with `Q = diag(100, 20, ...)` and `R = I`, and runs the same model as the
/// plant under (42) at tight tolerances over the whole window; `fall` is the margin that ends the
/// run (positive while upright).
pub fn track_exactly(
    name: &str,
    trajectory: &runtime::trajectory::Trajectory,
    settings: &runtime::inversion::InversionSettings,
    fall: &dyn Fn(&[f64]) -> f64,
) -> ExactRun {
    use runtime::control::{Controller, Law, linearize};
    use runtime::simulate::{SimSettings, Termination, simulate};
    let frictionless = || {
        let mut m = generated::by_name(name).expect("a generated model");
        for p in m.info().dissipation {
            m.set_parameter(p, 0.0).expect("a parameter");
        }
        m
    };
    let design = frictionless();
    let info = design.info();
    let inversion = runtime::inversion::invert(design.as_ref(), trajectory, settings)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let report = inversion.report();
    assert!(report.residual < 1e-6, "{name}: {report:?}");
    let (t0, t1) = inversion.window();
    let (a, b) = linearize(design.as_ref()).unwrap_or_else(|e| panic!("{name}: {e}"));
    let weights: Vec<f64> = (0..a.nrows())
        .map(|i| if i % 2 == 0 { 100.0 } else { 20.0 })
        .collect();
    let q = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(weights));
    let r = nalgebra::DMatrix::identity(b.ncols(), b.ncols());
    let k = runtime::lqr::lqr(&a, &b, &q, &r)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .k;
    let plant = frictionless();
    let mut controller =
        Controller::new(design, k, Law::Tracking).unwrap_or_else(|e| panic!("{name}: {e}"));
    let sim = SimSettings {
        t0,
        t_end: t1,
        sample_dt: 0.01,
        integrator: runtime::integrate::Settings::with_tolerances(1e-11, 1e-13),
    };
    let no_disturbance = |_: f64, _: &[f64], _: &[f64], out: &mut [f64]| out.fill(0.0);
    let n = info.n();
    let run = simulate(
        plant.as_ref(),
        &mut controller,
        &inversion,
        &no_disturbance,
        fall,
        &vec![0.0; n],
        &vec![0.0; n],
        &sim,
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(run.termination, Termination::Completed, "{name}");
    let mut z = vec![0.0; 2 * n];
    let mut v = vec![0.0; info.k()];
    let (mut worst_output, mut early_unactuated) = (0.0_f64, 0.0_f64);
    for (i, &t) in run.t.iter().enumerate() {
        inversion
            .desired_into(t, runtime::trajectory::Side::After, &mut z, &mut v)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let q = &run.q[n * i..n * (i + 1)];
        // `z` starts with `xi`: each actuated coordinate followed by its velocity.
        for (j, &c) in info.actuated.iter().enumerate() {
            worst_output = worst_output.max((q[c] - z[2 * j]).abs());
        }
        if t < -0.05 {
            for &c in info.unactuated {
                early_unactuated = early_unactuated.max(q[c].abs());
            }
        }
    }
    ExactRun {
        worst_output,
        early_unactuated,
    }
}
