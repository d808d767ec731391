//! The exported C interface of `libfmu.so` over whole runs: FMU state save/restore and
//! serialization, directional derivatives, the end at the validity region's bound, stop time
//! and step checks, the logger and debug logging, ModelExchange derivatives, indicators and
//! nominals.

#![allow(non_snake_case)]

mod common;

use common::*;

#[test]
fn fmu_state_restores_a_trajectory_exactly_and_corrupt_blobs_are_refused() {
    type P = CartPendulum;
    let (f, beta, z) = (vr::<P>("f"), vr::<P>("beta"), vr::<P>("z"));
    let x = instantiate::<P>("state", CS);
    assert_eq!(x.set(&[beta], &[0.3]), OK);
    x.init();
    let run = |t0: f64, n: usize| -> Vec<f64> {
        let mut out = vec![];
        let mut t = t0;
        for i in 0..n {
            assert_eq!(x.set(&[f], &[(i as f64 * 0.3).sin()]), OK);
            assert_eq!(x.do_step(t, 0.02), OK);
            t += 0.02;
            out.extend(x.get(&[z, beta]));
        }
        out
    };
    run(0.0, 25);
    let t1 = (0..25).fold(0.0f64, |t, _| t + 0.02);
    let saved = x.get_state();
    let first = run(t1, 40);
    assert_eq!(x.set_state(saved), OK);
    let second = run(t1, 40);
    assert_eq!(
        first, second,
        "the trajectory after fmi2SetFMUstate differs"
    );
    // Serialized and read back, into another instance of the same model.
    let bytes = x.serialize(saved);
    let y = instantiate::<P>("state-copy", CS);
    let (s, restored) = y.deserialize(&bytes);
    assert_eq!(s, OK, "{:?}", y.log.take());
    assert_eq!(y.set_state(restored), OK);
    let mut t = t1;
    let mut third = vec![];
    for i in 0..40 {
        assert_eq!(y.set(&[f], &[(i as f64 * 0.3).sin()]), OK);
        assert_eq!(y.do_step(t, 0.02), OK);
        t += 0.02;
        third.extend(y.get(&[z, beta]));
    }
    assert_eq!(first, third, "the trajectory after deserialization differs");
    // Corrupt, truncated, foreign blobs.
    let mut corrupt = bytes.clone();
    corrupt[0] ^= 0xff;
    assert_eq!(y.deserialize(&corrupt).0, ERROR);
    assert!(y.logged(ERROR, &["fmi2DeSerializeFMUstate", "magic"]));
    assert_eq!(y.deserialize(&bytes[..bytes.len() - 3]).0, ERROR);
    assert!(y.logged(ERROR, &["truncated"]));
    assert_eq!(y.deserialize(&[]).0, ERROR);
    let other = instantiate::<MassSpringDamper>("other", CS);
    assert_eq!(other.deserialize(&bytes).0, ERROR);
    assert!(other.logged(ERROR, &["CartPendulum"]));
    assert_eq!(other.set_state(saved), ERROR);
    assert!(other.logged(ERROR, &["fmi2SetFMUstate", "CartPendulum"]));
    x.free_state(saved);
    y.free_state(restored);
}

#[test]
fn directional_derivatives_equal_central_finite_differences() {
    type P = CartPendulum;
    let states: Vec<u32> = ["z", "z_dot", "beta", "beta_dot"]
        .iter()
        .map(|n| vr::<P>(n))
        .collect();
    let derivatives: Vec<u32> = ["der(z)", "der(z_dot)", "der(beta)", "der(beta_dot)"]
        .iter()
        .map(|n| vr::<P>(n))
        .collect();
    let (f, e) = (vr::<P>("f"), vr::<P>("E"));
    let me = instantiate::<P>("jac", ME);
    me.init();
    assert_eq!(me.enter_continuous_time_mode(), OK);
    let x0 = [0.2, -0.4, 2.1, 0.7];
    let f0 = 1.3;
    assert_eq!(me.set_states(&x0), OK);
    assert_eq!(me.set(&[f], &[f0]), OK);
    assert_eq!(me.get_states(4), x0);
    let mut unknowns = derivatives.clone();
    unknowns.push(e);
    let mut knowns = states.clone();
    knowns.push(f);
    let eval = |x: &[f64], force: f64| -> Vec<f64> {
        assert_eq!(me.set_states(x), OK);
        assert_eq!(me.set(&[f], &[force]), OK);
        me.get(&unknowns)
    };
    for j in 0..knowns.len() {
        let mut seed = vec![0.0; knowns.len()];
        seed[j] = 1.0;
        assert_eq!(me.set_states(&x0), OK);
        assert_eq!(me.set(&[f], &[f0]), OK);
        let exact = me.directional(&unknowns, &knowns, &seed);
        let h = 1e-5;
        let (mut xp, mut xm, mut fp, mut fm) = (x0.to_vec(), x0.to_vec(), f0, f0);
        if j < 4 {
            xp[j] += h;
            xm[j] -= h;
        } else {
            fp += h;
            fm -= h;
        }
        let (plus, minus) = (eval(&xp, fp), eval(&xm, fm));
        for i in 0..unknowns.len() {
            let fd = (plus[i] - minus[i]) / (2.0 * h);
            let tol = 1e-6 * fd.abs().max(1.0);
            assert!(
                (exact[i] - fd).abs() <= tol,
                "d unknown {i} / d known {j}: {} vs {fd}",
                exact[i]
            );
        }
    }
    // A combined direction is the same linear combination of the columns.
    assert_eq!(me.set_states(&x0), OK);
    assert_eq!(me.set(&[f], &[f0]), OK);
    let combo = me.directional(&unknowns, &knowns, &[1.0, 0.0, -2.0, 0.0, 0.5]);
    let c0 = me.directional(&unknowns, &knowns, &[1.0, 0.0, 0.0, 0.0, 0.0]);
    let c2 = me.directional(&unknowns, &knowns, &[0.0, 0.0, 1.0, 0.0, 0.0]);
    let c4 = me.directional(&unknowns, &knowns, &[0.0, 0.0, 0.0, 0.0, 1.0]);
    for i in 0..unknowns.len() {
        let lin = c0[i] - 2.0 * c2[i] + 0.5 * c4[i];
        assert!((combo[i] - lin).abs() <= 1e-12 * lin.abs().max(1.0));
    }
}

#[test]
fn leaving_the_validity_region_ends_the_step_at_the_crossing() {
    type Msd = MassSpringDamper;
    let (f, z, beta, m, k, alpha, z_max) = (
        vr::<Msd>("f"),
        vr::<Msd>("z"),
        vr::<Msd>("beta"),
        vr::<Msd>("M"),
        vr::<Msd>("k"),
        vr::<Msd>("alpha"),
        vr::<Msd>("z_max"),
    );
    let cs = instantiate::<Msd>("leave", CS);
    let force = 15.0; // F/k = 1.5 m > z_max = 1 m
    assert_eq!(cs.set(&[f, beta], &[force, 0.0]), OK);
    cs.init();
    let p = cs.get(&[m, k, alpha, z_max]);
    // The crossing time of the closed form, by bisection.
    let (mut lo, mut hi) = (0.0, 1.0);
    assert!(msd_step_response(hi, p[0], p[1], p[2], force) > p[3]);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if msd_step_response(mid, p[0], p[1], p[2], force) > p[3] {
            hi = mid
        } else {
            lo = mid
        }
    }
    let mut t = 0.0;
    let mut status = OK;
    for _ in 0..100 {
        status = cs.do_step(t, 0.1);
        if status != OK {
            break;
        }
        t += 0.1;
    }
    assert_eq!(status, DISCARD, "{:?}", cs.log.take());
    let (s, t_last) = cs.real_status(LAST_SUCCESSFUL_TIME);
    assert_eq!(s, OK);
    assert!(
        (t_last - hi).abs() < 1e-7,
        "stopped at {t_last}, closed-form crossing at {hi}"
    );
    assert_eq!(cs.boolean_status(TERMINATED), (OK, 1));
    let z_now = cs.get(&[z])[0];
    assert!((z_now - p[3]).abs() < 1e-7, "z = {z_now} at the stop");
    assert!(
        cs.logged(DISCARD, &["validity", "z_max"]),
        "{:?}",
        cs.log.take()
    );
    // After the discard, stepping on is refused; terminating is allowed.
    assert_eq!(cs.do_step(t_last, 0.1), ERROR);
    assert_eq!(cs.terminate(), OK);

    // ModelExchange: fmi2NewDiscreteStates asks to terminate once the region is left.
    let me = instantiate::<Msd>("leave-me", ME);
    me.init();
    assert_eq!(me.new_discrete_states().1.terminateSimulation, 0);
    assert_eq!(me.enter_continuous_time_mode(), OK);
    assert_eq!(me.set_states(&[1.2, 0.0]), OK);
    let mut enter = 0;
    let mut term = 0;
    let s = fmi!(fmi2CompletedIntegratorStep(me.c, 1, &mut enter, &mut term)
        as fn(Component, c_int, *mut c_int, *mut c_int) -> c_int);
    assert_eq!((s, enter), (OK, 1));
    assert_eq!(fmi!(fmi2EnterEventMode(me.c) as fn(Component) -> c_int), OK);
    let (s, info) = me.new_discrete_states();
    assert_eq!((s, info.terminateSimulation), (OK, 1));
    assert!(
        me.logged(WARNING, &["fmi2NewDiscreteStates", "z = 1.2"]),
        "{:?}",
        me.log.take()
    );
}

#[test]
fn stop_time_and_step_size_are_checked() {
    type Msd = MassSpringDamper;
    let cs = instantiate::<Msd>("stop", CS);
    assert_eq!(cs.setup(1e-6, 0.0, Some(1.0)), OK);
    assert_eq!(cs.enter_init(), OK);
    assert_eq!(cs.exit_init(), OK);
    assert_eq!(cs.do_step(0.0, -0.1), ERROR);
    assert_eq!(cs.do_step(0.0, 0.0), ERROR);
    assert_eq!(cs.do_step(0.0, 0.6), OK);
    assert_eq!(cs.do_step(0.6, 0.5), ERROR);
    assert!(cs.logged(ERROR, &["stop time"]));
    assert_eq!(cs.do_step(0.6, 0.4), OK);
    assert_eq!(cs.real_status(LAST_SUCCESSFUL_TIME), (OK, 0.6 + 0.4));
    let bad = instantiate::<Msd>("bad-setup", CS);
    assert_eq!(bad.setup(-1.0, 0.0, None), ERROR);
    assert_eq!(bad.setup(1e-6, 2.0, Some(1.0)), ERROR);
}

#[test]
fn the_logger_receives_messages_and_debug_logging_is_honoured() {
    type Msd = MassSpringDamper;
    // A '%' in the instance name and in messages is passed through literally.
    let x = instantiate::<Msd>("100%s%n", CS);
    assert_eq!(x.do_step(0.0, 0.1), ERROR);
    let messages = x.log.take();
    assert!(!messages.is_empty());
    assert!(
        messages
            .iter()
            .all(|m| m.instance == "100%s%n" && m.text.starts_with("[100%s%n]"))
    );
    assert!(messages.iter().any(|m| m.category == "logStatusError"));
    // With debug logging off, informational messages stop; errors still arrive.
    let off = fmi!(fmi2SetDebugLogging(x.c, 0, 0, null())
        as fn(Component, c_int, usize, *const *const c_char) -> c_int);
    assert_eq!(off, OK);
    x.init();
    assert_eq!(x.log.take().iter().filter(|m| m.status == OK).count(), 0);
    assert_eq!(x.do_step(5.0, 0.1), ERROR);
    assert!(x.logged(ERROR, &["fmi2DoStep"]));
    // Unknown category names are refused.
    let cats = [c"logNonsense".as_ptr()];
    let s = fmi!(fmi2SetDebugLogging(x.c, 1, 1, cats.as_ptr())
        as fn(Component, c_int, usize, *const *const c_char) -> c_int);
    assert_eq!(s, ERROR);
    assert!(x.logged(ERROR, &["logNonsense"]));
    let cats = [c"logEvents".as_ptr(), c"logStatusWarning".as_ptr()];
    let s = fmi!(fmi2SetDebugLogging(x.c, 1, 2, cats.as_ptr())
        as fn(Component, c_int, usize, *const *const c_char) -> c_int);
    assert_eq!(s, OK);
    let _ = FATAL;
}

#[test]
fn a_validity_warning_is_logged_once_per_excursion() {
    type G = RateGyroscope;
    let (omega, theta) = (vr::<G>("omega"), vr::<G>("theta"));
    let cs = instantiate::<G>("gyro-warn", CS);
    cs.init();
    let mut t = 0.0;
    let mut max_theta: f64 = 0.0;
    let mut stepping = |rate: f64, n: usize, t: &mut f64| {
        assert_eq!(cs.set(&[omega], &[rate]), OK);
        for _ in 0..n {
            assert_eq!(cs.do_step(*t, 0.01), OK);
            *t += 0.01;
            max_theta = max_theta.max(cs.get(&[theta])[0].abs());
        }
    };
    let warnings = |log: &Log| {
        log.take()
            .iter()
            .filter(|m| m.status == WARNING && m.text.contains("small-angle"))
            .count()
    };
    // theta_ss = I_R Omega omega / k = 0.1 omega (Eq. 2.17): omega = 3 rad/s leaves |theta| <= 0.1.
    stepping(3.0, 300, &mut t);
    assert_eq!(warnings(&cs.log), 1, "one warning for one excursion");
    stepping(0.0, 300, &mut t); // back inside
    stepping(3.0, 300, &mut t); // out again
    assert_eq!(warnings(&cs.log), 1, "a second excursion warns again, once");
    assert!(max_theta > 0.1);
}

#[test]
fn model_exchange_derivatives_indicators_and_nominals() {
    type Msd = MassSpringDamper;
    let me = instantiate::<Msd>("me-values", ME);
    let (f, a) = (vr::<Msd>("f"), vr::<Msd>("a"));
    assert_eq!(me.set(&[f], &[2.0]), OK);
    me.init();
    let mut nominals = [0.0; 2];
    let s = fmi!(
        fmi2GetNominalsOfContinuousStates(me.c, nominals.as_mut_ptr(), 2)
            as fn(Component, *mut f64, usize) -> c_int
    );
    assert_eq!((s, nominals), (OK, [1.0, 1.0]));
    assert_eq!(me.enter_continuous_time_mode(), OK);
    assert_eq!(me.set_time(0.5), OK);
    let (z, v) = (0.3, -0.7);
    assert_eq!(me.set_states(&[z, v]), OK);
    // Eq. 2.6 with the defaults M = 1, k = 10, alpha = 0.5, beta = 0.1.
    let expected = (2.0 - 10.0 * z - 0.5 * v - 0.1 * v * v * v) / 1.0;
    let (s, dx) = me.derivatives(2);
    assert_eq!(s, OK);
    assert_eq!(dx[0], v);
    assert!((dx[1] - expected).abs() < 1e-14, "{} vs {expected}", dx[1]);
    // Outputs are recomputed after a set: the acceleration follows the new input at once.
    assert_eq!(me.set(&[f], &[-1.0]), OK);
    assert!((me.get(&[a])[0] - (expected - 3.0)).abs() < 1e-14);
    // Event indicators z - z_min and z_max - z.
    let mut zi = [0.0; 2];
    let get_z = |zi: &mut [f64; 2]| {
        fmi!(fmi2GetEventIndicators(me.c, zi.as_mut_ptr(), 2)
            as fn(Component, *mut f64, usize) -> c_int)
    };
    assert_eq!(get_z(&mut zi), OK);
    assert_eq!(zi, [z + 1.0, 1.0 - z]);
    assert_eq!(me.set_states(&[1.25, 0.0]), OK);
    assert_eq!(get_z(&mut zi), OK);
    assert!(zi[1] < 0.0);
    // Wrong array lengths are refused.
    let mut short = [0.0; 1];
    let s = fmi!(fmi2GetEventIndicators(me.c, short.as_mut_ptr(), 1)
        as fn(Component, *mut f64, usize) -> c_int);
    assert_eq!(s, ERROR);
    assert!(me.logged(ERROR, &["fmi2GetEventIndicators", "ni = 1"]));
}
