//! The importer against our packaged FMUs (target/fmus, made by `cargo run -p fmu --bin
//! package-fmus`): every registered model opens and initialises, and the physics comes through.

mod common;

use common::*;

// ---- our packaged FMUs ------------------------------------------------------------------------

#[test]
fn our_fmus_open_and_initialise_with_both_interfaces() {
    for model in our_models() {
        let model = model.as_str();
        let fmu = Fmu::open(&our_fmu(model)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(fmu.model_description().fmi_version, "2.0");
        assert_eq!(
            fmu.interfaces(),
            vec![Interface::ModelExchange, Interface::CoSimulation],
            "{model}"
        );
        for interface in [Interface::ModelExchange, Interface::CoSimulation] {
            let mut instance = fmu
                .instantiate(model, interface, false)
                .unwrap_or_else(|e| panic!("{model} {interface}: {e}"));
            instance.setup_experiment(None, 0.0, Some(1.0)).unwrap();
            instance.enter_initialization_mode().unwrap();
            instance.exit_initialization_mode().unwrap();
            instance.terminate().unwrap();
        }
        assert!(describe(&fmu).contains(&fmu.model_description().model_name));
    }
}

#[test]
fn mass_spring_damper_derivatives_follow_eq_2_6() {
    let fmu = Fmu::open(&our_fmu("MassSpringDamper")).unwrap();
    let (m, k, alpha, beta, f) = (
        real(&fmu, "M"),
        real(&fmu, "k"),
        real(&fmu, "alpha"),
        real(&fmu, "beta"),
        real(&fmu, "f"),
    );
    let mut msd = fmu
        .instantiate("msd", Interface::ModelExchange, false)
        .unwrap();
    msd.setup_experiment(None, 0.0, None).unwrap();
    msd.set_real(&[m, k, alpha, beta], &[2.0, 10.0, 0.5, 0.1])
        .unwrap();
    msd.enter_initialization_mode().unwrap();
    msd.set_real(&[f], &[3.0]).unwrap();
    msd.exit_initialization_mode().unwrap();
    let info = msd.new_discrete_states().unwrap();
    assert!(!info.terminate_simulation);
    msd.enter_continuous_time_mode().unwrap();
    msd.set_time(0.0).unwrap();
    let (z, v) = (0.1, 0.2);
    msd.set_continuous_states(&[z, v]).unwrap();
    let mut dx = [0.0; 2];
    msd.get_derivatives(&mut dx).unwrap();
    // x1' = x2, x2' = (-k x1 - alpha x2 - beta x2^3 + f) / M   (2.6)
    let expected = (-10.0 * z - 0.5 * v - 0.1 * v * v * v + 3.0) / 2.0;
    assert!((dx[0] - v).abs() < 1e-12, "{dx:?}");
    assert!((dx[1] - expected).abs() < 1e-12, "{dx:?} vs {expected}");
}

#[test]
fn mass_spring_damper_co_simulation_settles_at_f_over_k() {
    let fmu = Fmu::open(&our_fmu("MassSpringDamper")).unwrap();
    let (k, f, z) = (real(&fmu, "k"), real(&fmu, "f"), real(&fmu, "z"));
    // Two instances side by side with different springs: each settles at its own F / k.
    let mut soft = fmu
        .instantiate("soft", Interface::CoSimulation, false)
        .unwrap();
    let mut stiff = fmu
        .instantiate("stiff", Interface::CoSimulation, false)
        .unwrap();
    for (instance, k_value) in [(&mut soft, 10.0), (&mut stiff, 40.0)] {
        instance.setup_experiment(None, 0.0, None).unwrap();
        instance.set_real(&[k], &[k_value]).unwrap();
        instance.enter_initialization_mode().unwrap();
        instance.set_real(&[f], &[2.0]).unwrap();
        instance.exit_initialization_mode().unwrap();
    }
    let h = 0.05;
    for step in 0..1600 {
        let t = step as f64 * h;
        assert_eq!(soft.do_step(t, h, true).unwrap(), StepResult::Completed);
        assert_eq!(stiff.do_step(t, h, true).unwrap(), StepResult::Completed);
    }
    // After 80 s the transient (decay rate alpha / 2M = 0.25 1/s) is below 1e-8 of its start.
    let (z_soft, z_stiff) = (get1(&mut soft, z), get1(&mut stiff, z));
    assert!((z_soft - 2.0 / 10.0).abs() < 1e-6, "z = {z_soft}");
    assert!((z_stiff - 2.0 / 40.0).abs() < 1e-6, "z = {z_stiff}");
}

#[test]
fn zero_mass_is_refused_with_the_fmus_message_naming_m() {
    let fmu = Fmu::open(&our_fmu("MassSpringDamper")).unwrap();
    let m = real(&fmu, "M");
    let mut msd = fmu
        .instantiate("plant", Interface::CoSimulation, false)
        .unwrap();
    msd.setup_experiment(None, 0.0, None).unwrap();
    // The FMU may refuse the value when it is set or when initialisation ends.
    let err = msd
        .set_real(&[m], &[0.0])
        .and_then(|_| msd.enter_initialization_mode())
        .and_then(|_| msd.exit_initialization_mode())
        .expect_err("M = 0 must be refused");
    assert_eq!(err.instance, "plant");
    assert_eq!(err.status, Status::Error, "{err}");
    assert!(
        !err.messages.is_empty(),
        "the error carries the FMU's own text: {err}"
    );
    let text = err.to_string();
    assert!(
        text.starts_with(&format!(
            "instance 'plant': {} returned fmi2Error: ",
            err.function
        )),
        "{text}"
    );
    assert!(has_token(&err.messages.join(" "), "M"), "{text}");
    // The same text reached the message buffer, tagged with the instance.
    let messages = msd.last_messages();
    assert!(
        messages.iter().any(|m| m.instance == "plant"
            && m.status == Status::Error
            && has_token(&m.message, "M")),
        "{messages:?}"
    );
}

#[test]
fn wrong_guid_in_our_fmu_is_refused_by_fmi2_instantiate() {
    let source = our_fmu("MassSpringDamper");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("MassSpringDamper.fmu");
    let fake_guid = "{11111111-2222-3333-4444-555555555555}";
    let rewritten: Vec<(String, Vec<u8>)> = read_zip(&source)
        .into_iter()
        .map(|(name, bytes)| {
            if name == "modelDescription.xml" {
                let xml = String::from_utf8(bytes).unwrap();
                let start = xml.find("guid=\"").expect("a guid attribute") + 6;
                let end = start + xml[start..].find('"').unwrap();
                let xml = format!("{}{fake_guid}{}", &xml[..start], &xml[end..]);
                (name, xml.into_bytes())
            } else {
                (name, bytes)
            }
        })
        .collect();
    let borrowed: Vec<(&str, Entry)> = rewritten
        .iter()
        .map(|(n, b)| (n.as_str(), Entry::File(b)))
        .collect();
    write_zip(&path, &borrowed);
    let fmu = Fmu::open(&path).unwrap();
    assert_eq!(fmu.model_description().guid, fake_guid);
    let err = fmu
        .instantiate("plant", Interface::CoSimulation, false)
        .unwrap_err();
    assert_eq!(err.function, "fmi2Instantiate");
    let text = err.to_string();
    assert!(!err.messages.is_empty(), "{text}");
    assert!(text.to_lowercase().contains("guid"), "{text}");
}
