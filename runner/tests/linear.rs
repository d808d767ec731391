//! runner::linear against the analytic linearisations of MODELS.md (section 3), directional
//! derivatives against finite differences on every packaged FMU, the closed-loop scenario, the
//! finite-difference path on the hand-written C FMU (runner/csrc/testfmu/lag.c, no directional
//! derivatives), and bad input.

mod common;

use std::f64::consts::PI;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::DMatrix;
use runner::linear::{self, Linearization, Method, Options};
use runner::system::{Scenario, Value};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

use common::our_fmu;

fn at(values: &[(&str, f64)]) -> Options {
    Options {
        start: values
            .iter()
            .map(|(n, v)| (n.to_string(), Value::Real(*v)))
            .collect(),
        ..Options::default()
    }
}

fn linearize(model: &str, values: &[(&str, f64)]) -> Linearization {
    linear::linearize_fmu(&our_fmu(model), &at(values)).unwrap()
}

/// The largest entry-wise difference, relative to the larger matrix's largest entry (or 1).
fn relative_gap(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).amax() / a.amax().max(b.amax()).max(1.0)
}

// MODELS.md suggested defaults of the cart-pendulum.
const M: f64 = 1.0;
const MP: f64 = 0.1;
const L: f64 = 0.5;
const J_CM: f64 = MP * (2.0 * L) * (2.0 * L) / 12.0;
const D: f64 = 0.1;
const G: f64 = 9.81;

/// A, B about hanging (Eq. 2.41 with a23 = (m l)^2 g / N0) or upright (a42, a43, b4 flipped).
fn cart_pendulum_ab(upright: bool) -> (DMatrix<f64>, DMatrix<f64>) {
    let n0 = (M + MP) * J_CM + MP * M * L * L;
    let jp = J_CM + MP * L * L;
    let s = if upright { 1.0 } else { -1.0 };
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0,
            1.0,
            0.0,
            0.0, //
            0.0,
            -D * jp / n0,
            (MP * L).powi(2) * G / n0,
            0.0, //
            0.0,
            0.0,
            0.0,
            1.0, //
            0.0,
            -s * MP * L * D / n0,
            s * MP * L * G * (M + MP) / n0,
            0.0,
        ],
    );
    let b = DMatrix::from_row_slice(4, 1, &[0.0, jp / n0, 0.0, s * MP * L / n0]);
    (a, b)
}

const REST: [(&str, f64); 4] = [("z", 0.0), ("z_dot", 0.0), ("beta_dot", 0.0), ("f", 0.0)];

#[test]
fn hanging_cart_pendulum_equals_cart_pendulum_linear_and_eq_2_41() {
    let nonlinear = linearize(
        "CartPendulum",
        &[REST.as_slice(), &[("beta", 0.0)]].concat(),
    );
    let linear = linearize("CartPendulumLinear", &[("beta", 0.0)]);
    assert_eq!(nonlinear.method, Method::DirectionalDerivatives);
    assert_eq!(nonlinear.states, ["z", "z_dot", "beta", "beta_dot"]);
    assert_eq!(nonlinear.inputs, ["f"]);
    assert!(
        relative_gap(&nonlinear.a, &linear.a) <= 1e-12,
        "{} {}",
        nonlinear.a,
        linear.a
    );
    assert!(relative_gap(&nonlinear.b, &linear.b) <= 1e-12);
    let (a, b) = cart_pendulum_ab(false);
    assert!(
        relative_gap(&nonlinear.a, &a) <= 1e-12,
        "{} vs {a}",
        nonlinear.a
    );
    assert!(relative_gap(&nonlinear.b, &b) <= 1e-12);
    // Hanging: stable but for the cart position (a pole at 0), fully controllable from f.
    assert_eq!(nonlinear.controllability_rank(), 4);
    assert!(nonlinear.eigenvalues().iter().all(|p| p.re <= 1e-12));
}

#[test]
fn upright_cart_pendulum_equals_the_analytic_upright_linearisation() {
    let lin = linearize("CartPendulum", &[REST.as_slice(), &[("beta", PI)]].concat());
    let (a, b) = cart_pendulum_ab(true);
    assert!(relative_gap(&lin.a, &a) <= 1e-12, "{} vs {a}", lin.a);
    assert!(relative_gap(&lin.b, &b) <= 1e-12, "{} vs {b}", lin.b);
    // The outputs z .. beta_dot are the states: C picks them, D = 0.
    for (i, state) in lin.states.iter().enumerate() {
        let row = lin.outputs.iter().position(|o| o == state).unwrap();
        assert_eq!(lin.c[(row, i)], 1.0);
    }
    assert_eq!(lin.d.amax(), 0.0);
    assert!(
        lin.eigenvalues().iter().any(|p| p.re > 3.0),
        "upright falls"
    );
}

#[test]
fn finite_differences_agree_with_directional_derivatives_on_every_model() {
    let points: [(&str, &[(&str, f64)]); 5] = [
        ("MassSpringDamper", &[("z", 0.3), ("v", -0.2), ("f", 1.5)]),
        (
            "RateGyroscope",
            &[("theta", 0.01), ("theta_dot", 0.2), ("omega", 0.5)],
        ),
        (
            "CartPendulum",
            &[("beta", 0.7), ("beta_dot", 0.4), ("z_dot", 0.2), ("f", 0.3)],
        ),
        (
            "CartPendulumLinear",
            &[("beta", 0.1), ("z_dot", 0.2), ("f", 0.3)],
        ),
        ("PIDController", &[("r", 1.0), ("y", 0.4)]),
    ];
    for (model, values) in points {
        let mut options = at(values);
        let exact = linear::linearize_fmu(&our_fmu(model), &options).unwrap();
        options.finite_differences = true;
        let fd = linear::linearize_fmu(&our_fmu(model), &options).unwrap();
        assert_eq!(exact.method, Method::DirectionalDerivatives, "{model}");
        assert_eq!(fd.method, Method::FiniteDifferences, "{model}");
        for (name, e, f) in [
            ("A", &exact.a, &fd.a),
            ("B", &exact.b, &fd.b),
            ("C", &exact.c, &fd.c),
            ("D", &exact.d, &fd.d),
        ] {
            let gap = relative_gap(e, f);
            assert!(gap <= 1e-6, "{model} {name}: {gap:e}\n{e}\n{f}");
        }
        assert!(exact.a.amax() > 0.0, "{model}: a trivial A proves nothing");
    }
    // StateFeedback has no states: there is nothing to linearise, and it says so.
    let err = linear::linearize_fmu(&our_fmu("StateFeedback"), &Options::default()).unwrap_err();
    assert!(err.to_string().contains("no continuous states"), "{err}");
}

fn scenario() -> Scenario {
    Scenario::from_file(&root().join("scenarios/cart_pendulum.toml")).unwrap()
}

fn sorted_poles(lin: &Linearization) -> Vec<(f64, f64)> {
    lin.eigenvalues().iter().map(|p| (p.re, p.im)).collect()
}

#[test]
fn the_closed_loop_scenario_has_the_poles_of_the_state_feedback_comment() {
    let upright = linear::linearize_scenario(&scenario(), &at(&[("plant.beta", PI)])).unwrap();
    assert_eq!(upright.states[0], "plant.z");
    assert_eq!(upright.inputs, ["controller.z_ref"]);
    assert!(upright.outputs.contains(&"controller.f".to_string()));
    // Trimmed from the scenario's start (beta = pi - 0.2) to the same equilibrium.
    let trimmed = linear::linearize_scenario(
        &scenario(),
        &Options {
            steady_state: true,
            ..Options::default()
        },
    )
    .unwrap();
    assert!((trimmed.x0[2] - PI).abs() < 1e-9, "{:?}", trimmed.x0);
    let expected = [
        (-4.400, -1.542),
        (-4.400, 1.542),
        (-1.106, -0.930),
        (-1.106, 0.930),
    ];
    for lin in [&upright, &trimmed] {
        let poles = sorted_poles(lin);
        for ((re, im), (e_re, e_im)) in poles.iter().zip(expected) {
            assert!(
                (re - e_re).abs() < 5e-4 && (im - e_im).abs() < 5e-4,
                "{poles:?}"
            );
        }
        assert_eq!(lin.controllability_rank(), 4);
    }
    // Through the connections, differences agree with the directional derivatives too.
    let fd = linear::linearize_scenario(
        &scenario(),
        &Options {
            finite_differences: true,
            ..at(&[("plant.beta", PI)])
        },
    )
    .unwrap();
    assert_eq!(fd.method, Method::FiniteDifferences);
    for (e, f) in [
        (&upright.a, &fd.a),
        (&upright.b, &fd.b),
        (&upright.c, &fd.c),
        (&upright.d, &fd.d),
    ] {
        assert!(relative_gap(e, f) <= 1e-6, "{e}\n{f}");
    }
    // The closed loop is A_p - B_p K with K the controller's gains.
    let plant = linearize("CartPendulum", &[REST.as_slice(), &[("beta", PI)]].concat());
    let k = DMatrix::from_row_slice(1, 4, &fmu_gains());
    assert!(relative_gap(&upright.a, &(&plant.a - &plant.b * k)) < 1e-12);
}

/// StateFeedback's default gains as its modelDescription.xml says.
fn fmu_gains() -> [f64; 4] {
    let fmu = runner::importer::Fmu::open(&our_fmu("StateFeedback")).unwrap();
    let md = fmu.model_description();
    ["K_z", "K_z_dot", "K_beta", "K_beta_dot"]
        .map(|n| md.variable_by_name(n).unwrap().1.real_start().unwrap())
}

#[test]
fn lqr_on_the_upright_cart_pendulum_gives_the_state_feedback_defaults() {
    let lin = linearize("CartPendulum", &[REST.as_slice(), &[("beta", PI)]].concat());
    let design = lin.lqr(&[10.0, 1.0, 100.0, 1.0], &[1.0]).unwrap();
    for (k, expected) in design.k.iter().zip(fmu_gains()) {
        assert!(
            (k - expected).abs() <= 1e-12 * expected.abs(),
            "{k} vs {expected}"
        );
    }
    assert!(design.poles.iter().all(|p| p.re < -1.0));
}

#[test]
fn bad_input_is_named() {
    let fmu = our_fmu("CartPendulum");
    let err = linear::linearize_fmu(&fmu, &at(&[("bogus", 1.0)])).unwrap_err();
    assert!(err.to_string().contains("bogus"), "{err}");
    let err = linear::linearize_scenario(&scenario(), &at(&[("nobody.z", 1.0)])).unwrap_err();
    assert!(
        err.to_string().contains("unknown instance 'nobody'"),
        "{err}"
    );
    // A constant force accelerates the cart forever: no steady state.
    let options = Options {
        steady_state: true,
        ..at(&[("f", 1.0)])
    };
    let err = linear::linearize_fmu(&fmu, &options).unwrap_err();
    assert!(err.to_string().contains("no steady state"), "{err}");
    let lin = linearize("CartPendulum", &[("beta", PI)]);
    let err = lin.lqr(&[1.0, 1.0, 1.0], &[1.0]).unwrap_err();
    assert!(
        err.to_string()
            .contains("3 weights, the model has 4 states"),
        "{err}"
    );
    let err = lin.lqr(&[1.0, -1.0, 1.0, 1.0], &[1.0]).unwrap_err();
    assert!(
        err.to_string().contains("Q is not positive semidefinite"),
        "{err}"
    );
    let err = lin.lqr(&[1.0; 4], &[0.0]).unwrap_err();
    assert!(
        err.to_string().contains("R is not positive definite"),
        "{err}"
    );
}

// ---- the C test FMU without directional derivatives -----------------------------------------

fn lag_fmu(dir: &Path) -> PathBuf {
    lag_fmu_with(dir, "Lag", |md| md.to_owned())
}

/// The lag FMU with its modelDescription.xml edited by `edit`.
fn lag_fmu_with(dir: &Path, name: &str, edit: impl Fn(&str) -> String) -> PathBuf {
    let source = root().join("runner/csrc/testfmu/lag.c");
    let library = dir.join(format!("{name}.so"));
    let status = Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".into()))
        .args(["-shared", "-fPIC", "-O1", "-o"])
        .arg(&library)
        .arg(&source)
        .arg("-lm")
        .status()
        .expect("the system C compiler `cc` is needed to build the test FMU");
    assert!(status.success(), "compiling {} failed", source.display());
    let path = dir.join(format!("{name}.fmu"));
    let mut zip = zip::ZipWriter::new(fs::File::create(&path).unwrap());
    let options = zip::write::SimpleFileOptions::default();
    let md = fs::read_to_string(root().join("runner/csrc/testfmu/modelDescription.xml")).unwrap();
    let md = edit(&md).into_bytes();
    for (name, bytes) in [
        ("modelDescription.xml", md),
        ("binaries/linux64/Lag.so", fs::read(&library).unwrap()),
    ] {
        zip.start_file(name, options).unwrap();
        zip.write_all(&bytes).unwrap();
    }
    zip.finish().unwrap();
    path
}

#[test]
fn an_fmu_without_directional_derivatives_takes_the_finite_difference_path() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = lag_fmu(dir.path());
    // T x' = u - x, y = x: A = -1/T, B = 1/T, C = 1, D = 0.
    let lin = linear::linearize_fmu(&fmu, &at(&[("T", 2.0), ("u", 0.5)])).unwrap();
    assert_eq!(lin.method, Method::FiniteDifferences);
    assert_eq!(
        (lin.states.as_slice(), lin.inputs.as_slice()),
        (&["x".to_string()][..], &["u".to_string()][..])
    );
    assert!((lin.a[(0, 0)] + 0.5).abs() < 1e-9, "{}", lin.a);
    assert!((lin.b[(0, 0)] - 0.5).abs() < 1e-9, "{}", lin.b);
    assert_eq!(lin.outputs, ["x"]);
    assert!((lin.c[(0, 0)] - 1.0).abs() < 1e-9 && lin.d[(0, 0)].abs() < 1e-9);
    // Trimmed: x = u.
    let trimmed = linear::linearize_fmu(
        &fmu,
        &Options {
            steady_state: true,
            ..at(&[("T", 2.0), ("u", 0.5)])
        },
    )
    .unwrap();
    assert!((trimmed.x0[0] - 0.5).abs() < 1e-9, "{:?}", trimmed.x0);
    // Without the ModelExchange interface there are no derivatives to differentiate.
    let cs_only = lag_fmu_with(dir.path(), "LagCs", |md| {
        md.replace(r#"<ModelExchange modelIdentifier="Lag"/>"#, "")
    });
    let err = linear::linearize_fmu(&cs_only, &Options::default()).unwrap_err();
    assert!(
        err.to_string()
            .contains("does not provide the ModelExchange interface"),
        "{err}"
    );
}
