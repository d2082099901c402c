//! Pieces shared by several test crates. Each crate uses only some of them.
#![allow(dead_code, unused_macros)]

use std::sync::OnceLock;
use trackride::setup::Setup;
use trackride::study::{run_serial, StudyReport};

/// A test case for both suites: `#[test]` natively, `#[wasm_bindgen_test]` in the browser.
macro_rules! case {
    ($(#[$m:meta])* fn $name:ident() $body:block) => {
        $(#[$m])*
        #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
        #[cfg_attr(not(target_arch = "wasm32"), test)]
        fn $name() $body
    };
}

/// A setup small enough to study in a test: particles 4, iterations 3, one sweep speed.
pub fn tiny_setup() -> Setup {
    let mut s = Setup::default();
    s.pso.particles = 4;
    s.pso.max_iterations = 3;
    s.conditions.road.harmonics = 40;
    s.conditions.min_window_s = 5.0;
    s.study.sweep = true;
    s.study.sweep_speeds_kmh = vec![40.0];
    s.study.history_points = 20;
    s
}

/// The study of [`tiny_setup`] (complete, with Table 3 and a four-road sweep), run once per
/// test binary.
pub fn tiny_report() -> &'static StudyReport {
    static REPORT: OnceLock<StudyReport> = OnceLock::new();
    REPORT.get_or_init(|| run_serial(&tiny_setup()).expect("the tiny study runs"))
}

/// Relative difference of `a` from `b` (a zero `b` counts as 1e-300).
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// Up to `n` generations of ask then tell with a local objective returning
/// `(value, violation)`; returns how many ran (fewer if the swarm stopped). The study and
/// front drivers do the same ask/tell with their jobs; tests drive a swarm with this.
pub fn run_chunk(
    swarm: &mut trackride::pso::Swarm,
    n: usize,
    mut f: impl FnMut(&[f64]) -> (f64, f64),
) -> usize {
    let mut done = 0;
    while done < n && !swarm.is_done() {
        let results: Vec<(f64, f64)> = swarm.ask().iter().map(|x| f(x)).collect();
        if swarm.tell(&results).is_err() {
            break;
        }
        done += 1;
    }
    done
}

/// Runs the `trackride` binary with `args` as a user would; returns its exit code (-1 when
/// killed by a signal), stdout and stderr.
#[cfg(not(target_arch = "wasm32"))]
pub fn trackride(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_trackride"))
        .args(args)
        .output()
        .expect("the trackride binary runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Runs `f` on its own thread and gives up after `limit`: a hang becomes a test failure
/// instead of a frozen suite. (The thread is left behind; the failing test ends the binary's
/// interest in it.)
#[cfg(not(target_arch = "wasm32"))]
pub fn within<T: Send + 'static>(
    limit: std::time::Duration,
    what: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("{what} did not return within {limit:?}"))
}

/// Seed of the property tests' case generator (set it as `rng_seed` in each
/// `ProptestConfig`). Fixed by default, so every run, CI's included, draws the same cases
/// and a failure comes back with the same command. `PROPTEST_RNG_SEED=<u64>` picks another
/// fixed seed; `PROPTEST_RNG_SEED=random` draws a fresh one and prints it (cargo shows it
/// with a failing test's output), so that run can be repeated with `PROPTEST_RNG_SEED=<it>`.
#[cfg(not(target_arch = "wasm32"))]
pub fn proptest_seed() -> proptest::test_runner::RngSeed {
    use proptest::test_runner::RngSeed;
    use std::hash::{BuildHasher, Hasher};
    match std::env::var("PROPTEST_RNG_SEED") {
        Err(_) => RngSeed::Fixed(PROPTEST_DEFAULT_SEED),
        Ok(v) if v.eq_ignore_ascii_case("random") => {
            // RandomState's keys come from the OS's random source, fresh per process.
            let seed = std::collections::hash_map::RandomState::new()
                .build_hasher()
                .finish();
            eprintln!("property-test cases from PROPTEST_RNG_SEED={seed}");
            RngSeed::Fixed(seed)
        }
        Ok(v) => RngSeed::Fixed(v.trim().parse().unwrap_or_else(|_| {
            panic!("PROPTEST_RNG_SEED must be a whole number (u64) or `random`, got {v:?}")
        })),
    }
}

/// The property tests' seed when `PROPTEST_RNG_SEED` is not set.
#[cfg(not(target_arch = "wasm32"))]
pub const PROPTEST_DEFAULT_SEED: u64 = 20_261_215;

/// A study pumped as the page's workers pump it: every particle job's output goes through
/// the wire form (`encode_output`, then `decode_output`), the others as they are. Returns the
/// report and how many outputs went through the wire.
pub fn study_through_the_wire(setup: &Setup) -> (StudyReport, usize) {
    use trackride::study::{decode_output, encode_output, JobRunner, StudyDriver};
    let mut driver = StudyDriver::new(setup).unwrap();
    let mut runner = JobRunner::new();
    let mut wired = 0;
    while !driver.is_finished() {
        let jobs = driver.next_jobs(3);
        assert!(!jobs.is_empty(), "the study stalled");
        for job in jobs {
            let out = runner.run(setup, &job).unwrap();
            let out = match encode_output(&out) {
                Some(wire) => {
                    wired += 1;
                    decode_output(&wire).unwrap()
                }
                None => out,
            };
            driver.complete(job.id, out).unwrap();
        }
    }
    (driver.report(), wired)
}
