//! The library's allocator: every allocation of this library on cache lines of its own.
//!
//! An importer that steps instances on several threads (the runner's `--jobs`, any parallel
//! master) writes each instance's memory from one core. Allocated with the plain C allocator,
//! the small vectors of two instances stepped on different cores share cache lines: the
//! allocator hands out freed chunks last in, first out, so the integrator vectors of the first
//! instances, allocated when they are initialized, land in the gaps left between the blocks
//! of the last ones. Two cores writing one line at every step take turns owning it (false
//! sharing): on W4's hundred instances, half of them stepped much slower on two threads than
//! on one, for minutes at a time (BENCHMARKS.md, "2026-12-23, false sharing"). Every allocation
//! here starts on a 128-byte boundary and is rounded up to a multiple of 128 bytes (a pair of
//! 64-byte lines: the adjacent-line prefetcher fetches them in pairs), so no other allocation
//! touches its lines. The cost: some bytes per allocation (made when an instance is created or
//! its state saved, never while it steps), and an instance's memory spread over more lines.
//!
//! Any program that links this crate (the cdylib the FMUs carry, the benchmark's in-process
//! limit, the tests) allocates through it. It counts the calls per thread ([`calls`]): the
//! tests check with it that stepping allocates nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The alignment and size granule of every allocation [bytes].
const LINES: usize = 128;

/// The system allocator with every layout raised to whole [`LINES`].
pub struct OwnLines;

#[global_allocator]
static ALLOCATOR: OwnLines = OwnLines;

thread_local! {
    static CALLS: Cell<u64> = const { Cell::new(0) };
}

/// The allocations, reallocations and frees made so far on the calling thread.
pub fn calls() -> u64 {
    CALLS.with(Cell::get)
}

fn count() {
    // `try_with`: nothing to count while the thread is being torn down. A const-initialised
    // Cell without destructor: touching it never allocates.
    let _ = CALLS.try_with(|c| c.set(c.get() + 1));
}

/// `layout` aligned to [`LINES`] and its size rounded up to a multiple of them; None if that
/// overflows (the allocation then fails as too large).
fn on_own_lines(layout: Layout) -> Option<Layout> {
    Some(layout.align_to(LINES).ok()?.pad_to_align())
}

// SAFETY (the impl): each method hands System the caller's layout raised by `on_own_lines`,
// which keeps a non-zero size non-zero and only grows size and alignment, so what System
// returns satisfies the caller's layout; `dealloc` and `realloc` recompute the same raised
// layout from the layout the caller allocated with (GlobalAlloc's contract), so System frees
// and resizes with the layout it allocated with.
unsafe impl GlobalAlloc for OwnLines {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        match on_own_lines(layout) {
            // SAFETY: a layout of non-zero size (the caller's contract, kept by the raise).
            Some(raised) => unsafe { System.alloc(raised) },
            None => std::ptr::null_mut(),
        }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        match on_own_lines(layout) {
            // SAFETY: as in `alloc`.
            Some(raised) => unsafe { System.alloc_zeroed(raised) },
            None => std::ptr::null_mut(),
        }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count();
        // `ptr` came from `alloc` with this `layout`, whose raise succeeded then.
        if let Some(raised) = on_own_lines(layout) {
            // SAFETY: `ptr` was allocated by System with `raised` (see the impl's comment).
            unsafe { System.dealloc(ptr, raised) }
        }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        let raised = on_own_lines(layout);
        let grown = Layout::from_size_align(new_size, layout.align())
            .ok()
            .and_then(on_own_lines);
        match (raised, grown) {
            // SAFETY: `ptr` was allocated by System with `raised`; `grown` has its alignment
            // and a non-zero size (new_size is non-zero by the caller's contract).
            (Some(raised), Some(grown)) => unsafe { System.realloc(ptr, raised, grown.size()) },
            _ => std::ptr::null_mut(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn allocations_of_this_library_start_and_end_on_line_pairs() {
        // Small vectors as the integrator keeps them, made one after the other and some freed
        // in between (the pattern that interleaved two instances' vectors before).
        let mut kept = Vec::new();
        for n in [1usize, 2, 3, 7, 14, 33] {
            let gap = vec![0.0f64; n];
            kept.push(vec![0.0f64; n]);
            drop(gap);
        }
        let mut spans: Vec<(usize, usize)> = kept
            .iter()
            .map(|v| (v.as_ptr() as usize, v.as_ptr() as usize + v.len() * 8))
            .collect();
        spans.sort();
        for &(start, _) in &spans {
            assert_eq!(start % LINES, 0, "an allocation starts inside a line pair");
        }
        for pair in spans.windows(2) {
            let (end, next) = (pair[0].1, pair[1].0);
            assert!(
                end.div_ceil(LINES) * LINES <= next,
                "two allocations share a line pair: {end:#x} and {next:#x}"
            );
        }
        // Growing keeps the alignment, and is counted.
        let before = calls();
        let mut v: Vec<u8> = Vec::with_capacity(3);
        v.extend(0..200);
        assert!(calls() >= before + 2);
        assert_eq!(v.as_ptr() as usize % LINES, 0);
        assert_eq!(v.iter().map(|&x| x as u32).sum::<u32>(), (0..200).sum());
    }

    #[test]
    fn a_layout_too_large_to_raise_fails_instead_of_wrapping() {
        let huge = Layout::from_size_align(isize::MAX as usize - 8, 8).unwrap();
        assert!(on_own_lines(huge).is_none());
        let small = Layout::from_size_align(24, 8).unwrap();
        let raised = on_own_lines(small).unwrap();
        assert_eq!((raised.size(), raised.align()), (128, 128));
    }
}
