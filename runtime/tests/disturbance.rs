//! The deterministic disturbances of (44)-(45) as the project specifies them.

use runtime::disturbance::{
    ChannelMap, DisturbanceError, Disturbances, HARMONICS, frequency, phase,
};

/// The formula, term by term with one `sin` per harmonic (the library rotates instead).
fn by_hand(c: usize, t: f64, seed: u64, rms: f64) -> f64 {
    let a = rms * (2.0f64 / 5.0).sqrt();
    (1..=5)
        .map(|k| {
            let w = 0.4 * k as f64 + 0.15 * c as f64;
            let x = 0.6180339887 * (5 * (c - 1) + k) as f64 + 0.7548776662 * seed as f64;
            let p = 2.0 * std::f64::consts::PI * (x - x.floor());
            a * (w * t + p).sin()
        })
        .sum()
}

#[test]
fn values_match_the_formula() {
    // Case 1 of Section 5.2: RMS 0.01 for Delta_i1, 0.02 for Delta_i2.
    let d = Disturbances::paper(0.01, 0.02, 0).unwrap();
    let rms = [0.01, 0.01, 0.01, 0.01, 0.02, 0.02];
    for t in [0.0, 1.3, 7.25, 16.0 * std::f64::consts::PI, 70.0] {
        let delta = d.delta(t);
        assert_eq!(delta.len(), 6);
        for (c, (&v, &r)) in delta.iter().zip(&rms).enumerate() {
            let want = by_hand(c + 1, t, 0, r);
            assert!(
                (v - want).abs() <= 1e-14,
                "c = {}, t = {t}: {v} vs {want}",
                c + 1
            );
        }
    }
    // Three values worked out independently (Python, the formula typed in afresh).
    assert!((d.delta(1.3)[0] - -0.005822530623450574).abs() < 1e-15);
    assert!((d.delta(0.0)[4] - -0.0037008019728117965).abs() < 1e-15);
    let d3 = Disturbances::paper(0.01, 0.02, 3).unwrap();
    assert!((d3.delta(10.0)[5] - 0.007020233633417064).abs() < 1e-15);
    // The frequencies and phases, spot-checked: w_11 = 0.55, w_65 = 2.9; p_11 = 2 pi frac(0.618..).
    assert!((frequency(1, 1) - 0.55).abs() < 1e-15);
    assert!((frequency(6, 5) - 2.9).abs() < 1e-15);
    assert!((phase(1, 1, 0) - 3.8832220771374346).abs() < 1e-12);
    assert!((phase(6, 1, 0) - 0.43280909069992274).abs() < 1e-12);
    assert!((d.amplitude(0).unwrap() - 0.01 * (0.4f64).sqrt()).abs() < 1e-17);
    assert_eq!(d.amplitude(6), None);
}

#[test]
fn sample_rms_matches_the_nominal_rms() {
    // Over T = 4000 s the cross terms between harmonics (frequency gaps >= 0.4 rad/s) average
    // to O(1 / (0.4 T)) ~ 1e-3 of the mean square; the trapezoid on dt = 0.01 s is exact to far
    // below that. Tolerance: 0.5 % on the RMS.
    let d = Disturbances::paper(0.05, 0.1, 0).unwrap();
    let dt = 0.01;
    let steps = 400_000;
    let mut sum_sq = [0.0; 6];
    let mut buf = [0.0; 6];
    for i in 0..=steps {
        let w = if i == 0 || i == steps { 0.5 } else { 1.0 };
        d.delta_into(i as f64 * dt, &mut buf).unwrap();
        for (s, v) in sum_sq.iter_mut().zip(&buf) {
            *s += w * v * v * dt;
        }
    }
    let total = steps as f64 * dt;
    for (c, s) in sum_sq.iter().enumerate() {
        let sample = (s / total).sqrt();
        let nominal = d.rms()[c];
        let rel = (sample / nominal - 1.0).abs();
        eprintln!(
            "channel {}: sample RMS {sample:.6} vs nominal {nominal} ({rel:.1e})",
            c + 1
        );
        assert!(
            rel < 5e-3,
            "channel {}: sample RMS {sample} vs {nominal}",
            c + 1
        );
    }
    // (47): RMS_Delta12,22 = sqrt(0.1^2 + 0.1^2).
    assert!((d.additive_rms() - (0.02f64).sqrt()).abs() < 1e-15);
}

#[test]
fn the_seed_changes_the_phases_only() {
    let a = Disturbances::paper(0.01, 0.02, 0).unwrap();
    let b = Disturbances::paper(0.01, 0.02, 1).unwrap();
    assert_eq!(a.seed(), 0);
    assert_eq!(b.seed(), 1);
    for c in 1..=6 {
        for k in 1..=HARMONICS {
            let dp = (phase(c, k, 1) - phase(c, k, 0)).rem_euclid(2.0 * std::f64::consts::PI);
            // Every phase moves by the same 2 pi frac(0.7548776662).
            assert!((dp - 2.0 * std::f64::consts::PI * 0.7548776662).abs() < 1e-9);
        }
    }
    let differs = (0..50).any(|i| {
        let t = i as f64 * 0.37;
        a.delta(t)
            .iter()
            .zip(b.delta(t))
            .any(|(x, y)| (x - y).abs() > 1e-4)
    });
    assert!(differs);
    // The same seed reproduces the same signal exactly.
    let a2 = Disturbances::paper(0.01, 0.02, 0).unwrap();
    assert_eq!(a.delta(12.5), a2.delta(12.5));
}

#[test]
fn generalized_forces_follow_44() {
    let d = Disturbances::paper(0.01, 0.02, 0).unwrap();
    let t = 3.7;
    let qd = [0.4, -1.2, 0.05, 0.3];
    let v = d.generalized_forces(t, &qd).unwrap();
    let dl = d.delta(t);
    let want = [
        dl[0] * qd[0] + dl[4],
        dl[1] * qd[1] + dl[5],
        dl[2] * qd[2],
        dl[3] * qd[3],
    ];
    for (a, b) in v.iter().zip(want) {
        assert!((a - b).abs() < 1e-16);
    }
    // Wrong lengths are errors.
    assert!(matches!(
        d.generalized_forces(t, &[0.0; 3]),
        Err(DisturbanceError::Dimension { argument: "qd", .. })
    ));
    let mut out = [0.0; 5];
    assert!(matches!(
        d.generalized_forces_into(t, &qd, &mut out),
        Err(DisturbanceError::Dimension {
            argument: "out",
            ..
        })
    ));
    assert!(d.delta_into(t, &mut [0.0; 2]).is_err());
}

#[test]
fn general_maps_and_validation() {
    // A cart-pole-like model: 2 coordinates, an additive force on the cart only.
    let d = Disturbances::new(
        vec![0.3],
        7,
        vec![
            ChannelMap {
                multiplicative: None,
                additive: Some(0),
            },
            ChannelMap::default(),
        ],
    )
    .unwrap();
    let v = d.generalized_forces(2.0, &[1.0, 1.0]).unwrap();
    assert!((v[0] - by_hand(1, 2.0, 7, 0.3)).abs() < 1e-14);
    assert_eq!(v[1], 0.0);
    assert_eq!(d.coordinates(), 2);
    assert_eq!(d.channels(), 1);
    // None: zero forces.
    let none = Disturbances::none(4);
    assert_eq!(
        none.generalized_forces(1.0, &[1.0; 4]).unwrap(),
        vec![0.0; 4]
    );
    assert_eq!(none.additive_rms(), 0.0);
    // Invalid RMS, unknown channel.
    assert!(matches!(
        Disturbances::paper(-0.01, 0.02, 0),
        Err(DisturbanceError::Rms { channel: 0, .. })
    ));
    assert!(matches!(
        Disturbances::paper(0.01, f64::NAN, 0),
        Err(DisturbanceError::Rms { channel: 4, .. })
    ));
    assert!(matches!(
        Disturbances::new(
            vec![0.1],
            0,
            vec![ChannelMap {
                multiplicative: Some(1),
                additive: None
            }]
        ),
        Err(DisturbanceError::UnknownChannel { channel: 1, .. })
    ));
}

#[test]
fn the_harmonic_recurrences_stay_accurate_over_long_runs() {
    // The library gets the harmonics of a channel by a rotation and three-term recurrences, and
    // the channels by rotations, all from one sin_cos: compare with one sin per term densely over
    // a run longer than the paper's.
    let d = Disturbances::paper(0.01, 0.02, 4).unwrap();
    let rms = [0.01, 0.01, 0.01, 0.01, 0.02, 0.02];
    let mut worst = 0.0f64;
    for j in 0..5000 {
        let t = j as f64 * 0.0213;
        for (c, (&v, &r)) in d.delta(t).iter().zip(&rms).enumerate() {
            worst = worst.max((v - by_hand(c + 1, t, 4, r)).abs());
        }
    }
    assert!(worst < 1e-14, "largest deviation {worst:e}");
}
