//! The host process: one FMU instance in its own process, serving the runner's calls.
//!
//! Started as `runner __host FD FOLDER INTERFACE NAME LOGGING VERBOSE` (see
//! [`super::HostedInstance`]): it maps the channel FD, opens the extracted FMU FOLDER, instantiates
//! it (the answer to the runner's first wait), then executes batches of calls until it is told
//! to free the instance, or the runner is gone. Whatever the FMU does to this process (a fatal
//! signal, exit(), a hang), the runner only loses this instance.
//!
//! The FMU's log messages are formatted and tagged here, by the same logger as in process, and
//! printed on the stderr this process shares with the runner.

use std::path::Path;
use std::time::Duration;

use super::plan::StepPlan;
use super::shm::{CAPACITY, Direction, Region, parent_pid};
use super::wire::{Malformed, Put, Reader, op};
use crate::importer::{
    BooleanRef, FmiError, Fmu, InProcess, IntegerRef, Interface, RealRef, Status, StepResult,
    StringRef,
};

/// How long the host spins for the next request before it sleeps. The runner usually sends the
/// next call within microseconds (it records a sample, propagates a value).
const SPIN: Duration = Duration::from_micros(50);
/// How often a sleeping host checks that the runner is still there.
const ALIVE_CHECK: Duration = Duration::from_millis(500);

/// The host's main: returns the process exit status.
pub fn serve(args: &[String]) -> i32 {
    super::shm::ignore_interrupts();
    match serve_args(args) {
        Ok(()) => 0,
        Err(message) => {
            eprintln!("error: runner host: {message}");
            2
        }
    }
}

fn serve_args(args: &[String]) -> Result<(), String> {
    let [fd, folder, interface, name, logging, verbose] = args else {
        return Err(format!(
            "expected FD FOLDER INTERFACE NAME LOGGING VERBOSE, got {} arguments (this mode is \
             started by the runner itself)",
            args.len()
        ));
    };
    let fd: i32 = fd.parse().map_err(|_| format!("bad descriptor '{fd}'"))?;
    let interface: Interface = interface.parse()?;
    crate::importer::set_verbose(verbose == "1");
    let region = Region::open(fd).map_err(|e| format!("descriptor {fd}: {e}"))?;
    let runner = parent_pid();

    let mut out = Vec::with_capacity(1 << 16);
    let instance = Fmu::open(Path::new(folder))
        .map_err(|e| FmiError {
            instance: name.clone(),
            function: "fmi2Instantiate",
            status: Status::Error,
            messages: vec![e.to_string()],
            crashed: false,
        })
        .and_then(|fmu| fmu.instantiate_in_process(name, interface, logging == "1"));
    let mut instance = match instance {
        Ok(instance) => {
            // What the runner's side answers without asking (see HostedInstance::start).
            out.put_u8(0);
            out.put_bool(instance.can_get_and_set_state());
            out.put_bool(instance.has_directional_derivative());
            instance
        }
        Err(e) => {
            out.put_error(&e);
            no_messages(&mut out);
            answer(&region, &out)?;
            return Ok(());
        }
    };
    no_messages(&mut out);
    // The runner posts its first request only after this answer: counting starts at 0.
    let mut seen = 0;
    answer(&region, &out)?;

    let mut request = Vec::with_capacity(1 << 16);
    let mut scratch = Scratch::default();
    loop {
        let Some(now) = region.wait(Direction::ToHost, seen, SPIN, ALIVE_CHECK) else {
            if parent_pid() != runner {
                // The runner is gone (killed): nobody will ever ask again.
                return Ok(());
            }
            continue;
        };
        seen = now;
        region.read(Direction::ToHost, &mut request);
        out.clear();
        let logged = instance.log_count();
        let steps = request.get(4) == Some(&op::STEPS);
        let free = if steps {
            serve_steps(&region, &mut instance, &request, &mut out).map(|()| false)
        } else {
            execute(&region, &mut instance, &request, &mut out, &mut scratch)
        }
        .map_err(|Malformed| "a malformed request".to_owned())?;
        // The messages of this batch, for the runner's copy of the instance's recent ones
        // (planned steps sent theirs with each step).
        let new = if steps {
            0
        } else {
            (instance.log_count() - logged) as usize
        };
        if new == 0 {
            no_messages(&mut out);
        } else {
            let trailer = out.len() as u32;
            let recent = instance.last_messages();
            out.put_messages(&recent[recent.len().saturating_sub(new)..]);
            out.put_u32(trailer);
        }
        if free {
            // fmi2Terminate (if initialised) and fmi2FreeInstance, before the answer: the
            // runner waits for the instance to be gone.
            drop(instance);
            answer(&region, &out)?;
            return Ok(());
        }
        answer(&region, &out)?;
    }
}

fn answer(region: &Region, out: &[u8]) -> Result<(), String> {
    region
        .write(Direction::ToRunner, out)
        .map_err(|e| e.to_string())?;
    region.post(Direction::ToRunner);
    Ok(())
}

/// The end of an answer without log messages (their count, 0, and its offset).
fn no_messages(out: &mut Vec<u8>) {
    let trailer = out.len() as u32;
    out.put_u32(0);
    out.put_u32(trailer);
}

/// Reused buffers: a batch allocates nothing once they have grown.
#[derive(Default)]
struct Scratch {
    vrs: Vec<u32>,
    reals: Vec<RealRef>,
    ints: Vec<IntegerRef>,
    bools: Vec<BooleanRef>,
    strings: Vec<StringRef>,
    f: Vec<f64>,
    i: Vec<i32>,
    b: Vec<bool>,
}

/// Executes the calls of one request, answering each into `out`; stops at the first error.
/// Returns true when the runner asked to free the instance.
fn execute(
    region: &Region,
    instance: &mut InProcess,
    request: &[u8],
    out: &mut Vec<u8>,
    s: &mut Scratch,
) -> Result<bool, Malformed> {
    let mut r = Reader::new(request);
    let count = r.u32()?;
    for index in 0..count {
        region.set_current_call(index);
        let code = r.u8()?;
        let mark = out.len();
        out.put_u8(0);
        let result: Result<(), FmiError> = match code {
            op::SETUP_EXPERIMENT => {
                // Each optional value is sent as its flag and a number (0 when undefined).
                let (has_tolerance, tolerance) = (r.bool()?, r.f64()?);
                let start = r.f64()?;
                let (has_stop, stop) = (r.bool()?, r.f64()?);
                instance.setup_experiment(
                    has_tolerance.then_some(tolerance),
                    start,
                    has_stop.then_some(stop),
                )
            }
            op::ENTER_INITIALIZATION_MODE => instance.enter_initialization_mode(),
            op::EXIT_INITIALIZATION_MODE => instance.exit_initialization_mode(),
            op::TERMINATE => instance.terminate(),
            op::RESET => instance.reset(),
            op::SET_DEBUG_LOGGING => {
                let on = r.bool()?;
                let categories = r.strings()?;
                let refs: Vec<&str> = categories.iter().map(String::as_str).collect();
                instance.set_debug_logging(on, &refs)
            }
            op::GET_REAL => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.reals, RealRef);
                s.f.clear();
                s.f.resize(s.vrs.len(), 0.0);
                instance
                    .get_real(&s.reals, &mut s.f)
                    .map(|()| out.put_f64s(&s.f))
            }
            op::SET_REAL => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.reals, RealRef);
                r.f64s_into(&mut s.f)?;
                instance.set_real(&s.reals, &s.f)
            }
            op::GET_INTEGER => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.ints, IntegerRef);
                s.i.clear();
                s.i.resize(s.vrs.len(), 0);
                instance
                    .get_integer(&s.ints, &mut s.i)
                    .map(|()| out.put_i32s(&s.i))
            }
            op::SET_INTEGER => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.ints, IntegerRef);
                let mut values = std::mem::take(&mut s.i);
                r.u32s_into(&mut s.vrs)?;
                values.clear();
                values.extend(s.vrs.iter().map(|v| *v as i32));
                let result = instance.set_integer(&s.ints, &values);
                s.i = values;
                result
            }
            op::GET_BOOLEAN => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.bools, BooleanRef);
                s.b.clear();
                s.b.resize(s.vrs.len(), false);
                instance
                    .get_boolean(&s.bools, &mut s.b)
                    .map(|()| out.put_bools(&s.b))
            }
            op::SET_BOOLEAN => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.bools, BooleanRef);
                r.bools_into(&mut s.b)?;
                instance.set_boolean(&s.bools, &s.b)
            }
            op::GET_STRING => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.strings, StringRef);
                instance
                    .get_string(&s.strings)
                    .map(|values| out.put_strs(&values))
            }
            op::SET_STRING => {
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.strings, StringRef);
                let values = r.strings()?;
                let refs: Vec<&str> = values.iter().map(String::as_str).collect();
                instance.set_string(&s.strings, &refs)
            }
            op::ENTER_EVENT_MODE => instance.enter_event_mode(),
            op::NEW_DISCRETE_STATES => instance.new_discrete_states().map(|info| {
                out.put_bool(info.new_discrete_states_needed);
                out.put_bool(info.terminate_simulation);
                out.put_bool(info.nominals_of_continuous_states_changed);
                out.put_bool(info.values_of_continuous_states_changed);
                out.put_bool(info.next_event_time.is_some());
                out.put_f64(info.next_event_time.unwrap_or(0.0));
            }),
            op::ENTER_CONTINUOUS_TIME_MODE => instance.enter_continuous_time_mode(),
            op::COMPLETED_INTEGRATOR_STEP => {
                let no_set_prior = r.bool()?;
                instance
                    .completed_integrator_step(no_set_prior)
                    .map(|event| {
                        out.put_bool(event.enter_event_mode);
                        out.put_bool(event.terminate_simulation);
                    })
            }
            op::SET_TIME => instance.set_time(r.f64()?),
            op::SET_CONTINUOUS_STATES => {
                r.f64s_into(&mut s.f)?;
                instance.set_continuous_states(&s.f)
            }
            op::GET_CONTINUOUS_STATES
            | op::GET_DERIVATIVES
            | op::GET_EVENT_INDICATORS
            | op::GET_NOMINALS => {
                let n = r.u32()? as usize;
                s.f.clear();
                s.f.resize(n, 0.0);
                let result = match code {
                    op::GET_CONTINUOUS_STATES => instance.get_continuous_states(&mut s.f),
                    op::GET_DERIVATIVES => instance.get_derivatives(&mut s.f),
                    op::GET_EVENT_INDICATORS => instance.get_event_indicators(&mut s.f),
                    _ => instance.get_nominals_of_continuous_states(&mut s.f),
                };
                result.map(|()| out.put_f64s(&s.f))
            }
            op::DO_STEP => {
                let (t, h, no_set_prior) = (r.f64()?, r.f64()?, r.bool()?);
                instance
                    .do_step(t, h, no_set_prior)
                    .map(|step| out.put_step(&step))
            }
            op::SAVE_STATE => instance.save_state(),
            op::RESTORE_STATE => instance.restore_state(),
            op::GET_DIRECTIONAL_DERIVATIVE => {
                r.u32s_into(&mut s.vrs)?;
                let unknown: Vec<RealRef> = s.vrs.iter().map(|v| RealRef(*v)).collect();
                r.u32s_into(&mut s.vrs)?;
                refs(&s.vrs, &mut s.reals, RealRef);
                r.f64s_into(&mut s.f)?;
                let mut dv_unknown = vec![0.0; unknown.len()];
                instance
                    .get_directional_derivative(&unknown, &s.reals, &s.f, &mut dv_unknown)
                    .map(|()| out.put_f64s(&dv_unknown))
            }
            op::FREE => return Ok(true),
            _ => return Err(Malformed),
        };
        if let Err(e) = result {
            out.truncate(mark);
            out.put_error(&e);
            return Ok(false);
        }
    }
    Ok(false)
}

/// A planned read (see `super::plan`): its value references and a buffer for the values.
enum PlannedRead {
    Real(Vec<RealRef>, Vec<f64>),
    Integer(Vec<IntegerRef>, Vec<i32>),
    Boolean(Vec<BooleanRef>, Vec<bool>),
}

/// Planned steps (a request of one `op::STEPS`, see `super::plan`): from step `n` at `t`, up
/// to `k` steps, each followed by the planned reads and the messages the FMU logged meanwhile.
/// Each call's answer is published as soon as it is complete, so that the runner reads back
/// what was done before a crash. Stops at the first call that is not ok, at the stop time, or
/// when the answer area is half full (the runner asks for the rest).
fn serve_steps(
    region: &Region,
    instance: &mut InProcess,
    request: &[u8],
    out: &mut Vec<u8>,
) -> Result<(), Malformed> {
    let mut r = Reader::new(request);
    let (_count, _code) = (r.u32()?, r.u8()?);
    let plan = StepPlan::new(r.f64()?, r.f64()?, r.f64()?);
    let (mut n, mut t, k) = (r.u64()?, r.f64()?, r.u32()?);
    let mut vrs = Vec::new();
    let mut reads = Vec::new();
    for _ in 0..r.u32()? {
        let code = r.u8()?;
        r.u32s_into(&mut vrs)?;
        let m = vrs.len();
        reads.push(match code {
            op::GET_REAL => {
                PlannedRead::Real(vrs.iter().map(|v| RealRef(*v)).collect(), vec![0.0; m])
            }
            op::GET_INTEGER => {
                PlannedRead::Integer(vrs.iter().map(|v| IntegerRef(*v)).collect(), vec![0; m])
            }
            op::GET_BOOLEAN => {
                PlannedRead::Boolean(vrs.iter().map(|v| BooleanRef(*v)).collect(), vec![false; m])
            }
            _ => return Err(Malformed),
        });
    }
    let mut published = 0;
    let mut publish = |out: &Vec<u8>| {
        region.publish(published, &out[published..]);
        published = out.len();
    };
    for _ in 0..k {
        let Some((t_next, h)) = plan.next(n, t) else {
            break;
        };
        let logged = instance.log_count();
        let mut ok = match instance.do_step(t, h, true) {
            Ok(step) => {
                out.put_u8(0);
                out.put_step(&step);
                step == StepResult::Completed
            }
            Err(e) => {
                out.put_error(&e);
                false
            }
        };
        publish(out);
        if ok {
            for read in &mut reads {
                let mark = out.len();
                out.put_u8(0);
                let result = match read {
                    PlannedRead::Real(refs, v) => {
                        instance.get_real(refs, v).map(|()| out.put_f64s(v))
                    }
                    PlannedRead::Integer(refs, v) => {
                        instance.get_integer(refs, v).map(|()| out.put_i32s(v))
                    }
                    PlannedRead::Boolean(refs, v) => {
                        instance.get_boolean(refs, v).map(|()| out.put_bools(v))
                    }
                };
                if let Err(e) = result {
                    out.truncate(mark);
                    out.put_error(&e);
                    ok = false;
                }
                publish(out);
                if !ok {
                    break;
                }
            }
        }
        let new = (instance.log_count() - logged) as usize;
        if new == 0 {
            out.put_u32(0);
        } else {
            let recent = instance.last_messages();
            out.put_messages(&recent[recent.len().saturating_sub(new)..]);
        }
        publish(out);
        if !ok || out.len() > CAPACITY / 2 {
            break;
        }
        n += 1;
        t = t_next;
    }
    Ok(())
}

/// Typed value references from their numbers, into a reused buffer.
fn refs<T>(vrs: &[u32], out: &mut Vec<T>, wrap: fn(u32) -> T) {
    out.clear();
    out.extend(vrs.iter().map(|v| wrap(*v)));
}
