//! Best-of-windows rates, shared by `trackride bench` (natively, per CPU second of the thread)
//! and the page's `bench_steady` (in wasm, per wall second of `Date.now`). Only the clocks
//! differ, so they are passed in.

/// Windows each rate is measured over, natively (`trackride bench`) and in wasm
/// (`bench_steady`) alike, so that neither side has more chances at a fast spell.
pub const WINDOWS: usize = 8;

/// Calls per second of each `(calls_per_invocation, f)`: each `f` runs once to warm up, then
/// `windows` rounds give every `f` in turn (call 1, call 2, …, call 1, …) a window of at least
/// `window_s` wall seconds, and each keeps its best window. On a shared virtual machine one
/// window can run a third slower than the next from work the clocks do not see (other guests,
/// cache and memory traffic): the best window is the figure the code itself sets, and taking
/// the windows in turn lets a slow spell fall on all of them alike, so their ratios hold.
///
/// `wall_s` is a wall clock (s). `cpu_s` is the thread's CPU clock (s) where the platform has
/// one; a window's rate is then per CPU second, so a busy machine does not distort a one-core
/// rate. Without it (`None`) the rate is per wall second.
pub fn best_rates(
    windows: usize,
    window_s: f64,
    calls: &mut [(usize, &mut dyn FnMut())],
    wall_s: &dyn Fn() -> f64,
    cpu_s: &dyn Fn() -> Option<f64>,
) -> Vec<f64> {
    for (_, f) in calls.iter_mut() {
        f();
    }
    let mut best = vec![0.0f64; calls.len()];
    for _ in 0..windows.max(1) {
        for ((per_call, f), b) in calls.iter_mut().zip(&mut best) {
            let (t, c) = (wall_s(), cpu_s());
            let mut n = 0usize;
            while wall_s() - t < window_s || n == 0 {
                f();
                n += *per_call;
            }
            let secs = match (c, cpu_s()) {
                (Some(a), Some(b)) if b > a => b - a,
                _ => wall_s() - t,
            };
            *b = b.max(n as f64 / secs);
        }
    }
    best
}
