//! Physics invariants of the simulated walker (`rollator::sim::walker`): closed-form decay,
//! Coulomb friction that stops but never reverses, steady states and the corrected eq. 5.9,
//! no sideways skid, energy, mirror symmetry, determinism, and the thesis's slip test (Figs. 6.1/6.2).

use rollator::config::{
    BrakeCalibration, DeadReckoningConfig, EncoderCalibration, LoadedConfig, OdometryCalibration,
    WalkerCalibration,
};
use rollator::localize::{DeadReckoning, Localizer, Odometer};
use rollator::sensors::{BrakeCommand, EncoderReading};
use rollator::sim::{AppliedHandleForces, DynamicsParams, EncoderSim, FloorCondition, WalkerSim};

const DT: f64 = 1e-3;

fn calibration() -> (WalkerCalibration, BrakeCalibration, EncoderCalibration) {
    let c = LoadedConfig::builtin().calibration;
    (c.walker, c.brakes, c.encoders)
}

fn sim(floor: FloorCondition) -> WalkerSim {
    let (w, b, _) = calibration();
    WalkerSim::new(&w, &b, floor).unwrap()
}

fn brake(left: f64, right: f64) -> BrakeCommand {
    BrakeCommand {
        t: 0.0,
        left,
        right,
    }
}

/// Without Coulomb friction (no rolling resistance, no brake drag).
fn viscous_only() -> WalkerSim {
    let (w, mut b, _) = calibration();
    b.curve_torque_n_m = vec![0.0, 3.876];
    let mut p = DynamicsParams::from_calibration(&w);
    p.rolling_friction_n = 0.0;
    WalkerSim::with_params(p, &b, FloorCondition::clean()).unwrap()
}

fn run(s: &mut WalkerSim, seconds: f64, h: AppliedHandleForces, b: BrakeCommand) {
    let n = (seconds / DT).round() as usize;
    for _ in 0..n {
        s.step(DT, h, &b).unwrap();
    }
}

#[test]
fn without_coulomb_friction_speed_and_spin_decay_exponentially() {
    let mut s = viscous_only();
    let p = s.params().clone();
    let (v0, w0) = (1.3, 0.9);
    s.set_velocity(v0, w0);
    let tau_v = p.mass_kg / p.linear_damping_n_s_per_m;
    let tau_w = p.inertia_kg_m2 / p.angular_damping_n_m_s_per_rad;
    let mut t = 0.0;
    for checkpoint in [0.5, 1.0, 2.0, 5.0, 10.0] {
        run(
            &mut s,
            checkpoint - t,
            AppliedHandleForces::default(),
            brake(0.0, 0.0),
        );
        t = checkpoint;
        let st = s.state();
        let (v, w) = (v0 * (-t / tau_v).exp(), w0 * (-t / tau_w).exp());
        assert!(
            (st.v_m_per_s - v).abs() < 1e-9 * v0,
            "t={t}: {} vs {v}",
            st.v_m_per_s
        );
        assert!(
            (st.omega_rad_per_s - w).abs() < 1e-9 * w0,
            "t={t}: {} vs {w}",
            st.omega_rad_per_s
        );
    }
}

#[test]
fn with_friction_the_walker_coasts_to_a_stop_and_never_reverses() {
    // Straight, turning, and spinning so fast that the inner wheel runs backwards (|R| < r_b).
    for (v0, w0) in [
        (1.0, 0.0),
        (1.2, 0.6),
        (0.3, 3.0),
        (-0.8, -1.0),
        (0.0, -2.0),
    ] {
        let mut s = sim(FloorCondition::dusty());
        s.set_velocity(v0, w0);
        let mut stopped_at = None;
        for k in 0..30_000 {
            s.step(DT, AppliedHandleForces::default(), &brake(0.0, 0.0))
                .unwrap();
            let st = s.state();
            assert!(
                st.v_m_per_s * v0 >= 0.0,
                "{v0},{w0}: v reversed at step {k}"
            );
            assert!(
                st.omega_rad_per_s * w0 >= 0.0,
                "{v0},{w0}: omega reversed at step {k}"
            );
            if st.v_m_per_s == 0.0 && st.omega_rad_per_s == 0.0 && stopped_at.is_none() {
                stopped_at = Some(k);
            }
            if stopped_at.is_some() {
                assert_eq!((st.v_m_per_s, st.omega_rad_per_s), (0.0, 0.0));
            }
        }
        let k = stopped_at.expect("the walker should stop within 30 s");
        assert!(k > 10, "{v0},{w0}: stopped suspiciously early");
        // At rest it stays exactly at rest, brakes or not.
        let pose = s.state().pose();
        for duty in [0.0, 0.5, 1.0] {
            run(
                &mut s,
                1.0,
                AppliedHandleForces::default(),
                brake(duty, 1.0 - duty),
            );
            assert_eq!((s.state().v_m_per_s, s.state().omega_rad_per_s), (0.0, 0.0));
            assert_eq!(s.state().pose(), pose);
        }
    }
}

#[test]
fn a_straight_push_coasts_down_linearly_with_rolling_friction() {
    // Coulomb friction dominates the shipped walker (the thesis's Fig. 6.3 looked linear): the
    // deceleration stays within a factor of two of (friction + drag) / m all the way down.
    let mut s = sim(FloorCondition::clean());
    s.set_velocity(1.0, 0.0);
    let p = s.params().clone();
    let drag = 2.0 * 0.068 / p.wheel_radius_m;
    let coulomb = (p.rolling_friction_n + drag) / p.mass_kg;
    let mut last = 1.0;
    let mut steps = 0usize;
    while s.state().v_m_per_s > 0.0 {
        steps += 1;
        s.step(DT, AppliedHandleForces::default(), &brake(0.0, 0.0))
            .unwrap();
        let v = s.state().v_m_per_s;
        let decel = (last - v) / DT;
        if v > 0.0 {
            let expected = coulomb + p.linear_damping_n_s_per_m * v / p.mass_kg;
            assert!(
                (decel - expected).abs() < 1e-3 * expected,
                "{decel} vs {expected}"
            );
        }
        last = v;
    }
    // Closed form: m v' = -c - D v gives v(t) = (v0 + c/D) e^(-D t/m) - c/D, zero at
    // t_stop = (m/D) ln(1 + D v0 / c).
    let c = p.rolling_friction_n + drag;
    let d = p.linear_damping_n_s_per_m;
    let t_stop = p.mass_kg / d * (1.0 + d * 1.0 / c).ln();
    assert!(
        (steps as f64 * DT - t_stop).abs() <= 2.0 * DT,
        "{steps} vs {t_stop}"
    );
}

#[test]
fn steady_speed_under_a_constant_push_is_push_minus_friction_over_d() {
    let mut s = sim(FloorCondition::clean());
    let p = s.params().clone();
    let push = 6.0;
    let h = AppliedHandleForces::both(push);
    run(&mut s, 120.0, h, brake(0.0, 0.0));
    let drag = 2.0 * 0.068 / p.wheel_radius_m;
    let expected = (2.0 * push - p.rolling_friction_n - drag) / p.linear_damping_n_s_per_m;
    let v = s.state().v_m_per_s;
    assert!((v - expected).abs() < 1e-5 * expected, "{v} vs {expected}");
    assert!(s.state().omega_rad_per_s.abs() < 1e-12);
    let ss = s.steady_state(h, &brake(0.0, 0.0)).unwrap();
    assert!((ss.v_m_per_s - expected).abs() < 1e-12);
    // Pulling back: the same speed backwards.
    let mut s = sim(FloorCondition::clean());
    run(
        &mut s,
        120.0,
        AppliedHandleForces::both(-push),
        brake(0.0, 0.0),
    );
    assert!((s.state().v_m_per_s + expected).abs() < 1e-5 * expected);
}

#[test]
fn the_steady_turning_radius_matches_the_corrected_eq_5_9() {
    for (fl, fr, dl, dr) in [
        (12.0, 12.0, 0.0, 0.2),
        (12.0, 12.0, 0.3, 0.0),
        (10.0, 14.0, 0.0, 0.4),
        (13.0, 11.0, 0.1, 0.1),
    ] {
        let mut s = sim(FloorCondition::clean());
        let p = s.params().clone();
        let (_, b, _) = calibration();
        let h = AppliedHandleForces::new(fl, fr);
        run(&mut s, 120.0, h, brake(dl, dr));
        let st = s.state();
        // Eq. 5.9 corrected: R = D_phi (S - B_L - B_R - F_roll) / (D r_b (alpha (F_hR - F_hL) - (B_R - B_L))).
        let (bl, br) = (
            b.torque_for_duty(dl) / p.wheel_radius_m,
            b.torque_for_duty(dr) / p.wheel_radius_m,
        );
        let (d, dphi, r, a) = (
            p.linear_damping_n_s_per_m,
            p.angular_damping_n_m_s_per_rad,
            p.brake_lever_m,
            p.alpha,
        );
        let radius = dphi * (fl + fr - bl - br - p.rolling_friction_n)
            / (d * r * (a * (fr - fl) - (br - bl)));
        let simulated = st.v_m_per_s / st.omega_rad_per_s;
        assert!(
            (simulated - radius).abs() < 1e-5 * radius.abs(),
            "{fl} {fr} {dl} {dr}: R {simulated} vs {radius}"
        );
        let ss = s.steady_state(h, &brake(dl, dr)).unwrap();
        assert!((ss.radius_m - radius).abs() < 1e-9 * radius.abs());
        // The braked (or less pushed) side is the inside of the turn.
        assert_eq!(radius < 0.0, br - bl > a * (fr - fl), "{fl} {fr} {dl} {dr}");
    }
}

#[test]
fn the_rear_axle_never_moves_sideways() {
    let mut s = sim(FloorCondition::dusty());
    s.set_velocity(0.5, 0.0);
    for k in 0..20_000 {
        let t = k as f64 * DT;
        let h = AppliedHandleForces::new(8.0 + 6.0 * (0.7 * t).sin(), 8.0 + 6.0 * (1.1 * t).cos());
        let b = brake(0.5 + 0.5 * (0.3 * t).sin(), 0.5 + 0.5 * (0.5 * t).cos());
        let before = *s.state();
        s.step(DT, h, &b).unwrap();
        let after = s.state();
        let (dx, dy) = (after.x_m - before.x_m, after.y_m - before.y_m);
        let mid = 0.5 * (before.heading_rad + after.heading_rad);
        let lateral = -dx * mid.sin() + dy * mid.cos();
        assert!(
            lateral.abs() < 1e-15 + 1e-12 * dx.hypot(dy),
            "{k}: {lateral}"
        );
    }
}

#[test]
fn kinetic_energy_never_grows_without_handle_forces_whatever_the_brakes() {
    for (v0, w0) in [(1.2, 0.0), (1.0, 1.5), (0.4, -4.0), (-0.7, 2.5)] {
        let mut s = sim(FloorCondition::dusty());
        s.set_velocity(v0, w0);
        let mut ke = s.kinetic_energy();
        for k in 0..8_000 {
            let t = k as f64 * DT;
            let b = brake(
                (0.5 + 0.6 * (3.0 * t).sin()).clamp(0.0, 1.0),
                (0.5 + 0.6 * (2.3 * t + 1.0).cos()).clamp(0.0, 1.0),
            );
            s.step(DT, AppliedHandleForces::default(), &b).unwrap();
            let now = s.kinetic_energy();
            assert!(now <= ke, "{v0},{w0} step {k}: {now} > {ke}");
            ke = now;
        }
        assert_eq!(ke, 0.0);
    }
}

#[test]
fn brakes_never_accelerate_the_walker() {
    // At rest, with no push, full brakes do not move it.
    let mut s = sim(FloorCondition::clean());
    run(&mut s, 2.0, AppliedHandleForces::default(), brake(1.0, 1.0));
    assert_eq!(s.state().v_m_per_s, 0.0);
    assert_eq!(s.state().pose(), rollator::geometry::Pose2::IDENTITY);
    // Under the same push, the braked walker is never faster than the free one.
    for floor in [FloorCondition::clean(), FloorCondition::dusty()] {
        let (mut free, mut braked) = (sim(floor), sim(floor));
        for k in 0..10_000 {
            let push = AppliedHandleForces::both(if k < 5000 { 15.0 } else { 0.0 });
            free.step(DT, push, &brake(0.0, 0.0)).unwrap();
            braked.step(DT, push, &brake(0.8, 0.8)).unwrap();
            assert!(braked.state().v_m_per_s <= free.state().v_m_per_s);
            assert!(braked.state().v_m_per_s >= 0.0);
        }
    }
    // A brake alone never starts a walker pushed too weakly to overcome it.
    let mut s = sim(FloorCondition::clean());
    run(&mut s, 2.0, AppliedHandleForces::both(1.0), brake(0.3, 0.0));
    assert_eq!(s.state().v_m_per_s, 0.0);
}

#[test]
fn braking_the_right_wheel_turns_right_and_the_model_is_mirror_symmetric() {
    let mut right = sim(FloorCondition::dusty());
    run(
        &mut right,
        3.0,
        AppliedHandleForces::both(12.0),
        brake(0.0, 0.5),
    );
    assert!(right.state().heading_rad < -0.1 && right.state().y_m < 0.0);
    let mut left = sim(FloorCondition::dusty());
    run(
        &mut left,
        3.0,
        AppliedHandleForces::both(12.0),
        brake(0.5, 0.0),
    );
    assert!(left.state().heading_rad > 0.1 && left.state().y_m > 0.0);

    // Mirrored inputs give the mirrored path, bit for bit, through skids, stops and reversals.
    let (mut a, mut b) = (sim(FloorCondition::dusty()), sim(FloorCondition::dusty()));
    for k in 0..15_000 {
        let t = k as f64 * DT;
        let h = AppliedHandleForces::new(20.0 * (0.9 * t).sin(), 14.0 * (0.4 * t).cos() - 3.0);
        let c = brake(
            (0.8 * (0.6 * t).sin()).max(0.0),
            if (k / 2000) % 2 == 0 { 1.0 } else { 0.0 },
        );
        let m = BrakeCommand {
            t: c.t,
            left: c.right,
            right: c.left,
        };
        a.step(DT, h, &c).unwrap();
        b.step(DT, h.mirrored(), &m).unwrap();
        let (sa, sb) = (a.state(), b.state());
        assert_eq!(sa.x_m.to_bits(), sb.x_m.to_bits(), "step {k}");
        assert_eq!(sa.y_m.to_bits(), (-sb.y_m).to_bits(), "step {k}");
        assert_eq!(
            sa.heading_rad.to_bits(),
            (-sb.heading_rad).to_bits(),
            "step {k}"
        );
        assert_eq!(sa.v_m_per_s.to_bits(), sb.v_m_per_s.to_bits(), "step {k}");
        assert_eq!(
            sa.left.angle_rad.to_bits(),
            sb.right.angle_rad.to_bits(),
            "step {k}"
        );
        assert_eq!(
            sa.right.angle_rad.to_bits(),
            sb.left.angle_rad.to_bits(),
            "step {k}"
        );
    }
}

#[test]
fn same_inputs_same_result_bit_for_bit() {
    let go = || {
        let mut s = sim(FloorCondition::dusty());
        let mut reports = Vec::new();
        for k in 0..5_000 {
            let t = k as f64 * DT;
            let h = AppliedHandleForces::new(30.0 * (1.3 * t).sin(), 25.0 * (0.7 * t).cos());
            reports.push(
                s.step(DT, h, &brake((t * 0.5).fract(), 1.0 - (t * 0.3).fract()))
                    .unwrap(),
            );
        }
        (*s.state(), reports)
    };
    let (a, b) = (go(), go());
    assert_eq!(a, b);
    // A long step is the same as its 1 ms sub-steps.
    let (mut one, mut many) = (sim(FloorCondition::clean()), sim(FloorCondition::clean()));
    let r = one
        .step(0.05, AppliedHandleForces::both(9.0), &brake(0.2, 0.0))
        .unwrap();
    assert_eq!(r.substeps, 50);
    for _ in 0..50 {
        many.step(DT, AppliedHandleForces::both(9.0), &brake(0.2, 0.0))
            .unwrap();
    }
    assert!((one.state().x_m - many.state().x_m).abs() < 1e-15);
}

#[test]
fn hard_braking_on_a_dusty_floor_skids_and_a_clean_floor_holds() {
    let mut s = sim(FloorCondition::dusty());
    s.set_velocity(1.0, 0.0);
    let mut skidded = false;
    for _ in 0..300 {
        let r = s
            .step(DT, AppliedHandleForces::default(), &brake(1.0, 1.0))
            .unwrap();
        skidded |= r.left.skidding && r.right.skidding;
        if r.left.skidding {
            assert_eq!(r.left.rim_speed_m_per_s, 0.0);
            let mu_k = FloorCondition::dusty().mu_kinetic;
            let limit = mu_k * r.left.normal_load_n + 0.5 * s.params().rolling_friction_n;
            assert!((r.left.contact_force_n + limit).abs() < 1e-9);
        }
    }
    assert!(skidded);
    let mut s = sim(FloorCondition::clean());
    s.set_velocity(1.0, 0.0);
    for _ in 0..300 {
        let r = s
            .step(DT, AppliedHandleForces::default(), &brake(1.0, 1.0))
            .unwrap();
        assert!(!r.left.skidding && !r.right.skidding);
    }
}

#[test]
fn the_brake_torque_reaches_63_percent_of_a_step_in_one_time_constant() {
    let (_, b, _) = calibration();
    let mut s = sim(FloorCondition::clean());
    let steps = (b.response_time_s / DT).round() as usize;
    for _ in 0..steps {
        s.step(DT, AppliedHandleForces::default(), &brake(1.0, 0.0))
            .unwrap();
    }
    let (lo, hi) = (b.torque_for_duty(0.0), b.torque_for_duty(1.0));
    let frac = (s.state().left.brake_torque_n_m - lo) / (hi - lo);
    assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{frac}");
    assert_eq!(s.state().right.brake_torque_n_m, lo);
}

#[test]
fn encoders_sample_at_their_rate_and_count_wheel_rotation() {
    let (_, _, e) = calibration();
    let mut s = sim(FloorCondition::clean());
    let mut enc = EncoderSim::new(&e).unwrap();
    let mut out = Vec::new();
    enc.update(0.0, 0.0, 0.0, &mut out).unwrap();
    for _ in 0..2000 {
        s.step(DT, AppliedHandleForces::both(10.0), &brake(0.0, 0.0))
            .unwrap();
        let st = s.state();
        enc.update(st.t, st.left.angle_rad, st.right.angle_rad, &mut out)
            .unwrap();
    }
    assert_eq!(out.len(), 201);
    let last = out.last().unwrap();
    assert!((last.t - 2.0).abs() < 1e-12);
    let st = s.state();
    let expected = (st.left.angle_rad / std::f64::consts::TAU * 256.0).floor() as i64;
    assert_eq!(last.left, expected);
    assert_eq!(last.right, expected);
}

/// The thesis's slip test: forced along a straight line at walking speed with a brake at `duty`;
/// returns the dead-reckoned heading (rad) after 5 m (the truth stays 0).
fn slip_test(floor: FloorCondition, left: f64, right: f64) -> f64 {
    let (w, b, e) = calibration();
    let mut s = WalkerSim::new(&w, &b, floor).unwrap();
    s.set_guide_rail(true);
    let speed = 1.0;
    s.set_velocity(speed, 0.0);
    let p = s.params().clone();
    let brake_force = |d: f64| b.torque_for_duty(d) / p.wheel_radius_m;
    // The push that holds the walking speed against damping, rolling resistance and brakes.
    let push = p.linear_damping_n_s_per_m * speed
        + p.rolling_friction_n
        + brake_force(left)
        + brake_force(right);
    let h = AppliedHandleForces::both(0.5 * push);
    let mut enc = EncoderSim::new(&e).unwrap();
    let mut odometer = Odometer::new(OdometryCalibration::from_walker(&w, &e));
    let mut dr = DeadReckoning::new(w.wheels.rear_track_m, DeadReckoningConfig::default());
    let mut readings: Vec<EncoderReading> = Vec::new();
    enc.update(0.0, 0.0, 0.0, &mut readings).unwrap();
    while s.state().x_m < 5.0 {
        s.step(DT, h, &brake(left, right)).unwrap();
        let st = s.state();
        assert_eq!(st.heading_rad, 0.0);
        assert_eq!(st.y_m, 0.0);
        enc.update(st.t, st.left.angle_rad, st.right.angle_rad, &mut readings)
            .unwrap();
    }
    assert!((s.state().v_m_per_s - speed).abs() < 0.05);
    for r in &readings {
        if let Some(d) = odometer.update(r).unwrap() {
            dr.predict(&d);
        }
    }
    dr.estimate().pose.heading
}

#[test]
fn slip_test_dead_reckoning_bends_toward_the_braked_wheel_far_more_on_dust() {
    let deg = |r: f64| r.to_degrees();
    let dusty_left = slip_test(FloorCondition::dusty(), 0.6, 0.0);
    let dusty_right = slip_test(FloorCondition::dusty(), 0.0, 0.6);
    let clean_left = slip_test(FloorCondition::clean(), 0.6, 0.0);
    let clean_right = slip_test(FloorCondition::clean(), 0.0, 0.6);
    let none = slip_test(FloorCondition::dusty(), 0.0, 0.0);
    let both = slip_test(FloorCondition::dusty(), 0.6, 0.6);
    println!(
        "slip test heading error over 5 m: dusty L {:.2} R {:.2}, clean L {:.2} R {:.2}, none {:.3}, both {:.3} deg",
        deg(dusty_left),
        deg(dusty_right),
        deg(clean_left),
        deg(clean_right),
        deg(none),
        deg(both)
    );
    // Left brake: the left encoder under-reports, the recorded path bends left (positive).
    assert!(deg(dusty_left) > 15.0, "{}", deg(dusty_left));
    assert!(deg(dusty_right) < -15.0, "{}", deg(dusty_right));
    assert!(clean_left > 0.0 && clean_right < 0.0);
    assert!(dusty_left > 3.0 * clean_left && dusty_right < 3.0 * clean_right);
    // The model's prediction: (s_braked - s_free) * 5 m / track, s = B / (k N).
    let (w, b, _) = calibration();
    let p = DynamicsParams::from_calibration(&w);
    let n = p.wheel_normal_load_n();
    let slip = |f: FloorCondition, d: f64| {
        b.torque_for_duty(d) / p.wheel_radius_m / (f.creep_stiffness * n)
    };
    let expected = |f: FloorCondition| (slip(f, 0.6) - slip(f, 0.0)) * 5.0 / w.wheels.rear_track_m;
    let count = std::f64::consts::PI * 0.204 / 256.0 / 0.64;
    assert!((dusty_left - expected(FloorCondition::dusty())).abs() < 0.03 + 3.0 * count);
    assert!((clean_left - expected(FloorCondition::clean())).abs() < 0.03 + 3.0 * count);
    // No brake, or both: straight to quantisation.
    assert!(none.abs() <= 2.0 * count, "{}", deg(none));
    assert!(both.abs() <= 2.0 * count, "{}", deg(both));
}
