//! The Jacobians of (der(x), y) by (x, u) at a point, column by column: exactly from
//! fmi2GetDirectionalDerivative (one seed per column), or by central finite differences with
//! steps scaled by each variable's nominal; and the steady-state trim by Newton's method.

use nalgebra::{DMatrix, DVector};

use super::Method;
use super::plant::Plant;
use crate::importer::FmiError;

/// The relative step of central differences: the cube root of the machine epsilon balances the
/// truncation error (O(h^2)) against the rounding error (O(eps / h)).
const FD_STEP: f64 = 6.0554544523933395e-6;

/// A, B, C, D at (x, u).
pub(super) struct Matrices {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
}

pub(super) fn matrices(
    plant: &mut Plant,
    x: &[f64],
    u: &[f64],
    method: Method,
) -> Result<Matrices, FmiError> {
    let (n, m, p) = (plant.n_x, plant.inputs.len(), plant.outputs.len());
    let mut out = Matrices {
        a: DMatrix::zeros(n, n),
        b: DMatrix::zeros(n, m),
        c: DMatrix::zeros(p, n),
        d: DMatrix::zeros(p, m),
    };
    let (mut dx, mut y) = (vec![0.0; n], vec![0.0; p]);
    let column = |out: &mut Matrices, j: usize, dx: &[f64], y: &[f64]| {
        if j < n {
            out.a.column_mut(j).copy_from_slice(dx);
            out.c.column_mut(j).copy_from_slice(y);
        } else {
            out.b.column_mut(j - n).copy_from_slice(dx);
            out.d.column_mut(j - n).copy_from_slice(y);
        }
    };
    match method {
        Method::DirectionalDerivatives => {
            // The point once: a directional derivative leaves it unchanged.
            plant.set_point(x, u)?;
            let (mut seed_x, mut seed_u) = (vec![0.0; n], vec![0.0; m]);
            for j in 0..n + m {
                let seed = if j < n {
                    &mut seed_x[j]
                } else {
                    &mut seed_u[j - n]
                };
                *seed = 1.0;
                plant.directional(&seed_x, &seed_u, &mut dx, &mut y)?;
                seed_x.fill(0.0);
                seed_u.fill(0.0);
                column(&mut out, j, &dx, &y);
            }
        }
        Method::FiniteDifferences => {
            let (mut xs, mut us) = (x.to_vec(), u.to_vec());
            let (mut dx_minus, mut y_minus) = (vec![0.0; n], vec![0.0; p]);
            let set = |xs: &mut [f64], us: &mut [f64], j: usize, value: f64| {
                if j < n {
                    xs[j] = value
                } else {
                    us[j - n] = value
                }
            };
            for j in 0..n + m {
                let (v0, nominal) = if j < n {
                    (x[j], plant.state_nominals[j])
                } else {
                    (u[j - n], plant.inputs[j - n].nominal)
                };
                let h = FD_STEP * v0.abs().max(nominal);
                let (plus, minus) = (v0 + h, v0 - h);
                set(&mut xs, &mut us, j, plus);
                plant.evaluate(&xs, &us, &mut dx, &mut y)?;
                set(&mut xs, &mut us, j, minus);
                plant.evaluate(&xs, &us, &mut dx_minus, &mut y_minus)?;
                set(&mut xs, &mut us, j, v0);
                // The width actually stepped (plus - minus is exact in floating point).
                let width = plus - minus;
                for (a, b) in dx.iter_mut().zip(&dx_minus) {
                    *a = (*a - b) / width;
                }
                for (a, b) in y.iter_mut().zip(&y_minus) {
                    *a = (*a - b) / width;
                }
                column(&mut out, j, &dx, &y);
            }
        }
    }
    Ok(out)
}

/// The largest Newton steps before giving up on a steady state.
const NEWTON_STEPS: usize = 50;

/// States where der(x) = 0 for the inputs `u`, from `x0` by Newton's method on A = d der(x)/dx.
/// The step is the least-squares one of the smallest norm (an SVD), so that states nothing
/// depends on (a cart's position) stay where they are; it is halved while it does not reduce
/// the scaled residual. Converged when every |der(x_i)| <= `tol` times the state's nominal
/// (per second).
pub(super) fn steady_state(
    plant: &mut Plant,
    x0: &[f64],
    u: &[f64],
    method: Method,
    tol: f64,
) -> Result<Vec<f64>, String> {
    let fmi = |e: FmiError| format!("while searching the steady state: {e}");
    let n = plant.n_x;
    let nominals = plant.state_nominals.clone();
    let mut x = x0.to_vec();
    let (mut dx, mut y) = (vec![0.0; n], vec![0.0; plant.outputs.len()]);
    let residual = |dx: &[f64]| -> f64 {
        dx.iter()
            .zip(&nominals)
            .map(|(d, n)| (d / n).abs())
            .fold(0.0, f64::max)
    };
    plant.evaluate(&x, u, &mut dx, &mut y).map_err(fmi)?;
    let mut r = residual(&dx);
    for _ in 0..NEWTON_STEPS {
        if r <= tol {
            return Ok(x);
        }
        if !r.is_finite() {
            break;
        }
        let a = matrices(plant, &x, u, method).map_err(fmi)?.a;
        let svd = a.svd(true, true);
        let cutoff = 1e-12 * svd.singular_values.max();
        let step = svd
            .solve(&DVector::from_column_slice(&dx), cutoff)
            .map_err(|e| format!("while searching the steady state: {e}"))?;
        let mut lambda = 1.0;
        loop {
            let trial: Vec<f64> = x
                .iter()
                .zip(step.iter())
                .map(|(x, s)| x - lambda * s)
                .collect();
            plant.evaluate(&trial, u, &mut dx, &mut y).map_err(fmi)?;
            let r_trial = residual(&dx);
            if r_trial < r || lambda < 1e-4 {
                x = trial;
                r = r_trial;
                break;
            }
            lambda *= 0.5;
        }
    }
    if r <= tol {
        return Ok(x);
    }
    plant.evaluate(&x, u, &mut dx, &mut y).map_err(fmi)?;
    let worst = (0..n)
        .max_by(|&i, &j| {
            (dx[i] / nominals[i])
                .abs()
                .total_cmp(&(dx[j] / nominals[j]).abs())
        })
        .unwrap_or(0);
    Err(format!(
        "no steady state found: Newton's method did not converge in {NEWTON_STEPS} steps from the \
         start values; the largest derivative left is der({}) = {:e} at {}; try other start \
         values (--start) or linearise where you are (without --steady-state)",
        plant.state_names[worst],
        dx[worst],
        plant
            .state_names
            .iter()
            .zip(&x)
            .map(|(name, v)| format!("{name} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    ))
}
