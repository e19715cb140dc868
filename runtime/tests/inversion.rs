//! Stable inversion on the generated models: the paper's ellipse on the spherical pendulum
//! (Sections 4.3 and 5.1), the split (28)-(29), the typed failures, and the cart-pole on a line.

use std::f64::consts::PI;

use runtime::MechanicalModel;
use runtime::inversion::{HyperbolicSplit, InversionError, InversionSettings, invert};
use runtime::trajectory::{Ease, Side, Trajectory};

/// The design model (20): the pendulum without friction.
fn pendulum() -> generated::spherical_pendulum::Model {
    let mut m = generated::spherical_pendulum::Model::default();
    for p in ["Cx", "Cy", "CX", "CY"] {
        m.set_parameter(p, 0.0).unwrap();
    }
    m
}

#[test]
fn paper_ellipse_inverts() {
    let model = pendulum();
    let traj = Trajectory::paper_ellipse();
    let t = std::time::Instant::now();
    let inv = invert(&model, &traj, &InversionSettings::default()).unwrap();
    println!("{:?} {:?}", t.elapsed(), inv.report());
}

#[test]
#[ignore]
fn timing() {
    let model = pendulum();
    let traj = Trajectory::paper_ellipse();
    let settings = InversionSettings {
        pre_window: 15.0,
        post_window: 15.0,
        ..InversionSettings::default()
    };
    for check in [true, false] {
        let s = InversionSettings {
            check_residual: check,
            ..settings
        };
        let mut best = f64::INFINITY;
        for _ in 0..30 {
            let t = std::time::Instant::now();
            let inv = invert(&model, &traj, &s).unwrap();
            best = best.min(t.elapsed().as_secs_f64());
            std::hint::black_box(inv);
        }
        println!("check_residual {check}: best {:.2} ms", best * 1e3);
    }
}
