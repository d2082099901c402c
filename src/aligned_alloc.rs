//! The wasm build's allocator: the standard one (dlmalloc), with every block of
//! [`ALIGNED_FROM_BYTES`] or more aligned to 16 bytes.
//!
//! Why: on wasm32, dlmalloc aligns blocks to 8 bytes only, so an `f64` buffer (the FFT's
//! coefficient and sample rows, the window samples) often starts 8 bytes off a 16-byte
//! boundary, and then one in four of its `v128` loads and stores straddles a 64-byte cache
//! line. Measured in one Chromium page, alternating builds, the steady evaluator ran 3–4 %
//! faster with the large blocks aligned (medians 9 490 and 9 627/s against 9 196 and 9 255/s;
//! its rate against the reference sum 4.39–4.44× against 4.15–4.20×); 64-byte alignment
//! measured the same as 16. Natively the system allocator already aligns to 16 and the code
//! is unchanged.
//!
//! Small blocks keep dlmalloc's own path: an over-aligned request takes its slower `memalign`,
//! and no small block holds a lane buffer (`Lanes` vectors are 16-aligned by their type).
//!
//! Hand-written because the job is one rule on top of the standard allocator; the numbers do
//! not depend on it.

use std::alloc::{GlobalAlloc, Layout, System};

/// Blocks of at least this many bytes are 16-aligned.
const ALIGNED_FROM_BYTES: usize = 256;

/// The alignment of a `v128`.
const V128_BYTES: usize = 16;

struct V128Aligned;

impl V128Aligned {
    /// The layout a block of `layout` is allocated with.
    fn widen(layout: Layout) -> Layout {
        if layout.size() >= ALIGNED_FROM_BYTES && layout.align() < V128_BYTES {
            // A size that was valid at a smaller power-of-two alignment stays valid at 16
            // unless it is within 16 bytes of `isize::MAX`, which no wasm32 block reaches.
            Layout::from_size_align(layout.size(), V128_BYTES).unwrap_or(layout)
        } else {
            layout
        }
    }
}

// SAFETY: every block is allocated and freed by `System` with the same widened layout (a
// pure function of the caller's layout), and a widened layout has the caller's size and at
// least the caller's alignment, so each block satisfies the caller's layout.
unsafe impl GlobalAlloc for V128Aligned {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: `widen` keeps the nonzero size the caller guarantees.
        unsafe { System.alloc(Self::widen(layout)) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as in `alloc`.
        unsafe { System.alloc_zeroed(Self::widen(layout)) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by `System` with `widen(layout)`.
        unsafe { System.dealloc(ptr, Self::widen(layout)) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let old = Self::widen(layout);
        let Ok(new) = Layout::from_size_align(new_size, layout.align()) else {
            return std::ptr::null_mut();
        };
        let new = Self::widen(new);
        if new.align() == old.align() {
            // SAFETY: `ptr` was allocated by `System` with `old`; `System.realloc` keeps
            // `old`'s alignment, which is `new`'s.
            return unsafe { System.realloc(ptr, old, new_size) };
        }
        // The block crosses the threshold: a new block with the new alignment.
        // SAFETY: `new` has the nonzero size the caller guarantees; the copy covers the
        // bytes both blocks hold, and `ptr` was allocated by `System` with `old`.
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

#[global_allocator]
static ALLOCATOR: V128Aligned = V128Aligned;

#[cfg(test)]
mod tests {
    use super::*;

    /// Large buffers start on a 16-byte boundary, through growth as well, and keep their
    /// contents when they cross the threshold.
    #[wasm_bindgen_test::wasm_bindgen_test]
    fn large_buffers_are_v128_aligned_and_keep_their_contents() {
        let mut grown: Vec<f64> = Vec::new();
        for n in 1..2000 {
            grown.push(n as f64);
            if n * 8 >= ALIGNED_FROM_BYTES {
                assert_eq!(grown.as_ptr() as usize % V128_BYTES, 0, "at {n} entries");
            }
        }
        assert!(grown.iter().enumerate().all(|(i, &x)| x == (i + 1) as f64));
        for n in [32, 33, 100, 1024, 4096] {
            let v = vec![0.0f64; n];
            assert_eq!(v.as_ptr() as usize % V128_BYTES, 0, "vec of {n}");
            // A byte buffer, whose own alignment is 1.
            let b = vec![7u8; n * 8];
            assert_eq!(b.as_ptr() as usize % V128_BYTES, 0, "bytes of {n}");
        }
        let mut shrunk: Vec<f64> = (0..64).map(f64::from).collect();
        shrunk.truncate(3);
        shrunk.shrink_to_fit();
        assert_eq!(shrunk, [0.0, 1.0, 2.0]);
    }
}
