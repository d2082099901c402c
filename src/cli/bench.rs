//! The `bench` command: evaluator rates, the default study's wall time, and `--optima`
//! (every optimum of the default search against a much longer reference search).

use super::study::threads_available;
use super::{parse_road, parse_u64, Failure};
use crate::indexes::Constraints;
use crate::objective::Mode;
use crate::response::{Conditions, Evaluator};
use crate::setup::Setup;
use crate::study::{run_native, StudyReport};
use crate::timing::WINDOWS;
use crate::vehicle::{Allocation, Vehicle};
use lexopt::prelude::*;
use std::time::Instant;

/// CPU time of the calling thread (s), where the OS reports it (Linux): a busy machine
/// then does not distort a one-core rate. `None` elsewhere; the rate falls back to wall time.
fn thread_cpu_s() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = text.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

/// Which clock a rate is per second of.
#[derive(Clone, Copy, PartialEq)]
enum Clock {
    /// This thread's CPU time where measurable (a busy machine does not distort it).
    Cpu,
    /// Wall time, as the page can only time its wasm (`bench --wall`, for `scripts/bench-web`'s
    /// like-for-like ratio).
    Wall,
}

/// Calls `f` (which does `per_call` evaluations) for at least `min_s` and returns the
/// evaluations per second of one core, per second of `clock`, the best of [`WINDOWS`]
/// windows ([`crate::timing::best_rates`] says why).
fn rate(clock: Clock, min_s: f64, per_call: usize, f: &mut dyn FnMut()) -> f64 {
    rates(clock, min_s, &mut [(per_call, f)])[0]
}

/// [`rate`] of several calls, their windows taken in turn over `min_s` in all.
fn rates(clock: Clock, min_s: f64, calls: &mut [(usize, &mut dyn FnMut())]) -> Vec<f64> {
    let start = Instant::now();
    let window_s = min_s / (WINDOWS * calls.len()) as f64;
    let cpu = || match clock {
        Clock::Cpu => thread_cpu_s(),
        Clock::Wall => None,
    };
    crate::timing::best_rates(
        WINDOWS,
        window_s,
        calls,
        &|| start.elapsed().as_secs_f64(),
        &cpu,
    )
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "met"
    } else {
        "MISSED"
    }
}

/// Evaluations per second of both evaluators on the default setup (one core), then the
/// default study's wall time on one thread and on all of them.
pub fn bench(args: &[String]) -> Result<(), Failure> {
    // `--optima` has flags of its own, which bench_optima parses as strictly.
    if args.iter().any(|a| a == "--optima") {
        return bench_optima(args);
    }
    let mut quick = false;
    let mut clock = Clock::Cpu;
    let mut p = lexopt::Parser::from_args(args.iter().cloned());
    while let Some(arg) = p.next()? {
        match arg {
            Long("quick") => quick = true,
            Long("wall") => clock = Clock::Wall,
            _ => return Err(Failure::Usage(arg.unexpected().to_string())),
        }
    }
    println!(
        "rates: evaluations per {} second of one core, the best of {WINDOWS} windows, the evaluators' windows taken in turn",
        if clock == Clock::Wall { "wall" } else { "CPU" }
    );
    let v = Vehicle::default();
    let ev = Evaluator::new(&v, &Conditions::default(), &Constraints::default())?;
    let a = Allocation::baseline(&v);
    let setup = Setup::default();
    let generation = crate::response::steady::bench_generation(&setup);
    // The searches rate the objective only (a wheel's maximum is settled only where it can
    // change the violation); reports rate every wheel's maximum. Both are printed; the
    // targets are on what the searches call.
    let (mut reference, mut steady, mut full) = (
        || {
            let _ = ev.plan().evaluate_reference(&v, &a, None);
        },
        || {
            let _ = ev.evaluate_objective(&a);
        },
        || {
            let _ = ev.evaluate(&a);
        },
    );
    let (mut batch, mut batch_full) = (
        || {
            let _ = ev.evaluate_objective_batch(&generation);
        },
        || {
            let _ = ev.evaluate_batch(&generation);
        },
    );
    let n = generation.len();
    let r = rates(
        clock,
        8.0,
        &mut [
            (1, &mut reference),
            (1, &mut steady),
            (1, &mut full),
            (n, &mut batch),
            (n, &mut batch_full),
        ],
    );
    let (reference, steady, full, batch, batch_full) = (r[0], r[1], r[2], r[3], r[4]);
    println!(
        "steady-state evaluate (objective, as a search calls it): {steady:.0} evaluations/s (one core; target ≥ 10000: {}); {:.2}× the reference per-harmonic sum ({reference:.0}/s); every wheel's maximum: {full:.0}/s",
        verdict(steady >= 10_000.0),
        steady / reference
    );
    println!(
        "generation of {} rated at once (objective): {batch:.0} evaluations/s/core (target ≥ 12000: {}); {:.2}× the reference; every wheel's maximum: {batch_full:.0}/s/core",
        generation.len(),
        verdict(batch >= 12_000.0),
        batch / reference
    );
    let time = rate(clock, 2.0, 1, &mut || {
        let _ = ev.simulate(&a, 0);
    });
    println!("time-domain simulate:  {time:.1} simulations/s (one core; target ≥ 100)");
    if quick {
        return Ok(());
    }
    for threads in [1, threads_available()] {
        let t = Instant::now();
        let r = run_native(&setup, threads)?;
        let runs: Vec<&crate::study::Optimum> = r.optima().collect();
        let iters: Vec<String> = runs
            .iter()
            .map(|o| format!("{}:{}", o.name, o.iterations))
            .collect();
        let evaluations: usize = runs.iter().map(|o| o.evaluations).sum();
        println!(
            "default study on {threads} thread(s): {:.2} s (target ≤ 4 s on 2 threads); {evaluations} steady evaluations (budget ≤ 60000), {:.2} s of them at the batch rate per thread; iterations {}",
            t.elapsed().as_secs_f64(),
            evaluations as f64 / batch / threads as f64,
            iters.join(" ")
        );
    }
    // The trade-off front of the default condition (docs/MODEL.md §8b).
    let threads = threads_available();
    let settings = crate::front::FrontSettings::default();
    let t = Instant::now();
    let f = super::front::compute_front(&setup, &settings, threads)?;
    println!(
        "default front ({} points) on {threads} thread(s): {:.2} s (target ≤ 20 s on 2 threads); {} steady evaluations",
        settings.points,
        t.elapsed().as_secs_f64(),
        f.evaluations
    );
    Ok(())
}

/// The road/speed pairs `bench --optima` checks, each in symmetric and free mode.
const OPTIMA_CASES: [(&str, f64); 4] = [
    ("gobi", 50.0),
    ("rough", 30.0),
    ("paved", 70.0),
    ("gravel", 20.0),
];

/// A reference search `factor` times longer than the study of `setup`: `factor` restarts of
/// the paper's full swarm (every restart as long as the paper's single swarm, times the
/// study's search length), no stall tolerance, and a polish budget per variable `factor`/5
/// times the default's.
pub fn reference_setup(setup: &Setup, factor: usize) -> Setup {
    let mut r = setup.clone();
    r.search.method = crate::pso::SearchMethod::Robust;
    r.search.restarts = factor.clamp(crate::pso::RESTARTS.0, crate::pso::RESTARTS.1);
    r.pso.max_iterations = (setup.pso.max_iterations * r.search.restarts).min(100_000);
    r.pso.stall_iterations = (setup.pso.stall_iterations * r.search.restarts).min(100_000);
    r.pso.stall_tolerance = 0.0;
    r.search.polish_evaluations_per_variable =
        (setup.search.polish_evaluations_per_variable * factor.div_ceil(5)).min(10_000);
    r.search.polish_min_step = setup.search.polish_min_step / 10.0;
    // The reference is not held to the study's budget: its length is the point. A longer
    // study gets references as many times longer, so they stay `factor` times its length.
    r.search.length = setup.search.length;
    r.search.budget_evaluations = crate::pso::MAX_STUDY_BUDGET / r.search.length.max(1);
    r.search.structured_starts_every_restart = false;
    r
}

/// The reference study of a case: read back from `dir` if an earlier run saved it there
/// (same tag and factor), otherwise run and, with a `dir`, saved. The reference is the slow
/// part, and it does not change while only the default search is being tuned. With
/// `refresh` a saved reference runs again and each optimum keeps the better of the two
/// ([`merged`]), so a better reference search can only make the references stricter, never lose a
/// best allocation already found.
fn reference_run(
    setup: &Setup,
    factor: usize,
    threads: usize,
    tag: &str,
    dir: Option<&std::path::Path>,
    refresh: bool,
) -> Result<StudyReport, Failure> {
    let path = dir.map(|d| d.join(reference_file(tag, factor, setup.search.length)));
    let saved = match &path {
        Some(p) => read_reference(p)?,
        None => None,
    };
    let saved = match (saved, refresh) {
        (Some(r), false) => return Ok(r),
        (saved, _) => saved,
    };
    let fresh = trimmed(run_native(&reference_setup(setup, factor), threads)?);
    let r = match saved {
        Some(old) => merged(old, fresh),
        None => fresh,
    };
    if let (Some(p), Ok(text)) = (&path, serde_json::to_string_pretty(&r)) {
        if let Some(d) = p.parent() {
            let _ = std::fs::create_dir_all(d);
        }
        if let Err(e) = std::fs::write(p, text) {
            eprintln!("could not save the reference to {}: {e}", p.display());
        }
    }
    Ok(r)
}

/// The reference saved at `path`, if there is one. A saved reference that no longer reads is
/// an error, not a reason to spend another half hour recomputing it silently.
fn read_reference(path: &std::path::Path) -> Result<Option<StudyReport>, Failure> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(None);
    };
    serde_json::from_str::<StudyReport>(&text)
        .map(Some)
        .map_err(|e| {
            Failure::Usage(format!(
                "the saved reference {} does not read as a study report ({e}); delete it to recompute",
                path.display()
            ))
        })
}

/// The file name of a case's reference run: the case, the factor and, beyond 1, the search
/// length of the studies it was run for (a reference is `factor` times that length).
fn reference_file(tag: &str, factor: usize, length: usize) -> String {
    if length > 1 {
        format!("{tag}-x{factor}-l{length}.json")
    } else {
        format!("{tag}-x{factor}.json")
    }
}

/// Two reference reports of one case as one: each single-index optimum the better feasible
/// one of the two (e0 with it), then each fused optimum the one with the lower U under that
/// e0 (its `u` and `value` rated again). The rest of the report is `old`'s.
fn merged(mut old: StudyReport, fresh: StudyReport) -> StudyReport {
    let better = |a: &Option<crate::study::Optimum>, b: &Option<crate::study::Optimum>| match (a, b)
    {
        (Some(a), Some(b)) => crate::pso::better((b.value, b.violation), (a.value, a.violation)),
        (None, Some(_)) => true,
        _ => false,
    };
    for (j, single) in fresh.singles.into_iter().enumerate() {
        if j < old.singles.len() && better(&old.singles[j], &single) {
            old.singles[j] = single;
        }
    }
    let e0 = (0..5).try_fold([0.0; 5], |mut e, j| {
        e[j] = old.singles.get(j)?.as_ref()?.pi[j];
        Some(e)
    });
    old.e0 = e0.or(old.e0);
    let e0 = old.e0.unwrap_or([f64::NAN; 5]);
    for (mine, theirs, w) in [
        (&mut old.equal, fresh.equal, old.weights_equal.w),
        (&mut old.expert, fresh.expert, old.weights_expert.w),
    ] {
        let rated = |o: Option<crate::study::Optimum>| {
            o.map(|mut o| {
                let u = crate::objective::fused(&w, &e0, &o.pi);
                o.u = Some(u);
                o.value = u;
                o
            })
        };
        let a = rated(mine.take());
        let b = rated(theirs);
        *mine = if better(&a, &b) { b } else { a };
    }
    old
}

/// A reference report without what the comparison never reads (the convergence curves and
/// the time histories: 1.5 MB of a case's 1.6), so the references can live in the repository.
fn trimmed(mut r: StudyReport) -> StudyReport {
    for o in r
        .singles
        .iter_mut()
        .chain(std::iter::once(&mut r.equal))
        .chain(std::iter::once(&mut r.expert))
        .flatten()
    {
        o.history.clear();
        o.restart_histories.clear();
    }
    r.responses = crate::study::ResponseSet {
        baseline: None,
        equal: None,
        expert: None,
    };
    r
}

/// Where `bench --optima` keeps its references unless `--reference-dir` says otherwise: the
/// repository's `tests/optima`, where `tests/optima.rs` checks that every saved optimum still
/// rates as saved (a change of the model's numbers would make them stale).
pub const REFERENCE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/optima");

/// Every optimum of the default search (or of one `--length` times as long) against a search
/// at least `factor` times longer still, on four road/speed pairs in symmetric and free mode,
/// and against every other reference saved for the case. e0_j is compared directly; a fused
/// optimum is rated by U under the reference e0 (the best single-index values known), against
/// the reference's own fused optimum. A miss above 0.5 % is flagged.
fn bench_optima(args: &[String]) -> Result<(), Failure> {
    let mut factor = 20usize;
    let mut threads = threads_available();
    let mut only: Option<String> = None;
    let mut refresh = false;
    let mut length = 1usize;
    let mut continued = false;
    let mut reference_dir: Option<std::path::PathBuf> = Some(REFERENCE_DIR.into());
    let mut p = lexopt::Parser::from_args(args.iter().cloned());
    while let Some(arg) = p.next()? {
        match arg {
            Long("optima") => {}
            Long("factor") => {
                factor = parse_u64("--factor", &p.value()?.string()?, super::help::MAX_FACTOR)?
                    .max(1) as usize
            }
            Long("threads") => threads = super::parse_threads(&p.value()?.string()?)?,
            Long("only") => only = Some(p.value()?.string()?),
            Long("reference-dir") => reference_dir = Some(p.value()?.string()?.into()),
            Long("refresh") => refresh = true,
            Long("continued") => continued = true,
            Long("length") => {
                length = parse_u64(
                    "--length",
                    &p.value()?.string()?,
                    crate::pso::SEARCH_LENGTH.1 as u64,
                )? as usize
            }
            _ => return Err(Failure::Usage(arg.unexpected().to_string())),
        }
    }
    // Refused before the table starts, by the validator the studies would meet.
    crate::pso::SearchSettings {
        length,
        ..Default::default()
    }
    .validate()?;
    let mut misses = 0;
    println!(
        "{:<7} {:>5} {:<9} {:<7} {:>12} {:>12} {:>8} {:>8} {:>7}",
        "road", "km/h", "mode", "optimum", "study", "reference", "miss %", "spread%", "× evals"
    );
    for (road, speed) in OPTIMA_CASES {
        for mode in [Mode::Symmetric, Mode::Free] {
            let tag = format!("{road}-{speed}-{mode:?}").to_lowercase();
            if only.as_ref().is_some_and(|o| !tag.contains(o.as_str())) {
                continue;
            }
            let mut setup = Setup::default();
            setup.conditions.road.spectrum = parse_road(road)?;
            setup.conditions.speed_kmh = speed;
            setup.design.mode = mode;
            // The reference follows the study's length (`reference_setup`), so it stays
            // `factor` times longer; it is saved apart from the length-1 references.
            setup.search.length = length;
            let t = Instant::now();
            // Continued: a ×1 study first, then the study at `length` from its optima, as the
            // page's "Search again, longer" runs it (its evaluations are the second study's).
            let study = if continued {
                let mut first = setup.clone();
                first.search.length = 1;
                let (next, _) = run_native(&first, threads)?.continued_setup(&first, length);
                run_native(&next, threads)?
            } else {
                run_native(&setup, threads)?
            };
            let reference = reference_run(
                &setup,
                factor,
                threads,
                &tag,
                reference_dir.as_deref(),
                refresh,
            )?;
            // The study is held to the best allocations known: its own references merged with
            // those saved for the other search lengths (the evaluation ratios stay its own
            // references').
            let mut known = reference.clone();
            if let Some(dir) = reference_dir.as_deref() {
                let (lo, hi) = crate::pso::SEARCH_LENGTH;
                for other in (lo..=hi).filter(|&l| l != length) {
                    if let Some(r) = read_reference(&dir.join(reference_file(&tag, factor, other)))?
                    {
                        known = merged(known, r);
                    }
                }
            }
            let secs = t.elapsed().as_secs_f64();
            let (Some(e0), Some(e0_ref)) = (study.e0, known.e0) else {
                return Err(Failure::Usage("a study ended without e0".into()));
            };
            let evals = |o: Option<&crate::study::Optimum>| o.map_or(0, |o| o.evaluations);
            let mut row = |name: &str, got: f64, best: f64, spread: f64, ratio: f64| {
                let miss = 100.0 * (got - best) / best.abs().max(f64::MIN_POSITIVE);
                let flag = if miss > 0.5 { "  MISS > 0.5 %" } else { "" };
                if miss > 0.5 {
                    misses += 1;
                }
                println!(
                    "{road:<7} {speed:>5} {:<9} {name:<7} {got:>12.6} {best:>12.6} {miss:>8.3} {spread:>8.3} {ratio:>7.1}{flag}",
                    format!("{mode:?}").to_lowercase()
                );
            };
            for j in 0..5 {
                let s = study.singles[j].as_ref();
                let spread = s
                    .and_then(|o| o.certificate.as_ref())
                    .map_or(f64::NAN, |c| c.spread_percent);
                let ratio = evals(reference.singles[j].as_ref()) as f64 / evals(s).max(1) as f64;
                row(
                    &format!("e0_{}", j + 1),
                    e0[j],
                    e0_ref[j].min(e0[j]),
                    spread,
                    ratio,
                );
            }
            for (name, o, o_ref, o_run, w) in [
                (
                    "equal",
                    &study.equal,
                    &known.equal,
                    &reference.equal,
                    study.weights_equal.w,
                ),
                (
                    "expert",
                    &study.expert,
                    &known.expert,
                    &reference.expert,
                    study.weights_expert.w,
                ),
            ] {
                let (Some(o), Some(o_ref), Some(o_run)) = (o, o_ref, o_run) else {
                    continue;
                };
                // Both rated against the best e0 known (the better of the two runs).
                let e0_best: [f64; 5] = std::array::from_fn(|j| e0[j].min(e0_ref[j]));
                let got = crate::objective::fused(&w, &e0_best, &o.pi);
                let best = crate::objective::fused(&w, &e0_best, &o_ref.pi).min(got);
                let spread = o
                    .certificate
                    .as_ref()
                    .map_or(f64::NAN, |c| c.spread_percent);
                let ratio = o_run.evaluations as f64 / o.evaluations.max(1) as f64;
                row(name, got, best, spread, ratio);
            }
            let total = |r: &StudyReport| r.optima().map(|o| o.evaluations).sum::<usize>();
            println!(
                "        study {} evaluations, reference {} ({:.1}×), {secs:.0} s",
                total(&study),
                total(&reference),
                total(&reference) as f64 / total(&study).max(1) as f64
            );
        }
    }
    println!("{misses} optimum(s) missed the reference by more than 0.5 %");
    Ok(())
}
