//! One Dormand-Prince 5(4) kernel for both integrators of the workspace: the FMUs' `fmi2DoStep`
//! (`fmu::cosim`) and the runner's ModelExchange integrator (`runner::solve`). The two drivers
//! stay separate and small; what they share is here, once:
//!
//! - [`tableau`]: the coefficients (Hairer, Norsett, Wanner, "Solving ODEs I", Table II.5.2, II.6).
//! - [`DormandPrince`]: the stages, the error norm, the starting step, the step-size control and
//!   first-same-as-last, over a right-hand side that may fail ([`RhsError`]: a model may refuse a
//!   trial point, and the step is retried shorter).
//! - [`DenseStep`]: an accepted step with its continuous extension (also the cubic Hermite one
//!   of the runner's fixed-step methods).
//! - [`roots`]: the crossing test of FMI 2.0 section 3.1 and the location of the first crossing
//!   and of a predicate's change on a step.
//!
//! Two choices, made once for both drivers:
//! - Crossing test: an indicator has crossed when it changes *domain*, the domains being z > 0
//!   and z <= 0 (FMI 2.0 section 3.1, "from z_j > 0 to z_j <= 0 or vice versa"). An indicator
//!   that is exactly 0 before a step is in the z <= 0 domain: going positive is a crossing,
//!   going negative is not.
//! - Step control: the elementary (I) controller h_new = h 0.9 err^(-1/5) limited to
//!   [0.2, 5] h, no increase right after a rejection. It keeps no memory beyond the proposed
//!   step, which the FMU state (fmi2GetFMUstate) saves, so a restored FMU steps bit for bit as
//!   the one its state was taken from.
#![forbid(unsafe_code)]

mod kernel;
pub mod roots;
pub mod tableau;

pub use kernel::{DenseStep, DormandPrince, RhsError, Stats, StepError};
pub use roots::{crossed, locate_change, locate_first_crossing};
