//! Event indicators on a step: the crossing test and the location of the first crossing, and
//! the bisection of a predicate's change (a validity check without an indicator).

/// Whether an event indicator changed its domain between two values. FMI 2.0 section 3.1: a
/// state event happens when z_j changes "from z_j > 0 to z_j <= 0 or vice versa"; the two
/// domains are z > 0 and z <= 0, so a value of exactly 0 belongs to the second one.
#[inline]
pub fn crossed(before: f64, after: f64) -> bool {
    (before > 0.0) != (after > 0.0)
}

/// Locates the earliest domain change of any indicator in `(ta, tb]`, given the indicators
/// `za` at `ta` (none crossed) and `zb` at `tb` (some crossed, see [`crossed`]); `g(t, z)`
/// writes the indicators at `t` (on the dense output). The Illinois variant of regula falsi on
/// the indicator whose secant root comes first, bracketing on all of them, with a bisection
/// whenever the secant point falls at the bracket's ends. Returns the final bracket `(a, b)`
/// with `b - a <= tol(b)` (or as small as floating point allows, or after `max_iterations`
/// trial points): no indicator has crossed at `a`, one has at `b`. On return `za` and `zb`
/// hold the indicators at `a` and `b`; `zm` is a work buffer of the same length.
#[allow(clippy::too_many_arguments)]
pub fn locate_first_crossing<E>(
    mut g: impl FnMut(f64, &mut [f64]) -> Result<(), E>,
    ta: f64,
    za: &mut [f64],
    tb: f64,
    zb: &mut [f64],
    zm: &mut [f64],
    tol: impl Fn(f64) -> f64,
    max_iterations: u32,
) -> Result<(f64, f64), E> {
    let (mut ta, mut tb) = (ta, tb);
    // Weights of the Illinois modification, per side.
    let (mut wa, mut wb) = (1.0, 1.0);
    let mut last_side = 0i8;
    let mut iterations = 0;
    while tb - ta > tol(tb) && iterations < max_iterations {
        iterations += 1;
        // The earliest secant root among the indicators that change in [ta, tb].
        let mut t_try = f64::INFINITY;
        for (&a, &b) in za.iter().zip(zb.iter()) {
            if crossed(a, b) {
                let (a, b) = (wa * a, wb * b);
                let tj = if a != b {
                    ta + (tb - ta) * a / (a - b)
                } else {
                    0.5 * (ta + tb)
                };
                t_try = t_try.min(tj);
            }
        }
        // Keep the trial strictly inside the bracket; fall back to bisection.
        let margin = 1e-4 * (tb - ta);
        if !t_try.is_finite() || t_try <= ta + margin || t_try >= tb - margin {
            t_try = 0.5 * (ta + tb);
        }
        if t_try <= ta || t_try >= tb {
            break; // no float strictly between ta and tb
        }
        g(t_try, zm)?;
        if za.iter().zip(zm.iter()).any(|(&a, &m)| crossed(a, m)) {
            tb = t_try;
            zb.copy_from_slice(zm);
            if last_side == 1 {
                wa *= 0.5;
            } else {
                wa = 1.0;
            }
            wb = 1.0;
            last_side = 1;
        } else {
            ta = t_try;
            za.copy_from_slice(zm);
            if last_side == -1 {
                wb *= 0.5;
            } else {
                wb = 1.0;
            }
            wa = 1.0;
            last_side = -1;
        }
    }
    Ok((ta, tb))
}

/// Bisection for the first `t` in `[t_lo, t_hi]` where `pred` becomes true, given it is false at
/// `t_lo` and true at `t_hi`. Returns `(a, b)` with `pred(a) = false`, `pred(b) = true`,
/// `b - a <= tol` (or as small as floating point allows).
pub fn locate_change<P: FnMut(f64) -> bool>(
    mut pred: P,
    t_lo: f64,
    t_hi: f64,
    tol: f64,
) -> (f64, f64) {
    let (mut a, mut b) = (t_lo, t_hi);
    while b - a > tol {
        let mid = 0.5 * (a + b);
        if mid <= a || mid >= b {
            break;
        }
        if pred(mid) {
            b = mid;
        } else {
            a = mid;
        }
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn locate(g: impl Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> (f64, f64) {
        let (mut za, mut zb, mut zm) = ([g(a)], [g(b)], [0.0]);
        let (a, b) = locate_first_crossing(
            |t, z: &mut [f64]| {
                z[0] = g(t);
                Ok::<(), ()>(())
            },
            a,
            &mut za,
            b,
            &mut zb,
            &mut zm,
            |_| tol,
            400,
        )
        .unwrap();
        assert_eq!((za[0], zb[0]), (g(a), g(b)));
        (a, b)
    }

    #[test]
    fn root_is_located_to_1e_12() {
        // sin crosses zero at pi.
        let g = |t: f64| t.sin();
        let (a, b) = locate(g, 3.0, 3.5, 1e-12);
        assert!(b - a <= 1e-12);
        assert!(
            a <= std::f64::consts::PI && std::f64::consts::PI <= b + 1e-15,
            "{a} {b}"
        );
        assert!(!crossed(g(3.0), g(a)) && crossed(g(3.0), g(b)));
        // A badly scaled function still converges (bisection fallback).
        let h = |t: f64| (t - 0.3).powi(3) * 1e6 + 1e-9 * (t - 0.3);
        let (a, b) = locate(h, 0.0, 1.0, 1e-12);
        assert!(b - a <= 1e-12 && (a - 0.3).abs() < 1e-11, "{a} {b}");
    }

    #[test]
    fn the_earliest_of_several_indicators_is_found() {
        // z0 crosses at 0.7, z1 at 0.4: the bracket closes on 0.4.
        let g = |t: f64, z: &mut [f64]| {
            z[0] = 0.7 - t;
            z[1] = (t - 0.4) * (t + 3.0);
            Ok::<(), ()>(())
        };
        let (mut za, mut zb, mut zm) = ([0.0; 2], [0.0; 2], [0.0; 2]);
        g(0.0, &mut za).unwrap();
        g(1.0, &mut zb).unwrap();
        let (a, b) =
            locate_first_crossing(g, 0.0, &mut za, 1.0, &mut zb, &mut zm, |_| 1e-13, 200).unwrap();
        assert!(a < 0.4 && 0.4 <= b && b - a <= 1e-13, "{a} {b}");
        assert!(!crossed(za[0], zb[0]) && crossed(za[1], zb[1]));
    }

    #[test]
    fn zero_is_in_the_non_positive_domain() {
        // FMI 2.0 section 3.1: the domains are z > 0 and z <= 0.
        assert!(crossed(1.0, 0.0) && crossed(0.0, 1.0) && crossed(-1.0, 1e-300));
        assert!(!crossed(0.0, -1.0) && !crossed(-1.0, 0.0) && !crossed(0.0, 0.0));
    }

    #[test]
    fn an_error_of_the_indicators_comes_through() {
        let (mut za, mut zb, mut zm) = ([1.0], [-1.0], [0.0]);
        let r = locate_first_crossing(
            |_, _: &mut [f64]| Err("refused"),
            0.0,
            &mut za,
            1.0,
            &mut zb,
            &mut zm,
            |_| 1e-12,
            100,
        );
        assert_eq!(r, Err("refused"));
    }

    #[test]
    fn change_of_predicate_is_bisected() {
        let (a, b) = locate_change(|t| t * t > 2.0, 1.0, 2.0, 1e-12);
        assert!(b - a <= 1e-12 && a < 2f64.sqrt() && 2f64.sqrt() <= b);
    }
}
