//! Temporary micro-benchmark (replaced by the real one).
use runtime::MechanicalModel;
use std::time::Instant;
fn main() {
    let mut m = generated::spherical_pendulum::Model::default();
    for p in ["Cx", "Cy", "CX", "CY"] {
        m.set_parameter(p, 0.0).unwrap();
    }
    let dm: &dyn MechanicalModel = &m;
    let n = 80_000;
    let zeta: Vec<f64> = (0..4 * n)
        .map(|i| 1e-3 * ((i as f64) * 0.37).sin())
        .collect();
    let xi = vec![0.0; 4];
    let v: Vec<f64> = (0..2 * n).map(|i| ((i as f64) * 0.11).sin()).collect();
    let vf = [0.0; 4];
    let mut out = vec![0.0; 4 * n];
    for _ in 0..3 {
        let t = Instant::now();
        for j in 0..n {
            dm.internal_dynamics(
                &zeta[4 * j..4 * j + 4],
                &xi,
                &v[2 * j..2 * j + 2],
                &vf,
                &mut out[4 * j..4 * j + 4],
            )
            .unwrap();
        }
        println!("dyn: {:?} per eval", t.elapsed() / n as u32);
        let t = Instant::now();
        let mut c = 0;
        for j in 0..n {
            let mut q = [0.0; 4];
            q[2] = zeta[4 * j];
            q[3] = zeta[4 * j + 2];
            c += dm.in_domain(&q) as usize;
        }
        println!("in_domain: {:?} per eval {c}", t.elapsed() / n as u32);
        let t = Instant::now();
        let mut s = 0.0;
        for j in 0..n {
            let (a, b) = (j as f64 * 0.001).sin_cos();
            s += a + b;
        }
        println!("sincos: {:?} per eval {s}", t.elapsed() / n as u32);
    }
}
