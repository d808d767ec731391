//! The Gauss-Seidel master's plan of which connections a communication step moves, and where
//! (used by master/cs.rs after its first step).

use super::run_state::{Batch, RunState};
use crate::system::RunError;
use crate::system::graph::Link;

/// Which connections a Gauss-Seidel communication step moves after the first one, and where.
///
/// A step moves every connection into a unit just before the unit steps, and every one again
/// at the communication point after (the exchange, which the observers then sample). Most of
/// these moves repeat one made just before: an FMU's outputs change only when it is called
/// with something other than a get (a step or a set; FMI 2.0 section 2.1.7), and the
/// external inputs into a unit at `t` are those the exchange at `t` set. So, with `pos` a
/// unit's position in the step order:
/// - before `u` steps, a connection `s -> u` is moved when `s` stepped before `u` (or is `u`),
///   or when the last exchange set an input of `s` after it moved the connection; the
///   external inputs into `u` are not set again;
/// - at the exchange, a connection `s -> u` with `s` before `u` was moved just before `u`
///   stepped, after `s` stepped, and is moved again only when the exchange sets an input of
///   `s` before it (an external input, or a connection it moves first).
///
/// Every skipped move would have read the value it moved last from an FMU not called since,
/// and set it again: the runs are the same, bit for bit, with fewer calls.
pub(super) struct GaussSeidel {
    /// Per position in the step order: the batches moved before that unit steps.
    before_step: Vec<Vec<Batch>>,
    exchange: Vec<Batch>,
}

impl GaussSeidel {
    pub(super) fn plan(links: &[Link], order: &[usize], has_inputs: &[bool]) -> GaussSeidel {
        let mut pos = vec![0; has_inputs.len()];
        for (p, &u) in order.iter().enumerate() {
            pos[u] = p;
        }
        // The exchange, in propagation order: whether each connection is moved, knowing which
        // units got a set so far (first the external inputs).
        let mut set_so_far = has_inputs.to_vec();
        let mut moved = vec![false; links.len()];
        for (i, l) in links.iter().enumerate() {
            moved[i] = pos[l.from_unit] >= pos[l.to_unit] || set_so_far[l.from_unit];
            set_so_far[l.to_unit] |= moved[i];
        }
        let source_set_after = |i: usize| {
            let s = links[i].from_unit;
            (i + 1..links.len()).any(|j| moved[j] && links[j].to_unit == s)
        };
        let before_step = order
            .iter()
            .map(|&u| {
                let ids: Vec<usize> = (0..links.len())
                    .filter(|&i| links[i].to_unit == u)
                    .filter(|&i| pos[links[i].from_unit] <= pos[u] || source_set_after(i))
                    .collect();
                Batch::group(links, &ids)
            })
            .collect();
        let ids: Vec<usize> = (0..links.len()).filter(|&i| moved[i]).collect();
        GaussSeidel {
            before_step,
            exchange: Batch::group(links, &ids),
        }
    }
}

impl RunState<'_> {
    /// Gauss-Seidel, before the unit at position `p` of the step order steps at `t`: its
    /// inputs and connections, all of them at the first step (`first`), after it only the
    /// connections [`GaussSeidel`] says may have changed since the exchange at `t`.
    pub(super) fn before_gauss_seidel_step(
        &mut self,
        t: f64,
        u: usize,
        p: usize,
        first: bool,
    ) -> Result<(), RunError> {
        if first {
            self.apply_inputs(t, Some(u))?;
            self.propagate(t, Some(u))?;
            return Ok(());
        }
        self.move_planned(t, Some(p))
    }

    /// Gauss-Seidel, at the communication point `t` after every unit stepped: what
    /// [`RunState::exchange_at`] does, without the connections [`GaussSeidel`] says were moved
    /// already.
    pub(super) fn exchange_after_gauss_seidel(&mut self, t: f64) -> Result<(), RunError> {
        self.jumps_applied_at = t;
        self.apply_inputs(t, None)?;
        self.move_planned(t, None)
    }

    /// Moves the batches planned before the step at position `p`, or at the exchange (`None`).
    fn move_planned(&mut self, t: f64, p: Option<usize>) -> Result<(), RunError> {
        let RunState {
            units,
            links,
            link_last,
            gauss_seidel,
            ..
        } = self;
        let batches = match p {
            Some(p) => &mut gauss_seidel.before_step[p],
            None => &mut gauss_seidel.exchange,
        };
        Batch::transfer_all(batches, t, units, links, link_last).map(|_| ())
    }
}
