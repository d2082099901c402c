//! The optimiser and the study on the paper's case, at a small budget. Runs in both suites.

// Index loops mirror the per-index definitions of Table 3.
#![allow(clippy::needless_range_loop)]

#[cfg(target_arch = "wasm32")]
wasm_bindgen_test::wasm_bindgen_test_configure!(run_in_dedicated_worker);

use trackride::objective::{fused, normalise, Design, Mode, Weights, PAPER_EXPERTS};
use trackride::pso::SearchMethod;
use trackride::response::Evaluator;
use trackride::setup::Setup;
use trackride::study::{
    run_serial, Continuation, JobRunner, Phase, RunName, StudyDriver, StudyReport, Table3,
};
use trackride::vehicle::Vehicle;

#[macro_use]
mod common;

fn small_study(mode: Mode, seed: u64) -> StudyReport {
    let mut s = Setup::default();
    s.pso.particles = 12;
    s.pso.max_iterations = 25;
    s.design.mode = mode;
    s.conditions.seed = seed;
    run_serial(&s).unwrap()
}

case! {
    fn fused_optima_beat_the_baseline_and_respect_every_single_index_optimum() {
        for (mode, seed) in [(Mode::Symmetric, 1), (Mode::Free, 2), (Mode::Uniform, 3)] {
            let r = small_study(mode, seed);
            assert!(r.complete && !r.cancelled);
            let e0 = r.e0.unwrap();
            for o in [r.equal.as_ref().unwrap(), r.expert.as_ref().unwrap()] {
                assert!(o.violation <= 0.0, "{mode:?} {}: infeasible optimum", o.name);
                let base_u = if o.name == RunName::Equal { r.baseline.u_equal } else { r.baseline.u_expert };
                assert!(o.u.unwrap() < base_u.unwrap(), "{mode:?} {}: U {} not below the baseline's {:?}", o.name, o.u.unwrap(), base_u);
                for j in 0..5 {
                    assert!(o.pi[j] >= e0[j], "{mode:?} {} PI{} = {} below e0 = {}", o.name, j + 1, o.pi[j], e0[j]);
                }
                // U recomputed from the reported indexes: the objective really is Eq. 20.
                let w = if o.name == RunName::Equal { r.weights_equal.w } else { r.weights_expert.w };
                assert_eq!(o.u.unwrap(), fused(&w, &e0, &o.pi));
            }
            assert_eq!(r.check_passed, Some(true));
            for rep in &r.repairs {
                assert!(rep.e0_after.unwrap() <= rep.beaten_by, "a repair must reach the better point");
            }
            for (j, s) in r.singles.iter().enumerate() {
                let s = s.as_ref().unwrap();
                assert_eq!(s.value, e0[j]);
                assert_eq!(s.pi[j], e0[j]);
                assert!(s.violation <= 0.0);
                assert!(s.history.windows(2).all(|h| h[1] <= h[0]), "a best-so-far curve never rises");
            }
        }
    }
}

case! {
    fn optima_are_reproduced_by_an_independent_evaluation() {
        let r = small_study(Mode::Symmetric, 5);
        let s = &r.setup;
        let ev = Evaluator::new(&s.vehicle, &s.conditions, &s.constraints).unwrap();
        for o in [r.equal.as_ref().unwrap(), r.expert.as_ref().unwrap()] {
            let a = trackride::vehicle::Allocation { ks_n_per_m: o.ks.clone(), cs_ns_per_m: o.cs.clone() };
            assert_eq!(ev.evaluate(&a).unwrap().pi, o.pi);
            // Symmetric: left and right wheels of an axle carry the same ks and cs.
            for i in 0..6 {
                assert_eq!(o.ks[i], o.ks[i + 6]);
                assert_eq!(o.cs[i], o.cs[i + 6]);
            }
            for i in 0..12 {
                assert!((8.16e4..=3.39e5).contains(&o.ks[i]) && (4.08e3..=1.65e5).contains(&o.cs[i]));
            }
        }
    }
}

case! {
    fn table3_differences_and_ratios_follow_from_its_values() {
        let r = small_study(Mode::Symmetric, 1);
        let t = r.table3.unwrap();
        for j in 0..5 {
            assert_eq!(t.initial[j], r.baseline.pi[j]);
            assert_eq!(t.equal[j], r.equal.as_ref().unwrap().pi[j]);
            assert_eq!(t.expert[j], r.expert.as_ref().unwrap().pi[j]);
            assert!((t.equal_difference[j] - (t.initial[j] - t.equal[j])).abs() <= 1e-15 * t.initial[j]);
            assert!((t.equal_reduction[j] * t.initial[j] - t.equal_difference[j]).abs() <= 1e-12 * t.initial[j]);
            assert!((t.expert_reduction[j] * t.initial[j] - t.expert_difference[j]).abs() <= 1e-12 * t.initial[j]);
        }
        // The paper's own Table 3 row for PI1 satisfies the same definitions.
        let paper = Table3::new([2.371, 0.098, 0.587, 0.303, 2.234], [1.989, 0.082, 0.449, 0.298, 1.899], [1.877; 5]);
        assert!((paper.equal_reduction[0] - 0.1611).abs() < 5e-5);
        assert!((paper.equal_reduction[2] - 0.2351).abs() < 5e-5);
    }
}

case! {
    fn expert_weights_are_the_table_2_mean_and_normalisation_is_flagged() {
        let w = Weights::default();
        assert_eq!(w.expert_table, PAPER_EXPERTS.to_vec());
        let mean = w.expert_mean().unwrap();
        for (m, want) in mean.iter().zip([0.310, 0.142, 0.154, 0.334, 0.060]) {
            assert!((m - want).abs() < 1e-12, "{m} vs {want}");
        }
        let ex = w.expert().unwrap();
        assert!(!ex.normalised, "the paper's mean row sums to 1");
        let n = normalise("weights.custom", &[1.0, 1.0, 2.0, 0.0, 0.0]).unwrap();
        assert!(n.normalised);
        assert_eq!(n.w, [0.25, 0.25, 0.5, 0.0, 0.0]);
        let e = normalise("weights.custom", &[0.2, -0.1, 0.3, 0.3, 0.3]).unwrap_err();
        assert_eq!(e.field, "weights.custom[2]");
        let e = normalise("weights.custom", &[0.0; 5]).unwrap_err();
        assert_eq!(e.field, "weights.custom");
        assert!(e.message.contains("all zero"));
        let e = normalise("weights.custom", &[f64::NAN, 0.2, 0.2, 0.2, 0.2]).unwrap_err();
        assert_eq!(e.field, "weights.custom[1]");
        let bad = Weights { expert_table: vec![[0.2, 0.2, 0.2, 0.2, -1.0]], custom: None };
        assert_eq!(bad.validate().unwrap_err().field, "weights.expert_table[1][5]");
        assert_eq!(Weights { expert_table: vec![], custom: None }.validate().unwrap_err().field, "weights.expert_table");
    }
}

case! {
    fn design_bounds_are_validated_and_modes_group_the_wheels() {
        let v = Vehicle::default();
        let mut d = Design::default();
        assert_eq!(d.groups(&v).len(), 6);
        assert_eq!(d.groups(&v)[0], vec![0, 6]);
        d.ks_bounds_n_per_m = [3e5, 2e5];
        assert_eq!(d.validate(&v).unwrap_err().field, "design.ks_bounds_n_per_m");
        d.ks_bounds_n_per_m = [-1.0, 2e5];
        assert_eq!(d.validate(&v).unwrap_err().field, "design.ks_bounds_n_per_m[1]");
        let free = Design { mode: Mode::Free, ..Design::default() };
        assert_eq!(free.bounds(&v).lo.len(), 24);
        let uniform = Design { mode: Mode::Uniform, ..Design::default() };
        assert_eq!(uniform.bounds(&v).lo.len(), 2);
        let mut odd = v.clone();
        odd.wheels.remove(11);
        assert_eq!(Design::default().validate(&odd).unwrap_err().field, "design.mode");
        assert!(free.validate(&odd).is_ok());
    }
}

case! {
    /// With a starvation budget a single-index search falls short of what a fused search
    /// stumbles on; the study must notice, re-run it from the better point and end consistent.
    fn a_single_search_that_fell_short_is_repaired() {
        let mut s = Setup::default();
        s.pso.particles = 3;
        s.pso.max_iterations = 2;
        s.search.method = SearchMethod::Paper;
        // Seed 2: two repairs, after which the check passes (seed 1 needs more than the one
        // repair round since the window starts after the sized settling time).
        s.conditions.seed = 2;
        let r = run_serial(&s).unwrap();
        assert!(!r.repairs.is_empty(), "this budget and seed are known to need a repair");
        let e0 = r.e0.unwrap();
        for rep in &r.repairs {
            assert!(rep.beaten_by < rep.e0_before);
            let after = rep.e0_after.unwrap();
            assert!(after <= rep.beaten_by, "the re-run starts from the better point, so it is at least as good");
            assert_eq!(e0[rep.index - 1], after);
            let single = r.singles[rep.index - 1].as_ref().unwrap();
            assert_eq!(single.value, after);
        }
        assert_eq!(r.check_passed, Some(true));
        for o in [r.equal.as_ref().unwrap(), r.expert.as_ref().unwrap()] {
            for j in 0..5 {
                assert!(o.pi[j] >= e0[j], "{} PI{}", o.name, j + 1);
            }
        }
    }
}

/// A set-up cheap enough to search exhaustively: 24 harmonics, a short window, one ks and one
/// cs for the whole vehicle.
fn cheap_uniform_setup() -> Setup {
    let mut s = Setup::default();
    s.conditions.road.harmonics = 24;
    s.conditions.min_window_s = 5.0;
    s.design.mode = Mode::Uniform;
    s.pso.particles = 20;
    s.pso.max_iterations = 150;
    s.study.history_points = 20;
    s
}

/// Every feasible point of an `n × n` grid over the box `lo..hi`, with its indexes.
#[cfg(not(target_arch = "wasm32"))]
fn grid(s: &Setup, lo: [f64; 2], hi: [f64; 2], n: usize) -> Vec<([f64; 2], [f64; 5])> {
    let ev = Evaluator::new(&s.vehicle, &s.conditions, &s.constraints).unwrap();
    let mut out = Vec::new();
    for i in 0..n {
        for k in 0..n {
            let t = |a: usize| a as f64 / (n - 1) as f64;
            let x = [
                lo[0] + (hi[0] - lo[0]) * t(i),
                lo[1] + (hi[1] - lo[1]) * t(k),
            ];
            let ix = ev.evaluate(&s.design.allocation(&s.vehicle, &x)).unwrap();
            if ix.violation <= 0.0 {
                out.push((x, ix.pi));
            }
        }
    }
    out
}

/// The feasible minimum of `f(PI)` over the 2-variable box: the best of a 121 × 121 grid,
/// refined by a 21 × 21 grid over the neighbourhood of each of its 6 best points (a spiky
/// landscape, from few harmonics, can hide its minimum in a narrow valley), then once more
/// by a 21 × 21 grid ten times finer around each of the 3 best refined points (the optimum
/// may sit on a constraint boundary, which a grid only approaches to within its spacing).
#[cfg(not(target_arch = "wasm32"))]
fn grid_minimum(
    s: &Setup,
    coarse: &[([f64; 2], [f64; 5])],
    f: &dyn Fn(&[f64; 5]) -> f64,
) -> (f64, [f64; 2]) {
    let b = s.design.bounds(&s.vehicle);
    let mut cell = [(b.hi[0] - b.lo[0]) / 120.0, (b.hi[1] - b.lo[1]) / 120.0];
    let mut ranked: Vec<(f64, [f64; 2])> = coarse.iter().map(|(x, pi)| (f(pi), *x)).collect();
    for keep in [6, 3] {
        ranked.sort_by(|a, c| a.0.total_cmp(&c.0));
        let mut finer = ranked[..1].to_vec();
        for &(_, c) in ranked.iter().take(keep) {
            let lo = [(c[0] - cell[0]).max(b.lo[0]), (c[1] - cell[1]).max(b.lo[1])];
            let hi = [(c[0] + cell[0]).min(b.hi[0]), (c[1] + cell[1]).min(b.hi[1])];
            finer.extend(grid(s, lo, hi, 21).into_iter().map(|(x, pi)| (f(&pi), x)));
        }
        ranked = finer;
        cell = [cell[0] / 10.0, cell[1] / 10.0];
    }
    ranked.sort_by(|a, c| a.0.total_cmp(&c.0));
    ranked[0]
}

case! {
    /// Ground truth: on two variables a dense grid finds the optimum; every search of the
    /// study, single and fused, must land within 0.1 % of it (and cannot beat it by more than
    /// the grid's own resolution). The PI1 landscape of this spiky 24-harmonic set-up has a
    /// narrow valley that runs along neither axis: a compass polish stopped 0.125 % above the
    /// grid optimum in it, which the rotating polish must not.
    #[cfg(not(target_arch = "wasm32"))]
    fn every_search_lands_within_a_tenth_of_a_percent_of_the_grid_optimum() {
        let r = run_serial(&cheap_uniform_setup()).unwrap();
        // The grid rates the landscape the study searched: the report's setup carries the
        // run conditions (the settling time sized for the design box).
        let s = r.setup.clone();
        let e0 = r.e0.unwrap();
        let b = s.design.bounds(&s.vehicle);
        let coarse = grid(&s, [b.lo[0], b.lo[1]], [b.hi[0], b.hi[1]], 121);
        let mut misses = Vec::new();
        for j in 0..5 {
            let (truth, at) = grid_minimum(&s, &coarse, &|pi| pi[j]);
            let miss = (e0[j] - truth) / truth;
            let o = r.singles[j].as_ref().unwrap();
            let line = format!("e0_{} = {} vs grid {truth} at {at:?}: {:+.4} % (search at {}, {})", j + 1, e0[j], 100.0 * miss, o.ks[0], o.cs[0]);
            eprintln!("{line}");
            if miss.abs() > 1e-3 {
                misses.push(line);
            }
            assert_eq!(o.certificate.as_ref().unwrap().best, e0[j]);
        }
        for (o, w) in [(r.equal.as_ref().unwrap(), r.weights_equal.w), (r.expert.as_ref().unwrap(), r.weights_expert.w)] {
            let (truth, at) = grid_minimum(&s, &coarse, &|pi| fused(&w, &e0, pi));
            let u = o.u.unwrap();
            let miss = (u - truth) / truth;
            let line = format!("{}: U = {u} vs grid {truth} at {at:?}: {:+.4} % (search at {}, {})", o.name, 100.0 * miss, o.ks[0], o.cs[0]);
            eprintln!("{line}");
            if miss.abs() > 1e-3 {
                misses.push(line);
            }
        }
        assert!(misses.is_empty(), "more than 0.1 % from the grid optimum:\n{}", misses.join("\n"));
    }
}

case! {
    /// The certificate states what the restarts did, and its numbers follow from them.
    fn the_certificate_summarises_the_restarts() {
        let r = run_serial(&cheap_uniform_setup()).unwrap();
        for o in r.singles.iter().flatten().chain(r.equal.iter()).chain(r.expert.iter()) {
            let c = o.certificate.as_ref().unwrap();
            assert_eq!(c.method, SearchMethod::Robust);
            let restarts = trackride::pso::SearchSettings::default().restarts_for(2);
            assert_eq!(c.restarts, restarts);
            assert_eq!(c.restart_values.len(), restarts);
            assert_eq!(o.restart_histories.len(), restarts);
            let best = c.restart_values.iter().cloned().fold(f64::INFINITY, f64::min);
            let worst = c.restart_values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            assert_eq!((c.best, c.worst), (best, worst), "{}", o.name);
            assert_eq!(c.best, o.value);
            assert!((c.spread_percent - 100.0 * (worst - best) / best).abs() < 1e-9);
            assert_eq!(c.agrees, c.spread_percent <= 0.5 && c.restart_feasible.iter().all(|&f| f));
            assert_eq!(c.search_evaluations + c.polish_evaluations, o.evaluations, "{}: no repair here", o.name);
            assert_eq!(c.polish_improved, c.best < c.swarm_best);
            for (h, v) in o.restart_histories.iter().zip(&c.restart_values) {
                assert_eq!(h.last(), Some(v), "a restart's curve ends at its final value");
                assert!(h.windows(2).all(|w| w[1] <= w[0]));
            }
        }
    }
}

case! {
    /// `search: paper` is the plain swarm: one restart, no polish, the SPEC stall rule.
    fn the_paper_search_is_one_swarm_without_polish() {
        let mut s = cheap_uniform_setup();
        s.search.method = SearchMethod::Paper;
        let r = run_serial(&s).unwrap();
        for o in r.singles.iter().flatten() {
            let c = o.certificate.as_ref().unwrap();
            assert_eq!((c.restarts, c.polish_evaluations, c.polish_improved), (1, 0, false));
            assert_eq!(c.search_evaluations, o.evaluations);
            assert_eq!(o.evaluations, s.pso.particles * o.iterations);
        }
    }
}

/// On the paper's case the PI1 optimum has nearly every ks and cs at its lower bound (the
/// uniform lower corner alone gives PI1 = 1.046 m/s², feasible); the robust search must get
/// below 1.02 m/s². Only the PI1 search is run (its jobs alone are done), to keep this fast.
#[cfg(not(target_arch = "wasm32"))]
#[test]
fn the_default_pi1_search_reaches_below_1_02() {
    use trackride::study::{JobRunner, RunState, StudyDriver};
    let s = Setup::default();
    let mut driver = StudyDriver::new(&s).unwrap();
    let mut runner = JobRunner::new();
    while driver.progress().runs[0].state != RunState::Done {
        let jobs: Vec<_> = driver
            .next_jobs(40)
            .into_iter()
            .filter(|j| j.label == "PI1")
            .collect();
        assert!(!jobs.is_empty(), "the PI1 search stalled");
        for job in jobs {
            let out = runner.run(&s, &job).unwrap();
            driver.complete(job.id, out).unwrap();
        }
    }
    let e0_1 = driver.progress().runs[0].best.unwrap();
    assert!(e0_1 <= 1.02, "e0_1 = {e0_1} m/s²");
    let ev = Evaluator::new(&s.vehicle, &s.conditions, &s.constraints).unwrap();
    let corner = ev
        .evaluate(&trackride::vehicle::Allocation::uniform(12, 8.16e4, 4.08e3))
        .unwrap();
    assert!(
        corner.violation <= 0.0 && e0_1 < corner.pi[0],
        "no better than the lower corner {}",
        corner.pi[0]
    );
}

case! {
    /// The search length multiplies what a robust study may spend and how long each swarm may
    /// run: at ×2 the cheap study, held to 8 000 evaluations at ×1, spends more than that and
    /// at most 16 000, and each restart's generation cap and stall window double. The length
    /// is left out of the setup's JSON at 1 (old setups and reports write as before), kept
    /// otherwise, and refused by name outside 1 to 8 or past the study's largest budget.
    fn a_longer_search_spends_up_to_its_longer_budget() {
        let total = |r: &StudyReport| -> usize {
            r.singles.iter().flatten().chain(r.equal.iter()).chain(r.expert.iter()).map(|o| o.evaluations).sum()
        };
        let mut s = cheap_uniform_setup();
        s.search.budget_evaluations = 8_000;
        let short = run_serial(&s).unwrap();
        assert!(total(&short) <= 8_000, "spent {}", total(&short));
        let one = s.search.restart_settings(&s.pso, 2);
        s.search.length = 2;
        let two = s.search.restart_settings(&s.pso, 2);
        let r = s.search.restarts_for(2);
        assert_eq!(two.max_iterations, (2 * s.pso.max_iterations).div_ceil(r));
        assert_eq!(two.stall_iterations, (2 * s.pso.stall_iterations).div_ceil(r));
        assert!(two.max_iterations >= 2 * one.max_iterations - 1);
        let long = run_serial(&s).unwrap();
        assert!(total(&long) > 8_000 && total(&long) <= 16_000, "spent {}", total(&long));

        let json = |s: &Setup| serde_json::to_string(s).unwrap();
        assert!(!json(&Setup::default()).contains("length"));
        let back: Setup = serde_json::from_str(&json(&s)).unwrap();
        assert_eq!(back.search.length, 2);
        for (length, budget) in [(0, 60_000), (9, 60_000), (2, 60_000_000)] {
            let mut bad = Setup::default();
            bad.search.length = length;
            bad.search.budget_evaluations = budget;
            let e = bad.validate().expect_err("refused");
            assert_eq!(e.field, "search.length", "{e}");
        }
    }
}

case! {
    /// The budget a study leaves goes on polishing the fused optima: pumped by hand, the
    /// study passes through the continuation, each fused optimum ends no worse than it was
    /// when the continuation began and the best restart's polish spent more, and the whole
    /// study stays within its budget.
    fn the_budget_left_polishes_the_fused_optima_further() {
        let s = cheap_uniform_setup();
        let mut driver = StudyDriver::new(&s).unwrap();
        let mut runner = JobRunner::new();
        let mut continued = false;
        while !driver.is_finished() {
            continued |= driver.progress().phase == Phase::Continued;
            let jobs = driver.next_jobs(s.pso.particles);
            assert!(!jobs.is_empty(), "the study stalled");
            for job in jobs {
                let out = runner.run(&s, &job).unwrap();
                driver.complete(job.id, out).unwrap();
            }
        }
        assert!(continued, "this study leaves budget for the continuation");
        let r = driver.report();
        for o in [r.equal.as_ref().unwrap(), r.expert.as_ref().unwrap()] {
            let c = o.certificate.as_ref().unwrap();
            let from = c.continued_from.expect("a continued fused optimum says so");
            assert!(o.value <= from, "{} came back worse: {} > {from}", o.name.as_str(), o.value);
            assert_eq!(c.best, o.value);
        }
        for o in r.singles.iter().flatten() {
            assert_eq!(o.certificate.as_ref().unwrap().continued_from, None);
        }
        let total: usize = r.singles.iter().flatten().chain(r.equal.iter()).chain(r.expert.iter()).map(|o| o.evaluations).sum();
        assert!(total <= s.search.budget_evaluations, "spent {total} of {}", s.search.budget_evaluations);
    }
}

case! {
    /// The study's evaluation budget holds by construction: a budget far below what the
    /// searches would take uncapped still bounds every search, polish and repair together,
    /// and every search still runs all its restarts.
    fn a_study_never_spends_more_than_its_budget() {
        let mut s = cheap_uniform_setup();
        let uncapped = run_serial(&s).unwrap();
        let total = |r: &StudyReport| -> usize {
            r.singles.iter().flatten().chain(r.equal.iter()).chain(r.expert.iter()).map(|o| o.evaluations).sum()
        };
        s.search.budget_evaluations = 8_000;
        assert!(total(&uncapped) > s.search.budget_evaluations, "the cap must bind in this test");
        let r = run_serial(&s).unwrap();
        assert!(total(&r) <= s.search.budget_evaluations, "spent {} of {}", total(&r), s.search.budget_evaluations);
        for o in r.singles.iter().flatten() {
            assert_eq!(o.certificate.as_ref().unwrap().restarts, s.search.restarts_for(2));
        }
        // 1 000 evaluations leave each search 135: less than one generation of the
        // restarts of 200 particles.
        s.search.budget_evaluations = 1_000;
        s.pso.particles = 200;
        let e = trackride::study::StudyDriver::new(&s).err().expect("a budget below one generation per restart is refused");
        assert!(e.to_string().contains("search.budget_evaluations"), "{e}");
    }
}

case! {
    /// The page's workers send a particle job's output as one flat array (the wire form);
    /// a study whose every such output went through it is the serial study, bit for bit.
    fn a_study_through_the_wire_form_is_the_same_study() {
        let mut setup = common::tiny_setup();
        setup.version = 2;
        setup.extra.indexes = vec![trackride::indexes::ExtraIndex::Aw];
        let (report, wired) = common::study_through_the_wire(&setup);
        assert!(wired > 10, "only {wired} jobs went through the wire form");
        let direct = run_serial(&setup).unwrap();
        assert_eq!(
            serde_json::to_string(&report).unwrap(),
            serde_json::to_string(&direct).unwrap()
        );
    }
}

/// A small study of `mode` and road seed `seed`, the same study continued at twice the
/// search length from its optima (`search.starts`, as the page's "Search again, longer"), and
/// that longer study afresh.
fn continued(mode: Mode, seed: u64) -> (StudyReport, StudyReport, StudyReport) {
    let mut s = Setup::default();
    s.pso.particles = 12;
    s.pso.max_iterations = 25;
    s.conditions.road.harmonics = 60;
    s.design.mode = mode;
    s.conditions.seed = seed;
    let first = run_serial(&s).unwrap();
    let (mut next, continuation) = first.continued_setup(&s, 2);
    assert!(continuation.continues() && next.search.length == 2);
    let on = run_serial(&next).unwrap();
    next.search.starts.clear();
    (first, on, run_serial(&next).unwrap())
}

case! {
    /// A study continued from a report's optima (`search.starts`, twice the search length)
    /// matches or betters every optimum of that report: each start is rated in the first
    /// generation of a restart of every search, and a search's best never rises. The
    /// fused optima are compared under the continued study's e0, the objective its fused
    /// searches minimise. Without the starts the same longer studies end worse on one
    /// optimum each (measured: symmetric seed 1's equal-weight U by 0.02 %, free seed 3's
    /// e0_2 by 0.86 %), so a fresh longer search would not keep this promise.
    fn a_continued_study_matches_or_betters_every_optimum_it_continues() {
        for (mode, seed) in [(Mode::Symmetric, 1), (Mode::Free, 3)] {
            let (first, next, fresh) = continued(mode, seed);
            assert!(next.complete && next.check_passed == Some(true));
            assert_eq!(next.setup.search.starts, first.optimum_allocations());
            // A continued study continues again; an edited set-up only searches longer.
            assert!(next.continued_setup(&next.setup, 4).1.continues());
            let mut edited = first.setup.clone();
            edited.conditions.speed_kmh += 1.0;
            let (longer, continuation) = first.continued_setup(&edited, 2);
            assert_eq!(continuation, Continuation::Edited);
            assert!(longer.search.starts.is_empty() && longer.search.length == 2);
            assert!(continuation.note().is_none());
            // An edited set-up keeps the starts the form holds.
            edited.search.starts = vec![first.optimum_allocations()[0].clone()];
            let (longer, continuation) = first.continued_setup(&edited, 2);
            assert_eq!(continuation, Continuation::Edited);
            assert_eq!(longer.search.starts, edited.search.starts);
            // A swarm with fewer particles than the optima cannot take them as starts: the
            // longer search alone, and a note that says so (the report's own set-up with a
            // smaller swarm would be an edit, so the report is made to claim one).
            let optima = first.optimum_allocations().len();
            let mut small = first.clone();
            small.setup.pso.particles = optima - 1;
            let (alone, continuation) = small.continued_setup(&small.setup, 2);
            assert_eq!(continuation, Continuation::NoRoom { optima, room: optima - 1 });
            assert!(alone.search.starts.is_empty() && alone.validate().is_ok());
            let note = continuation.note().unwrap();
            assert!(note.contains(&format!("{optima} optima")), "{note}");
            let e0 = next.e0.unwrap();
            for j in 0..5 {
                let (was, now) = (first.singles[j].as_ref().unwrap(), next.singles[j].as_ref().unwrap());
                assert!(now.violation <= 0.0);
                assert!(now.value <= was.value, "{mode:?} e0_{}: {} after {}", j + 1, now.value, was.value);
            }
            // The starts make a restart of their own: every search has one restart more than
            // the fresh longer study's, whose restarts start as they would without them.
            for (now, afresh) in next.optima().zip(fresh.optima()) {
                let count = |o: &trackride::study::Optimum| o.certificate.as_ref().unwrap().restarts;
                assert_eq!(count(now), count(afresh) + 1, "{mode:?} {}", now.name);
            }
            for (was, now, w) in [
                (&first.equal, &next.equal, next.weights_equal.w),
                (&first.expert, &next.expert, next.weights_expert.w),
            ] {
                let (was, now) = (was.as_ref().unwrap(), now.as_ref().unwrap());
                let was_u = fused(&w, &e0, &was.pi);
                assert!(now.violation <= 0.0);
                assert!(now.value <= was_u, "{mode:?} {}: U {} after {was_u}", now.name, now.value);
            }
        }
    }
}

case! {
    /// `search.starts` is untrusted input like any other field: each start needs one ks and
    /// one cs per wheel inside the design box, and there are at most 16 of them and at most
    /// `pso.particles`; every refusal names the field. The field is left out of the JSON
    /// while empty.
    fn starts_outside_the_design_box_or_the_vehicle_are_refused_by_name() {
        use trackride::vehicle::Allocation;
        let ok = Setup::default();
        assert!(!serde_json::to_string(&ok).unwrap().contains("starts"));
        let base = ok.design.baseline(&ok.vehicle);
        let with = |edit: fn(&mut Allocation)| {
            let mut s = Setup::default();
            let mut a = base.clone();
            edit(&mut a);
            s.search.starts = vec![base.clone(), a];
            s.validate()
        };
        with(|_| {}).expect("the baseline twice is a valid start list");
        type Edit = fn(&mut Allocation);
        let refusals: [(Edit, &str); 4] = [
            (|a| a.ks_n_per_m.truncate(11), "search.starts[2].ks_n_per_m"),
            (|a| a.cs_ns_per_m[3] = f64::NAN, "search.starts[2].cs_ns_per_m[4]"),
            // Table 4's box starts at 81.6 kN/m.
            (|a| a.ks_n_per_m[0] = 80_000.0, "search.starts[2].ks_n_per_m[1]"),
            (|a| a.cs_ns_per_m[11] = f64::INFINITY, "search.starts[2].cs_ns_per_m[12]"),
        ];
        for (edit, field) in refusals {
            let e = with(edit).expect_err("refused");
            assert_eq!(e.field, field, "{e}");
        }
        let mut many = Setup::default();
        many.search.starts = vec![base.clone(); 17];
        assert_eq!(many.validate().unwrap_err().field, "search.starts");
        many.search.starts.truncate(5);
        many.pso.particles = 4;
        assert_eq!(many.validate().unwrap_err().field, "search.starts");
    }
}
