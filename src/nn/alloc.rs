//! The process's allocator: the system one, except that every allocation from 4 KiB to
//! 16 MiB starts on a 64-byte boundary, the width of a cache line and of an AVX-512 vector.
//!
//! # Why
//! The products and layer norm read and write whole 16-lane vectors along rows. With the
//! system allocator's 16-byte alignment, three buffers in four start mid-line, so every
//! vector access straddles two cache lines. Measured on this VM's cores (Sapphire Rapids
//! class), `128x128x128` with the weights off by 16 bytes took 76.7k cycles against 65.0k
//! aligned. HalfCheetah-v2 training ran 1.13x faster with this allocator (see
//! `docs/performance.md`). The networks' buffers are plain `Vec<f32>` everywhere: parameters,
//! checkpointed state, workspaces and batches. So alignment is given in this one place,
//! not through a custom vector type at every one of those sites. Every weight matrix of a
//! 2x128 or 2x64 layer starts a multiple of 16 floats into its parameter vector, so it
//! inherits the alignment.
//!
//! Results do not depend on alignment: no kernel changes its order of operations with it.
//! The golden runs pin this: their snapshots were recorded with the system allocator.
//!
//! The bounds: smaller allocations (strings, small vectors) gain nothing and would pay for
//! the aligned path. Larger ones are replay memories. Those are gathered row by row and
//! reserved whole (`ReplayMemory::new`), so they should stay lazily mapped by the system
//! allocator, growing in place by `mremap` if a reservation was refused, instead of being
//! touched by the memset an aligned zeroed allocation needs or copied by an aligned move.
use std::alloc::{GlobalAlloc, Layout, System};

/// Allocations of at least this many bytes are cache-line aligned...
const MIN_ALIGNED: usize = 4 << 10;
/// ...up to this many.
const MAX_ALIGNED: usize = 16 << 20;
/// A cache line and an AVX-512 vector.
const LINE: usize = 64;

/// The system allocator with 64-byte alignment for allocations from 4 KiB to 16 MiB.
pub struct CacheLineAligned;

/// The layout actually requested from the system for `layout`. It depends only on the
/// size and alignment, so `dealloc` and `realloc` recompute the same one.
fn system_layout(layout: Layout) -> Layout {
    if (MIN_ALIGNED..=MAX_ALIGNED).contains(&layout.size()) && layout.align() < LINE {
        // A power of two; the size is far below isize::MAX, so this cannot fail.
        Layout::from_size_align(layout.size(), LINE).unwrap_or(layout)
    } else {
        layout
    }
}

// SAFETY: every method forwards to `System` with `system_layout(layout)`, which has the same
// size and at least the alignment asked for. A block is always freed or resized under the
// layout it was allocated with, because `system_layout` is a function of size and
// alignment alone. `realloc` moves the block by hand when the old and new sizes fall on
// different sides of a bound, because `System.realloc` cannot change the alignment.
unsafe impl GlobalAlloc for CacheLineAligned {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller's contract (non-zero size), unchanged by `system_layout`.
        unsafe { System.alloc(system_layout(layout)) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as `alloc`.
        unsafe { System.alloc_zeroed(system_layout(layout)) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc*`/`realloc` with this layout, hence from `System`
        // with `system_layout(layout)`.
        unsafe { System.dealloc(ptr, system_layout(layout)) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = system_layout(layout);
        let Ok(asked) = Layout::from_size_align(new_size, layout.align()) else {
            return std::ptr::null_mut();
        };
        let new = system_layout(asked);
        if new.align() == old.align() {
            // SAFETY: `ptr` is a `System` block of layout `old`; same alignment after.
            return unsafe { System.realloc(ptr, old, new_size) };
        }
        // SAFETY: `new` has a non-zero size (the caller's contract); the copy stays inside
        // both blocks; `ptr` is freed under the layout it was allocated with.
        unsafe {
            let moved = System.alloc(new);
            if !moved.is_null() {
                std::ptr::copy_nonoverlapping(ptr, moved, layout.size().min(new_size));
                System.dealloc(ptr, old);
            }
            moved
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn network_sized_buffers_start_on_a_cache_line() {
        for len in [1024usize, 16 * 1024, 128 * 128, 1 << 20] {
            let v = vec![0.0f32; len];
            assert_eq!(v.as_ptr() as usize % super::LINE, 0, "{len} floats");
            let mut grown: Vec<f32> = Vec::with_capacity(8);
            grown.extend(std::iter::repeat_n(1.0, len));
            assert_eq!(grown.as_ptr() as usize % super::LINE, 0, "grown to {len}");
            assert!(grown.iter().all(|&x| x == 1.0));
        }
    }
}
