//! The in-process limit of the benchmark suite: the co-simulation step `fmi2DoStep` runs
//! (`fmu::cosim::Stepper`: the model equations, the integrator, the event location and the
//! validity check), called directly: no FMU archive, no shared library, no FFI, no
//! value-reference tables. The communication points are t_i = i * STEP, each step
//! t_(i+1) - t_i, as the runner computes them. Every communication step copies all outputs into
//! a preallocated buffer, as a recorder would.
//!
//! With `--rrd PATH` (before the work) the samples also go to the runner's own `.rrd` recorder
//! (`runner::record::RerunRecorder`, the same signals as `runner simulate --rrd`), so that the
//! limit and the runner can be compared doing the same recording.
//!
//! ```text
//! bench-limit [--rrd PATH] cs MODEL STOP STEP [NAME=VALUE ...]
//!                                   one model (MassSpringDamper, CartPendulum)
//! bench-limit cs-feedback STOP STEP [INSTANCE.NAME=VALUE ...]
//!                                   StateFeedback ("controller") driving CartPendulum ("plant"),
//!                                   Jacobi coupling (all inputs from the previous point)
//! ```
//! Prints one JSON line: `{"t_work": seconds, "steps": n, "checksum": sum of the buffer,
//! "final": the recorded outputs at the stop time}`.

use anyhow::{Context, Result, bail};
use fmu::cosim::{StepOutcome, Stepper};
use fmu::model::Model;
use fmu::models::{CartPendulum, MassSpringDamper, StateFeedback};
use model_description::Causality;
use runner::record::{Compression, Observer, RerunRecorder, Signal};
use std::hint::black_box;
use std::time::Instant;

fn vr_of<M: Model>(name: &str) -> Result<usize> {
    M::INFO
        .variables
        .iter()
        .find(|var| var.name == name)
        .map(|var| var.vr as usize)
        .with_context(|| format!("{} has no variable {name:?}", M::INFO.model_identifier))
}

/// A stepper at the model's start values with `starts` applied and checked, evaluated as
/// fmi2ExitInitializationMode leaves it.
fn instance<M: Model>(starts: &[(String, f64)]) -> Result<Stepper<M>> {
    let info = M::INFO;
    let mut inst = Stepper::<M>::new(info.default_experiment.tolerance);
    for (name, value) in starts {
        inst.set(vr_of::<M>(name)?, *value);
    }
    M::check_parameters(inst.values()).with_context(|| info.model_identifier.to_string())?;
    inst.evaluated();
    Ok(inst)
}

/// One communication step, as fmi2DoStep takes it; leaving the validity region or an
/// integrator failure is an error here.
fn do_step<M: Model>(inst: &mut Stepper<M>, t: f64, h: f64) -> Result<()> {
    let outcome = inst.do_step(t, h);
    // Validity warnings are what the FMU would log; the limit only drops them.
    inst.take_notes().for_each(drop);
    match outcome {
        StepOutcome::Completed => Ok(()),
        StepOutcome::LeftValidity { t, message } => {
            bail!("{} at t = {t} s: {message}", M::INFO.model_identifier)
        }
        StepOutcome::Failed(e) => bail!("{}: {e}", M::INFO.model_identifier),
    }
}

fn parse_f64(s: &str, what: &str) -> Result<f64> {
    s.parse()
        .with_context(|| format!("{what}: {s:?} is not a number"))
}

fn parse_starts(args: &[String]) -> Result<Vec<(String, f64)>> {
    args.iter()
        .map(|a| {
            let (name, value) = a
                .split_once('=')
                .with_context(|| format!("{a:?} is not NAME=VALUE"))?;
            Ok((name.to_string(), parse_f64(value, name)?))
        })
        .collect()
}

fn steps_of(stop: f64, step: f64) -> Result<usize> {
    if !(stop > 0.0 && step > 0.0 && stop.is_finite() && step.is_finite()) {
        bail!("stop time {stop} and step {step} must be positive and finite");
    }
    Ok((stop / step).round() as usize)
}

/// One model, `n` communication steps, all outputs copied into `buffer` after each step.
/// The runner's `.rrd` recorder for a model's outputs, as `runner simulate --rrd` makes it (the
/// instance is named after the model).
fn recorder<M: Model>(path: &str) -> Result<Box<dyn Observer>> {
    let id = M::INFO.model_identifier;
    let signals: Vec<Signal> = M::INFO
        .variables
        .iter()
        .filter(|var| var.causality == Causality::Output)
        .map(|var| Signal {
            instance: id.to_string(),
            variable: var.name.to_string(),
            unit: Some(var.unit.to_string()),
            description: Some(var.description.to_string()),
        })
        .collect();
    let mut rec = RerunRecorder::create(path.as_ref(), id, Vec::new(), Compression::default())?;
    rec.start(&signals)?;
    Ok(Box::new(rec))
}

fn run_single<M: Model>(
    starts: &[(String, f64)],
    stop: f64,
    h: f64,
    rrd: Option<&str>,
) -> Result<(f64, usize, f64, Vec<f64>)> {
    let n = steps_of(stop, h)?;
    let t0 = Instant::now();
    let mut rec = rrd.map(recorder::<M>).transpose()?;
    let mut inst = instance::<M>(starts)?;
    let outputs: Vec<usize> = M::INFO
        .variables
        .iter()
        .filter(|var| var.causality == Causality::Output)
        .map(|var| var.vr as usize)
        .collect();
    let width = outputs.len();
    let mut buffer = vec![0.0; (n + 1) * width];
    for (slot, &vr) in buffer[..width].iter_mut().zip(&outputs) {
        *slot = inst.values()[vr];
    }
    if let Some(rec) = rec.as_mut() {
        rec.sample(0.0, &buffer[..width])?;
    }
    for i in 0..n {
        let (t, t_next) = (i as f64 * h, (i + 1) as f64 * h);
        do_step(&mut inst, t, t_next - t)?;
        let row = &mut buffer[(i + 1) * width..(i + 2) * width];
        for (slot, &vr) in row.iter_mut().zip(&outputs) {
            *slot = inst.values()[vr];
        }
        if let Some(rec) = rec.as_mut() {
            rec.sample(t_next, row)?;
        }
    }
    if let Some(mut rec) = rec {
        rec.finish()?;
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let checksum: f64 = black_box(&buffer).iter().sum();
    Ok((elapsed, n, checksum, buffer[n * width..].to_vec()))
}

/// StateFeedback driving CartPendulum; Jacobi: both read the other's outputs of the previous
/// communication point, then both step.
fn run_feedback(
    starts: &[(String, f64)],
    stop: f64,
    h: f64,
) -> Result<(f64, usize, f64, Vec<f64>)> {
    let n = steps_of(stop, h)?;
    let mut plant_starts = vec![];
    let mut controller_starts = vec![];
    for (name, value) in starts {
        match name.split_once('.') {
            Some(("plant", var)) => plant_starts.push((var.to_string(), *value)),
            Some(("controller", var)) => controller_starts.push((var.to_string(), *value)),
            _ => bail!("{name:?}: expected plant.NAME or controller.NAME"),
        }
    }
    let t0 = Instant::now();
    let mut plant = instance::<CartPendulum>(&plant_starts)?;
    let mut controller = instance::<StateFeedback>(&controller_starts)?;
    let p = |name| vr_of::<CartPendulum>(name);
    let c = |name| vr_of::<StateFeedback>(name);
    // (plant output, controller input) and the force back.
    let to_controller = [
        (p("z")?, c("z")?),
        (p("z_dot")?, c("z_dot")?),
        (p("beta")?, c("beta")?),
        (p("beta_dot")?, c("beta_dot")?),
    ];
    let (c_f, p_f) = (c("f")?, p("f")?);
    let plant_out = [p("z")?, p("z_dot")?, p("beta")?, p("beta_dot")?, p("E")?];
    let width = plant_out.len() + 1;
    let mut buffer = vec![0.0; (n + 1) * width];
    let record =
        |row: &mut [f64], plant: &Stepper<CartPendulum>, controller: &Stepper<StateFeedback>| {
            for (slot, &vr) in row.iter_mut().zip(&plant_out) {
                *slot = plant.values()[vr];
            }
            row[width - 1] = controller.values()[c_f];
        };
    // Initial coupling, as a master does at initialization.
    for &(from, to) in &to_controller {
        controller.set(to, plant.values()[from]);
    }
    controller.evaluated();
    record(&mut buffer[..width], &plant, &controller);
    for i in 0..n {
        let (t, t_next) = (i as f64 * h, (i + 1) as f64 * h);
        let f = controller.values()[c_f];
        for &(from, to) in &to_controller {
            controller.set(to, plant.values()[from]);
        }
        plant.set(p_f, f);
        do_step(&mut plant, t, t_next - t)?;
        do_step(&mut controller, t, t_next - t)?;
        record(
            &mut buffer[(i + 1) * width..(i + 2) * width],
            &plant,
            &controller,
        );
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let checksum: f64 = black_box(&buffer).iter().sum();
    Ok((elapsed, n, checksum, buffer[n * width..].to_vec()))
}

fn main() -> Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: bench-limit [--rrd PATH] cs MODEL STOP STEP [NAME=VALUE ...] | \
                 bench-limit cs-feedback STOP STEP [plant.NAME=VALUE|controller.NAME=VALUE ...]";
    let rrd = match args.first().map(String::as_str) {
        Some("--rrd") if args.len() >= 2 => {
            let path = args[1].clone();
            args.drain(..2);
            Some(path)
        }
        Some("--rrd") => bail!("--rrd needs a path\n{usage}"),
        _ => None,
    };
    let (t_work, steps, checksum, last) = match args.first().map(String::as_str) {
        Some("cs") if args.len() >= 4 => {
            let stop = parse_f64(&args[2], "STOP")?;
            let step = parse_f64(&args[3], "STEP")?;
            let starts = parse_starts(&args[4..])?;
            match args[1].as_str() {
                "MassSpringDamper" => {
                    run_single::<MassSpringDamper>(&starts, stop, step, rrd.as_deref())?
                }
                "CartPendulum" => run_single::<CartPendulum>(&starts, stop, step, rrd.as_deref())?,
                other => bail!("unknown model {other:?} (MassSpringDamper, CartPendulum)"),
            }
        }
        Some("cs-feedback") if rrd.is_some() => bail!("--rrd is for `cs` only\n{usage}"),
        Some("cs-feedback") if args.len() >= 3 => {
            let stop = parse_f64(&args[1], "STOP")?;
            let step = parse_f64(&args[2], "STEP")?;
            run_feedback(&parse_starts(&args[3..])?, stop, step)?
        }
        _ => bail!("{usage}"),
    };
    if !checksum.is_finite() {
        bail!("the outputs are not finite (checksum {checksum})");
    }
    let last: Vec<String> = last.iter().map(|x| format!("{x:e}")).collect();
    println!(
        "{{\"t_work\": {t_work}, \"steps\": {steps}, \"checksum\": {checksum}, \"final\": [{}]}}",
        last.join(", ")
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mass_spring_damper_settles_at_f_over_k() {
        // Default force step f = 1 N on k = 10 N/m from rest: z -> F/k = 0.1 m (MODELS.md 1).
        let (_, steps, _, last) = run_single::<MassSpringDamper>(&[], 100.0, 1e-3, None).unwrap();
        assert_eq!(steps, 100_000);
        let (z, v, a) = (last[0], last[1], last[2]);
        assert!((z - 0.1).abs() < 1e-6, "z = {z}");
        assert!(v.abs() < 1e-6 && a.abs() < 1e-5, "v = {v}, a = {a}");
    }

    #[test]
    fn start_values_are_applied_and_bad_ones_named() {
        let starts = [("k".to_string(), 20.0)];
        let (_, _, _, last) = run_single::<MassSpringDamper>(&starts, 100.0, 1e-3, None).unwrap();
        assert!((last[0] - 0.05).abs() < 1e-6, "z = {}", last[0]);
        let err = run_single::<MassSpringDamper>(&[("nope".to_string(), 1.0)], 1.0, 1e-3, None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("nope"), "{err}");
        let err =
            run_single::<CartPendulum>(&[("M".to_string(), -1.0)], 1.0, 1e-3, None).unwrap_err();
        assert!(format!("{err:#}").contains("M = -1"), "{err:#}");
    }

    #[test]
    fn cart_pendulum_energy_decreases_with_friction_only() {
        // f = 0, D > 0: dE/dt = -D z'^2 <= 0 (MODELS.md 3), so E at the end is below E at the start.
        let (_, _, _, start) = run_single::<CartPendulum>(&[], 1e-3, 1e-3, None).unwrap();
        let (_, _, _, end) = run_single::<CartPendulum>(&[], 20.0, 1e-3, None).unwrap();
        let (e0, e1) = (start[4], end[4]);
        assert!(e1 < e0, "E went from {e0} to {e1}");
        // Without friction the energy is conserved to the integrator's accuracy.
        let no_friction = [("D".to_string(), 0.0)];
        let (_, _, _, end) = run_single::<CartPendulum>(&no_friction, 20.0, 1e-3, None).unwrap();
        assert!(
            (end[4] - e0).abs() < 1e-6 * e0.abs().max(1.0),
            "E {e0} -> {}",
            end[4]
        );
    }

    #[test]
    fn state_feedback_balances_the_pendulum_upright_at_z_ref() {
        let starts = [
            ("plant.beta".to_string(), std::f64::consts::PI - 0.1),
            ("controller.z_ref".to_string(), 0.5),
        ];
        let (_, _, _, last) = run_feedback(&starts, 30.0, 1e-3).unwrap();
        let (z, beta) = (last[0], last[2]);
        assert!((z - 0.5).abs() < 1e-3, "z = {z}");
        assert!((beta - std::f64::consts::PI).abs() < 1e-3, "beta = {beta}");
    }

    #[test]
    fn the_recording_limit_records_what_it_computes() {
        let dir = std::env::temp_dir().join(format!("bench-limit-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("limit.rrd");
        let (_, _, sum_plain, plain) =
            run_single::<MassSpringDamper>(&[], 1.0, 1e-3, None).unwrap();
        let (_, _, sum_rec, recorded) =
            run_single::<MassSpringDamper>(&[], 1.0, 1e-3, path.to_str()).unwrap();
        // Recording changes nothing computed, and the file holds the 1001 samples of 3 outputs
        // (each at least 8 bytes of value and 8 of time).
        assert_eq!(plain, recorded);
        assert_eq!(sum_plain, sum_rec);
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(size > 1001 * 3 * 16, "{size} bytes");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
