//! The integrators against closed forms: decay, oscillator, bouncing ball, time events,
//! termination, an exact root, a refused trial point.

use super::*;

/// x' = A x for a small linear system, with the outputs kept.
struct Linear {
    a: Vec<Vec<f64>>,
    samples: Vec<(f64, Vec<f64>)>,
}

impl OdeSystem for Linear {
    type Error = String;
    fn n_states(&self) -> usize {
        self.a.len()
    }
    fn n_event_indicators(&self) -> usize {
        0
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        for (i, row) in self.a.iter().enumerate() {
            dx[i] = row.iter().zip(x).map(|(a, x)| a * x).sum();
        }
        Ok(())
    }
    fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
        Ok(())
    }
    fn handle_event(&mut self, _t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
        Ok(EventUpdate::default())
    }
    fn output(&mut self, t: f64, x: &[f64]) -> Result<(), String> {
        self.samples.push((t, x.to_vec()));
        Ok(())
    }
}

fn decay() -> Linear {
    Linear {
        a: vec![vec![-1.0]],
        samples: vec![],
    }
}

fn oscillator() -> Linear {
    Linear {
        a: vec![vec![0.0, 1.0], vec![-1.0, 0.0]],
        samples: vec![],
    }
}

fn run(sys: &mut Linear, options: Options, x0: &[f64], t_stop: f64) -> (Vec<f64>, Outcome) {
    let mut x = x0.to_vec();
    let mut integrator = Integrator::new(x.len(), 0, options).unwrap();
    let outcome = integrator
        .integrate(sys, 0.0, &mut x, t_stop, None)
        .unwrap();
    (x, outcome)
}

#[test]
fn dopri5_decay_matches_the_exponential_on_the_whole_grid() {
    let mut sys = decay();
    let mut options = Options::new(Method::Dopri5, 0.01, 1e-10);
    options.atol = vec![1e-12];
    options.max_step = 1.0;
    let (x, outcome) = run(&mut sys, options, &[1.0], 2.0);
    assert!((x[0] - (-2.0f64).exp()).abs() < 1e-9, "x(2) = {}", x[0]);
    assert_eq!(sys.samples.len(), 200);
    // The dense output between steps is 4th-order accurate: tight here too.
    let worst = sys
        .samples
        .iter()
        .map(|(t, x)| (x[0] - (-t).exp()).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-8, "worst dense-output error {worst}");
    assert!((sys.samples.last().unwrap().0 - 2.0).abs() < 1e-12);
    // Far fewer steps than output points: the interpolant, not the step, serves the grid.
    assert!(outcome.accepted_steps < 200, "{outcome:?}");
}

#[test]
fn dopri5_error_follows_the_tolerance() {
    let mut errors = vec![];
    for tol in [1e-4, 1e-6, 1e-8] {
        let mut sys = oscillator();
        let mut options = Options::new(Method::Dopri5, 0.1, tol);
        options.max_step = 10.0;
        let (x, _) = run(&mut sys, options, &[1.0, 0.0], 10.0);
        errors.push((x[0] - 10f64.cos()).abs().max((x[1] + 10f64.sin()).abs()));
    }
    assert!(
        errors[0] < 1e-2 && errors[1] < 1e-4 && errors[2] < 1e-6,
        "{errors:?}"
    );
    assert!(errors[2] < errors[1] && errors[1] < errors[0], "{errors:?}");
}

fn fixed_error(method: Method, h: f64) -> f64 {
    let mut sys = oscillator();
    let (x, _) = run(&mut sys, Options::new(method, h, 1e-6), &[1.0, 0.0], 2.0);
    (x[0] - 2f64.cos()).abs().max((x[1] + 2f64.sin()).abs())
}

#[test]
fn euler_is_first_order_and_rk4_fourth_order() {
    let e1 = fixed_error(Method::Euler, 1e-3);
    let e2 = fixed_error(Method::Euler, 5e-4);
    let ratio = e1 / e2;
    assert!((ratio - 2.0).abs() < 0.1, "Euler ratio {ratio}");
    let r1 = fixed_error(Method::Rk4, 0.02);
    let r2 = fixed_error(Method::Rk4, 0.01);
    let ratio = r1 / r2;
    assert!((ratio - 16.0).abs() < 1.5, "RK4 ratio {ratio}");
    assert!(r2 < 1e-8, "RK4 error {r2}");
}

#[test]
fn fixed_step_outputs_land_on_the_grid() {
    let mut sys = decay();
    let (_, outcome) = run(&mut sys, Options::new(Method::Rk4, 0.1, 1e-6), &[1.0], 1.0);
    assert_eq!(sys.samples.len(), 10);
    for (k, (t, _)) in sys.samples.iter().enumerate() {
        assert!(
            (t - 0.1 * (k + 1) as f64).abs() < 1e-12,
            "sample {k} at {t}"
        );
    }
    assert_eq!(outcome.accepted_steps, 10);
}

/// A ball dropped from height h0, bouncing with restitution e: indicator z = height.
struct Ball {
    g: f64,
    e: f64,
    impacts: Vec<f64>,
    stop_after: usize,
}

impl OdeSystem for Ball {
    type Error = String;
    fn n_states(&self) -> usize {
        2
    }
    fn n_event_indicators(&self) -> usize {
        1
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        dx[0] = x[1];
        dx[1] = -self.g;
        Ok(())
    }
    fn event_indicators(&mut self, _t: f64, x: &[f64], z: &mut [f64]) -> Result<(), String> {
        z[0] = x[0];
        Ok(())
    }
    fn handle_event(&mut self, t: f64, x: &mut [f64]) -> Result<EventUpdate, String> {
        self.impacts.push(t);
        x[0] = 0.0f64.max(x[0]) + 1e-12;
        x[1] *= -self.e;
        Ok(EventUpdate {
            terminate: self.impacts.len() >= self.stop_after,
            next_event_time: None,
        })
    }
    fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
        Ok(())
    }
}

#[test]
fn bouncing_ball_impacts_at_the_closed_form_times() {
    let (g, e, h0) = (9.81, 0.8, 1.0);
    for method in [Method::Dopri5, Method::Rk4] {
        let mut ball = Ball {
            g,
            e,
            impacts: vec![],
            stop_after: 3,
        };
        let mut options = Options::new(method, 0.01, 1e-8);
        options.max_step = 0.05;
        let mut integrator = Integrator::new(2, 1, options).unwrap();
        let mut x = vec![h0, 0.0];
        let outcome = integrator
            .integrate(&mut ball, 0.0, &mut x, 10.0, None)
            .unwrap();
        // First impact after a free fall; then flights of 2 v_k / g with v_k = e^k v_1.
        let t1 = (2.0 * h0 / g).sqrt();
        let v1 = g * t1;
        let t2 = t1 + 2.0 * e * v1 / g;
        let t3 = t2 + 2.0 * e * e * v1 / g;
        assert_eq!(ball.impacts.len(), 3, "{method}");
        for (got, want) in ball.impacts.iter().zip([t1, t2, t3]) {
            assert!(
                (got - want).abs() < 1e-6,
                "{method}: impact at {got}, expected {want}"
            );
        }
        assert!(outcome.terminated);
        assert!((outcome.t_end - t3).abs() < 1e-6);
        assert_eq!(outcome.state_events, 3);
    }
}

/// x' = u with u switching from 1 to -1 at a time event, announced by the system.
struct Switch {
    t_switch: f64,
    u: f64,
    events: Vec<f64>,
}

impl OdeSystem for Switch {
    type Error = String;
    fn n_states(&self) -> usize {
        1
    }
    fn n_event_indicators(&self) -> usize {
        0
    }
    fn derivatives(&mut self, _t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        dx[0] = self.u;
        Ok(())
    }
    fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
        Ok(())
    }
    fn handle_event(&mut self, t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
        self.events.push(t);
        self.u = -1.0;
        Ok(EventUpdate::default())
    }
    fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
        Ok(())
    }
}

#[test]
fn time_events_are_hit_exactly() {
    for method in [Method::Euler, Method::Rk4, Method::Dopri5] {
        let mut sys = Switch {
            t_switch: 0.333,
            u: 1.0,
            events: vec![],
        };
        let mut integrator = Integrator::new(1, 0, Options::new(method, 0.1, 1e-6)).unwrap();
        let mut x = vec![0.0];
        let te = sys.t_switch;
        let outcome = integrator
            .integrate(&mut sys, 0.0, &mut x, 1.0, Some(te))
            .unwrap();
        assert_eq!(sys.events, vec![0.333], "{method}");
        // x(1) = 0.333 - (1 - 0.333), exact for every method (piecewise constant slope).
        assert!((x[0] - (0.333 - 0.667)).abs() < 1e-12, "{method}: {}", x[0]);
        assert_eq!(outcome.time_events, 1);
    }
}

/// Terminates from completedIntegratorStep once x > 0.5 (x' = 1).
struct Leaves;

impl OdeSystem for Leaves {
    type Error = String;
    fn n_states(&self) -> usize {
        1
    }
    fn n_event_indicators(&self) -> usize {
        0
    }
    fn derivatives(&mut self, _t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        dx[0] = 1.0;
        Ok(())
    }
    fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
        Ok(())
    }
    fn step_completed(&mut self, _t: f64, x: &[f64]) -> Result<StepEvent, String> {
        Ok(StepEvent {
            enter_event_mode: false,
            terminate: x[0] > 0.5,
        })
    }
    fn handle_event(&mut self, _t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
        Ok(EventUpdate::default())
    }
    fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
        Ok(())
    }
}

#[test]
fn terminate_stops_cleanly_at_the_step_that_asked() {
    let mut integrator = Integrator::new(1, 0, Options::new(Method::Euler, 0.1, 1e-6)).unwrap();
    let mut x = vec![0.0];
    let outcome = integrator
        .integrate(&mut Leaves, 0.0, &mut x, 5.0, None)
        .unwrap();
    assert!(outcome.terminated);
    assert!((outcome.t_end - 0.6).abs() < 1e-12, "{outcome:?}");
    assert!((x[0] - 0.6).abs() < 1e-12);
}

/// x' = 1 with the indicator z = 0.5 - x, which is exactly zero at the root t = 0.5.
struct Threshold {
    seen: Vec<(f64, f64)>,
}

impl OdeSystem for Threshold {
    type Error = String;
    fn n_states(&self) -> usize {
        1
    }
    fn n_event_indicators(&self) -> usize {
        1
    }
    fn derivatives(&mut self, _t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        dx[0] = 1.0;
        Ok(())
    }
    fn event_indicators(&mut self, _t: f64, x: &[f64], z: &mut [f64]) -> Result<(), String> {
        z[0] = 0.5 - x[0];
        Ok(())
    }
    fn handle_event(&mut self, t: f64, x: &mut [f64]) -> Result<EventUpdate, String> {
        self.seen.push((t, x[0]));
        Ok(EventUpdate {
            terminate: true,
            next_event_time: None,
        })
    }
    fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
        Ok(())
    }
}

#[test]
fn a_state_event_is_reported_just_past_an_exact_root() {
    for method in [Method::Euler, Method::Rk4, Method::Dopri5] {
        let mut sys = Threshold { seen: vec![] };
        let mut integrator = Integrator::new(1, 1, Options::new(method, 0.1, 1e-8)).unwrap();
        let mut x = vec![0.0];
        integrator
            .integrate(&mut sys, 0.0, &mut x, 1.0, None)
            .unwrap();
        assert_eq!(sys.seen.len(), 1, "{method}");
        let (t, x) = sys.seen[0];
        // A model testing x > 0.5 strictly sees the crossing at the located time.
        assert!(
            x > 0.5 && x - 0.5 < 1e-10,
            "{method}: event at t = {t}, x = {x}"
        );
    }
}

/// x' = 1, but the model refuses (a retryable error) any trial point beyond x = 0.3 + 0.01
/// until the integrator has accepted a step past 0.3: a step that is too long is retried.
struct Refuses {
    accepted_until: f64,
    refusals: u32,
}

impl OdeSystem for Refuses {
    type Error = String;
    fn n_states(&self) -> usize {
        1
    }
    fn n_event_indicators(&self) -> usize {
        0
    }
    fn derivatives(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) -> Result<(), String> {
        if x[0] > self.accepted_until + 0.01 {
            self.refusals += 1;
            return Err("discard".into());
        }
        dx[0] = 1.0;
        Ok(())
    }
    fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) -> Result<(), String> {
        Ok(())
    }
    fn step_completed(&mut self, _t: f64, x: &[f64]) -> Result<StepEvent, String> {
        self.accepted_until = x[0];
        Ok(StepEvent::default())
    }
    fn handle_event(&mut self, _t: f64, _x: &mut [f64]) -> Result<EventUpdate, String> {
        Ok(EventUpdate::default())
    }
    fn output(&mut self, _t: f64, _x: &[f64]) -> Result<(), String> {
        Ok(())
    }
    fn is_retryable(error: &String) -> bool {
        error == "discard"
    }
}

#[test]
fn dopri5_retries_a_step_the_model_refused() {
    let mut sys = Refuses {
        accepted_until: 0.0,
        refusals: 0,
    };
    let mut options = Options::new(Method::Dopri5, 0.5, 1e-6);
    options.max_step = 0.5;
    let mut integrator = Integrator::new(1, 0, options).unwrap();
    let mut x = vec![0.0];
    let outcome = integrator
        .integrate(&mut sys, 0.0, &mut x, 1.0, None)
        .unwrap();
    assert!((x[0] - 1.0).abs() < 1e-12);
    assert!(sys.refusals > 0 && outcome.rejected_steps >= sys.refusals as u64 / 6);
    // A fixed-step method cannot shorten its step: the error comes through.
    let mut sys = Refuses {
        accepted_until: 0.0,
        refusals: 0,
    };
    let mut integrator = Integrator::new(1, 0, Options::new(Method::Rk4, 0.5, 1e-6)).unwrap();
    let mut x = vec![0.0];
    assert!(
        integrator
            .integrate(&mut sys, 0.0, &mut x, 1.0, None)
            .is_err()
    );
}

#[test]
fn method_names_parse() {
    assert_eq!("RK4".parse::<Method>().unwrap(), Method::Rk4);
    assert!("cvode".parse::<Method>().unwrap_err().contains("cvode"));
}
