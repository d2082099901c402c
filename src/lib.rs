//! trackride: stiffness and damping allocation for the road wheels of a multi-axle tracked
//! vehicle, after the multi-index PSO method of the paper in `shared/paper`, with the gaps
//! filled by `shared/SPEC.md`.
//!
//! The physics core is plain Rust with no web dependency; `web` holds the thin wasm bindings.

// Numeric kernels walk several arrays with one index (matrix rows, wheels, harmonics);
// rewriting them as zipped iterators hides the indexing the equations are written in.
#![allow(clippy::needless_range_loop)]

pub mod duty;
pub mod error;
pub mod fft;
pub mod front;
pub mod indexes;
pub mod lanes;
pub mod linalg;
pub mod linear_program;
pub mod model;
pub mod objective;
pub mod pso;
pub mod response;
pub mod ride;
pub mod road;
pub mod setup;
pub mod share;
pub mod study;
pub mod timing;
pub mod travel_polish;
pub mod vehicle;

pub use error::InputError;

#[cfg(target_arch = "wasm32")]
pub mod web;

#[cfg(target_arch = "wasm32")]
mod aligned_alloc;

// The unit tests marked for both suites run in a browser worker, as the integration tests do.
#[cfg(all(test, target_arch = "wasm32"))]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

#[cfg(not(target_arch = "wasm32"))]
pub mod cli;
