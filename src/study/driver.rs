//! [`StudyDriver`]: the study's state machine. It owns every swarm, hands out jobs, takes
//! their outputs back and moves from stage to stage.

use super::job::{Job, JobOutput, PolishSteps, Responses, Task};
use super::report::{
    Baseline, Certificate, ConditionReport, DutyReport, ModalSet, Optimum, Repair, ResponseSet,
    RunName, SingleConditionOptimum, StudyReport, SweepPoint, Table3, Table3Extra,
    SPREAD_WARNING_PERCENT,
};
use crate::duty::{DutyEvaluator, DutyIndexes};
use crate::error::InputError;
use crate::indexes::{ExtraIndex, Indexes};
use crate::model::Model;
use crate::objective::{
    fused, fused_with_extra, normalise_with_extra, ExtraTerm, Goal, WeightVector, EQUAL_WEIGHTS,
};
use crate::pso::{
    latin_hypercube, penalised, travel_penalty, Candidate, PatternSearch, PsoSettings,
    SearchMethod, Swarm, TRAVEL_PENALTY,
};
use crate::response::Evaluator;
use crate::road::{GjbRoad, Spectrum};
use crate::setup::Setup;
use crate::travel_polish::{TravelPolish, TravelRule};
use crate::vehicle::Allocation;
use serde::{Deserialize, Serialize};

/// Names of the seven searches, in report order.
pub const RUN_NAMES: [&str; 7] = ["PI1", "PI2", "PI3", "PI4", "PI5", "equal", "expert"];
const EQUAL: usize = 5;
const EXPERT: usize = 6;
/// Run index of the first extra index's single-index search (then one per extra index).
const FIRST_EXTRA: usize = 7;

/// Progress of one search or stage, for progress bars.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageProgress {
    pub name: String,
    pub state: RunState,
    pub iteration: usize,
    pub max_iterations: usize,
    /// Best objective so far (none before the first generation).
    pub best: Option<f64>,
    pub evaluations: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunState {
    Waiting,
    Running,
    Done,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub phase: Phase,
    pub runs: Vec<StageProgress>,
    pub finish_done: usize,
    pub finish_total: usize,
    pub evaluations: usize,
    /// Most evaluations the remaining budget could still take (for an ETA).
    pub evaluations_left_at_most: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Singles,
    Fused,
    Repair,
    Refused,
    /// The best restart of each fused search polishes on with the budget the study left.
    Continued,
    Finish,
    Done,
    Cancelled,
}

/// The polish after a restart's swarm: the pattern search, or for PI2 the travel polish.
#[derive(Debug, Clone)]
enum Polish {
    Pattern(Box<PatternSearch>),
    Travel(Box<TravelPolish>),
}

impl Polish {
    fn ask(&self) -> &[Vec<f64>] {
        match self {
            Polish::Pattern(p) => p.ask(),
            Polish::Travel(p) => p.ask(),
        }
    }

    fn history(&self) -> &[f64] {
        match self {
            Polish::Pattern(p) => p.history(),
            Polish::Travel(p) => p.history(),
        }
    }

    fn is_done(&self) -> bool {
        match self {
            Polish::Pattern(p) => p.is_done(),
            Polish::Travel(p) => p.is_done(),
        }
    }
}

/// Evaluations a travel polish job may spend at most (at least one step runs): a default
/// study's polish in one job. Its steps depend on each other, and one job a step cost two
/// round trips through the page's main thread each (the default study: 1 746 jobs, 1 459 now;
/// its browser time did not move measurably, scripts/bench-web in README.md); a cap keeps a
/// longer search's jobs as short as a default one's.
const POLISH_JOB_EVALUATIONS: usize = 640;

/// One restart of a search: a swarm, then (robust search) a polish from the swarm's best.
#[derive(Debug, Clone)]
struct Branch {
    swarm: Swarm,
    polish: Option<Polish>,
    /// Pattern-search evaluations this restart may spend (0: no polish).
    polish_cap: usize,
    done: bool,
    /// Results of the generation (or poll) in flight, per point.
    results: Vec<Option<(f64, f64, Indexes)>>,
    outstanding: usize,
    /// Best point this restart evaluated, with its indexes (the swarm keeps only the value).
    best: Option<(Candidate, Indexes)>,
    /// The best value when the swarm stopped, before the polish.
    swarm_best: Option<f64>,
    swarm_evaluations: usize,
    polish_evaluations: usize,
    /// Designs of this restart kept for the fused searches' starts.
    rated: usize,
    /// The travel polish job's answer, until `tell` takes it.
    polished: Option<PolishSteps>,
    /// The history of the polish a continuation replaced, and the best value then.
    polish_history_before: Vec<f64>,
    continued_from: Option<f64>,
}

impl Branch {
    fn ask(&self) -> &[Vec<f64>] {
        match &self.polish {
            Some(p) => p.ask(),
            None => self.swarm.ask(),
        }
    }

    fn history(&self) -> Vec<f64> {
        let mut h = self.swarm.history().to_vec();
        h.extend_from_slice(&self.polish_history_before);
        if let Some(p) = &self.polish {
            h.extend_from_slice(p.history());
        }
        h
    }
}

#[derive(Debug, Clone)]
struct Run {
    goal: Option<Goal>,
    branches: Vec<Branch>,
    state: RunState,
    evaluations: usize,
    /// History carried over from before a repair restart.
    history_before: Vec<f64>,
}

impl Run {
    /// Best over the restarts; the lowest restart wins a tie, so the choice is fixed.
    fn best(&self) -> Option<&(Candidate, Indexes)> {
        let mut out: Option<&(Candidate, Indexes)> = None;
        for b in &self.branches {
            if let Some(x) = &b.best {
                if out.is_none_or(|o| x.0.is_better_than(&o.0)) {
                    out = Some(x);
                }
            }
        }
        out
    }

    fn best_branch_index(&self) -> Option<usize> {
        let best = self.best()?;
        self.branches
            .iter()
            .position(|b| b.best.as_ref().is_some_and(|x| std::ptr::eq(x, best)))
    }

    fn best_branch(&self) -> Option<&Branch> {
        self.branches.get(self.best_branch_index()?)
    }

    /// Element-wise best of the restarts' curves (a shorter one holds its last value).
    fn history(&self) -> Vec<f64> {
        let curves: Vec<Vec<f64>> = self.branches.iter().map(Branch::history).collect();
        let len = curves.iter().map(Vec::len).max().unwrap_or(0);
        let mut h = self.history_before.clone();
        for k in 0..len {
            let v = curves
                .iter()
                .filter_map(|c| c.get(k).or(c.last()))
                .fold(f64::INFINITY, |m, &x| if x < m { x } else { m });
            h.push(v);
        }
        h
    }
}

#[derive(Debug, Clone)]
enum Target {
    Particles {
        run: usize,
        branch: usize,
        start: usize,
    },
    /// Steps of a restart's travel polish.
    TravelPolish {
        run: usize,
        branch: usize,
    },
    Response {
        which: usize,
    },
    Sweep {
        point: usize,
    },
    /// Baseline, robust equal and expert optima, then each condition's own optimum, rated on
    /// every condition of the duty cycle.
    Conditions,
}

/// Every allocation a duty-cycle study rated, with its indexes in each condition: the pool
/// the single-condition optima are chosen from.
#[derive(Debug, Clone, Default)]
struct Archive {
    positions: Vec<Vec<f64>>,
    /// Per point, per condition: PI1..PI5 and the violation.
    per_condition: Vec<Vec<([f64; 5], f64)>>,
}

impl Archive {
    /// Condition `c`'s single-index optima over the feasible points, and the point that
    /// minimises U (equal weights) under them. Ties go to the smaller position in
    /// lexicographic order, so the choice does not depend on the order jobs completed in.
    fn single_optimum(&self, c: usize) -> Option<([f64; 5], usize, f64)> {
        let feasible =
            || (0..self.positions.len()).filter(move |&k| self.per_condition[k][c].1 == 0.0);
        let mut e0 = [f64::INFINITY; 5];
        for k in feasible() {
            for (j, e) in e0.iter_mut().enumerate() {
                *e = e.min(self.per_condition[k][c].0[j]);
            }
        }
        if !e0.iter().all(|e| e.is_finite() && *e > 0.0) {
            return None;
        }
        let mut best: Option<(usize, f64)> = None;
        for k in feasible() {
            let u = fused(&EQUAL_WEIGHTS, &e0, &self.per_condition[k][c].0);
            let better = match best {
                None => true,
                Some((b, ub)) => {
                    u < ub
                        || (u == ub
                            && lexicographic(&self.positions[k], &self.positions[b])
                                == std::cmp::Ordering::Less)
                }
            };
            if better {
                best = Some((k, u));
            }
        }
        best.map(|(k, u)| (e0, k, u))
    }
}

fn lexicographic(a: &[f64], b: &[f64]) -> std::cmp::Ordering {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.total_cmp(y))
        .find(|o| o.is_ne())
        .unwrap_or(std::cmp::Ordering::Equal)
}

/// What a search's polish needs besides its start and cap: the box, the travel polish's
/// rule and penalty (none: the pattern search), and the steps.
struct PolishMaker {
    bounds: crate::pso::Bounds,
    travel: Option<(TravelRule, f64)>,
    initial_step: f64,
    min_step: f64,
}

impl PolishMaker {
    fn make(&self, start: Candidate, cap: usize) -> Result<Polish, InputError> {
        Ok(match &self.travel {
            Some((rule, penalty)) => Polish::Travel(Box::new(TravelPolish::new(
                self.bounds.clone(),
                rule.clone(),
                *penalty,
                start,
                self.initial_step,
                self.min_step,
                cap,
            )?)),
            None => Polish::Pattern(Box::new(PatternSearch::new(
                self.bounds.clone(),
                start,
                self.initial_step,
                self.min_step,
                cap,
            )?)),
        })
    }
}

/// A continuation of the fused polishes (`Phase::Continued`) needs the budget for this many
/// travel polish steps of each, or it is not worth its jobs.
const CONTINUATION_STEPS: usize = 4;

/// How one search spends what it may: restarts, particles and generation cap per restart,
/// and polish budget per restart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RunPlan {
    restarts: usize,
    particles: usize,
    generations: usize,
    polish_cap: usize,
}

impl RunPlan {
    fn most_evaluations(&self) -> usize {
        self.restarts * (self.particles * self.generations + self.polish_cap)
    }
}

/// Share of the robust study's budget held back for repairs: the first pass of seven
/// searches divides the rest.
const REPAIR_RESERVE_FRACTION: f64 = 0.05;

/// Designs the single-index searches rated that start each fused search (the best under its
/// U, after the single-index optima). Measured with `bench --optima`, docs/MODEL.md §7.
const FUSED_RATED_STARTS: usize = 3;

/// Whether the fused searches start from rated designs too: the robust search in a design of
/// more than 12 variables (free mode). There they start far from the compromise otherwise; in
/// 12 variables (symmetric, uniform) they gained nothing measurable and moved some fused
/// optima into another basin (`bench --optima`, docs/MODEL.md §7), so the study there stays
/// as it was, bit for bit.
fn rated_starts(setup: &Setup) -> bool {
    setup.search.method == SearchMethod::Robust && is_free(setup)
}

/// Most rated designs the study keeps for those starts (a default study rates about 40 000
/// in its single-index searches; a duty cycle's or a long search's beyond this are not kept).
const RATED_CAP: usize = 200_000;

/// The plan of search `r` for a setup, fitted into `allowance` evaluations if given: the
/// polish caps stay, the generations per restart shrink until the whole plan fits, and an
/// allowance too small for one generation of every restart leaves one restart whose polish
/// takes what the single generation leaves.
fn run_plan(setup: &Setup, r: usize, allowance: Option<usize>) -> RunPlan {
    let search = &setup.search;
    match search.method {
        SearchMethod::Paper => RunPlan {
            restarts: 1,
            particles: setup.pso.particles,
            generations: setup.pso.max_iterations,
            polish_cap: 0,
        },
        SearchMethod::Robust => {
            let d = setup.design.bounds(&setup.vehicle).dimension();
            let s = search.restart_settings(&setup.pso, d);
            let n = s.particles;
            let mut plan = RunPlan {
                // Starts (a continued study) add a restart of their own: restart_swarms.
                restarts: search.restarts_for(d) + usize::from(!search.starts.is_empty()),
                particles: n,
                generations: s.max_iterations,
                polish_cap: polish_cap(setup, r, d).min(n * s.max_iterations),
            };
            let Some(a) = allowance else { return plan };
            if plan.most_evaluations() <= a {
                return plan;
            }
            let fixed = plan.restarts * plan.polish_cap;
            let per_generation = plan.restarts * n;
            if a >= fixed + per_generation {
                plan.generations = (a - fixed) / per_generation;
            } else {
                plan.restarts = 1;
                plan.generations = 1;
                plan.polish_cap = a.saturating_sub(n);
            }
            plan
        }
    }
}

/// Whether the study rates one condition (no duty cycle, or a duty cycle of one): then its
/// PI2 and fused searches are polished over the travel peaks.
fn one_condition(setup: &Setup) -> bool {
    setup.duty.as_ref().is_none_or(|d| d.conditions.len() == 1)
}

/// The polish cap of one restart of search `r` in `d` variables:
/// `search.polish_evaluations_per_variable` per variable, the fused searches' travel polish
/// [`FUSED_POLISH_SHARE`] of it (a duty cycle of several conditions keeps the pattern search
/// and its cap).
fn polish_cap(setup: &Setup, r: usize, d: usize) -> usize {
    let cap = setup.search.polish_evaluations_per_variable * d;
    if (r == EQUAL || r == EXPERT) && one_condition(setup) {
        let (num, den) = FUSED_POLISH_SHARE;
        cap * num / den
    } else {
        cap
    }
}

/// The fused searches' polish cap as a share (numerator, denominator) of the others'. Their
/// travel polish widens the trust region of each variable that keeps stepping the same way,
/// so it reaches its optimum sooner, and the swarms are given what it no longer needs
/// (measured with `bench --optima`, docs/MODEL.md §7: 30 of the 50 evaluations a variable
/// took the fused misses from 1 to none).
const FUSED_POLISH_SHARE: (usize, usize) = (3, 5);

/// Restarts per search, particles and generation cap per restart, and polish budget per
/// restart, for search `r`'s first pass (its share of the budget).
fn search_shape(setup: &Setup, r: usize) -> (usize, usize, usize, usize) {
    let p = run_plan(setup, r, single_allowance(setup, r));
    (p.restarts, p.particles, p.generations, p.polish_cap)
}

/// Evaluations each of the first-pass searches may spend (robust search only).
fn first_pass_allowance(setup: &Setup) -> Option<usize> {
    (setup.search.method == SearchMethod::Robust).then(|| {
        let b = setup.search.budget() as f64 * (1.0 - REPAIR_RESERVE_FRACTION);
        b as usize / searches(setup)
    })
}

/// Each single-index search's share of the first pass in free mode (more than 12 variables),
/// PI1..PI5, in units of one search's share: PI2 takes 0.3 more, paid for by PI1 and PI4.
/// That gives PI2's two restarts their full 100 generations (10 400 evaluations with the
/// polish, instead of 71 generations in 8 142). Measured with `bench --optima` (docs/MODEL.md
/// §7): e0_2's misses in free mode fell from Σ 4.91 % to Σ 2.49 %, while e0_1 and e0_4, whose
/// restarts settle early, lost nothing (56 generations); in symmetric mode the same shift
/// gained nothing, so there every share is 1. The shares sum to 5: the first pass costs what
/// it did.
const FREE_MODE_SHARES: [f64; 5] = [0.85, 1.3, 1.0, 0.85, 1.0];

/// The smallest weight of [`single_allowance`] for a setup.
fn smallest_share(setup: &Setup) -> f64 {
    if is_free(setup) {
        FREE_MODE_SHARES.iter().fold(1.0, |m, &w| m.min(w))
    } else {
        1.0
    }
}

/// A large design ([`crate::pso::is_large_design`]: free mode, or a vehicle with more wheels).
fn is_free(setup: &Setup) -> bool {
    crate::pso::is_large_design(setup.design.bounds(&setup.vehicle).dimension())
}

/// Evaluations search `r` may spend in the first pass (robust search only): one search's
/// share, a single-index search's weighted by [`FREE_MODE_SHARES`] in free mode.
fn single_allowance(setup: &Setup, r: usize) -> Option<usize> {
    let free = is_free(setup);
    first_pass_allowance(setup).map(|a| match FREE_MODE_SHARES.get(r) {
        Some(&w) if free => (a as f64 * w) as usize,
        _ => a,
    })
}

/// The first-pass searches of a study: the five single-index, the two fused, and one per
/// extra index.
fn searches(setup: &Setup) -> usize {
    FIRST_EXTRA + setup.extra.indexes.len()
}

/// Most evaluations the first-pass searches of a study can take before any repair (for an ETA).
pub fn evaluations_at_most(setup: &Setup) -> usize {
    let singles = (0..5).chain(FIRST_EXTRA..FIRST_EXTRA + setup.extra.indexes.len());
    let fused = run_plan(setup, EQUAL, first_pass_allowance(setup)).most_evaluations()
        + run_plan(setup, EXPERT, first_pass_allowance(setup)).most_evaluations();
    fused
        + singles
            .map(|r| run_plan(setup, r, single_allowance(setup, r)).most_evaluations())
            .sum::<usize>()
}

/// The swarms of search `r`'s round `round` from `start` (its structured starts), each with
/// its polish cap: one swarm for the paper's search; for the robust one, its restarts, each
/// from a Latin hypercube with the structured starts and the box's corners dealt among them.
fn restart_swarms(
    setup: &Setup,
    r: usize,
    start: &[Vec<f64>],
    round: u64,
    allowance: Option<usize>,
) -> Result<Vec<(Swarm, usize)>, InputError> {
    let bounds = setup.design.bounds(&setup.vehicle);
    let search = &setup.search;
    // The setup's starts (at most `pso.particles`) make a restart of their own, the last
    // (`run_plan` adds it), so the search rates each of them in its first generation while
    // the other restarts start as they would without them and the certificate still
    // compares the continuation with independent searches (dealt to every restart, they all
    // began in the continued study's basins and agreed to 0.01 % where the optimum was 1.3 %
    // short). A plan cut to one restart gives that one the starts, ahead of its own.
    let continued: Vec<Vec<f64>> = search
        .starts
        .iter()
        .map(|a| setup.design.position(&setup.vehicle, a))
        .collect();
    let mut swarms = Vec::new();
    match search.method {
        SearchMethod::Paper => {
            let seed = run_seed(setup.conditions.seed, r, round);
            let n = setup.pso.particles;
            let start: Vec<Vec<f64>> = continued.iter().chain(start).cloned().collect();
            let swarm = Swarm::with_seeds(
                setup.pso.clone(),
                bounds,
                seed,
                &start[..start.len().min(n)],
            )?;
            swarms.push((swarm, 0));
        }
        SearchMethod::Robust => {
            let plan = run_plan(setup, r, allowance);
            let settings = PsoSettings {
                max_iterations: plan.generations,
                ..search.restart_settings(&setup.pso, bounds.dimension())
            };
            let restarts = plan.restarts;
            let n = settings.particles;
            let d = bounds.dimension();
            let g = d / 2;
            let corner = |ks_hi: bool, cs_hi: bool| -> Vec<f64> {
                (0..d)
                    .map(|j| {
                        let hi = if j < g { ks_hi } else { cs_hi };
                        if hi {
                            bounds.hi[j]
                        } else {
                            bounds.lo[j]
                        }
                    })
                    .collect()
            };
            let mut structured: Vec<Vec<f64>> = start.to_vec();
            structured.extend([
                corner(false, false),
                corner(true, true),
                corner(false, true),
                corner(true, false),
            ]);
            let polish_cap = plan.polish_cap;
            let every = search.structured_starts_every_restart;
            let fresh = if continued.is_empty() || restarts == 1 {
                restarts
            } else {
                restarts - 1
            };
            for b in 0..restarts {
                let seed = run_seed(setup.conditions.seed, r, round + 2 * b as u64);
                let mut initial = latin_hypercube(&bounds, n, run_seed(seed, 7, 0));
                let own: Vec<&Vec<f64>> = if b >= fresh {
                    Vec::new()
                } else if every {
                    structured.iter().collect()
                } else {
                    structured.iter().skip(b).step_by(fresh).collect()
                };
                // The continuation is the last restart (the only one in a plan cut to one).
                let lead = if b + 1 == restarts {
                    &continued[..]
                } else {
                    &[]
                };
                let mine = lead.iter().chain(own);
                for (slot, x) in initial.iter_mut().zip(mine) {
                    slot.clone_from(x);
                }
                let swarm = Swarm::with_seeds(settings.clone(), bounds.clone(), seed, &initial)?
                    .with_stall_guard();
                swarms.push((swarm, polish_cap));
            }
        }
    }
    Ok(swarms)
}

/// The first-pass swarms of the study's single-index search for PI_{index+1} (0-based
/// `index`), with their polish caps: the same seeds, starts and plan as the study's own e0
/// search, so a search built from them (the trade-off front's anchors) finds at least that
/// first pass's e0.
pub fn single_index_swarms(setup: &Setup, index: usize) -> Result<Vec<(Swarm, usize)>, InputError> {
    let base = setup
        .design
        .position(&setup.vehicle, &setup.design.baseline(&setup.vehicle));
    restart_swarms(setup, index, &[base], 0, single_allowance(setup, index))
}

fn new_branch(swarm: Swarm, polish_cap: usize) -> Branch {
    Branch {
        swarm,
        polish: None,
        polish_cap,
        done: false,
        results: Vec::new(),
        outstanding: 0,
        best: None,
        swarm_best: None,
        swarm_evaluations: 0,
        polish_evaluations: 0,
        rated: 0,
        polished: None,
        polish_history_before: Vec::new(),
        continued_from: None,
    }
}

/// The exact penalty per unit of violation a search of `goal` ranks by, if any (PI2's in
/// free mode, `pso::travel_penalty`).
fn ranking_penalty(goal: &Goal, dimension: usize) -> Option<f64> {
    match goal {
        Goal::Single { index } => travel_penalty(*index, dimension),
        _ => None,
    }
}

/// The duty cycle's largest-share condition (the first on a tie), 0-based; 0 without one.
fn sweep_condition(setup: &Setup) -> usize {
    let Some(duty) = &setup.duty else { return 0 };
    let mut best = 0;
    for (i, c) in duty.conditions.iter().enumerate() {
        if c.share > duty.conditions[best].share {
            best = i;
        }
    }
    best
}

/// Deterministic per-run PSO seed from the study seed (splitmix64 of seed and run).
fn run_seed(seed: u64, run: usize, round: u64) -> u64 {
    let mut z = seed
        .wrapping_add((run as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(round.wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub struct StudyDriver {
    setup: Setup,
    phase: Phase,
    runs: Vec<Run>,
    baseline: Baseline,
    baseline_pos: Vec<f64>,
    e0: Option<[f64; 5]>,
    /// e0 of each extra index, in the setup's order (empty without extras).
    e0_extra: Option<Vec<f64>>,
    extras: Vec<ExtraIndex>,
    baseline_ix: Indexes,
    /// The study's evaluator (without a duty cycle): a search's jobs rate only the objective
    /// (a wheel's `max_disp` may be a bound), so each optimum is rated again in full here.
    evaluator: Option<Evaluator>,
    /// The same on a duty cycle.
    duty_evaluator: Option<DutyEvaluator>,
    weights: [WeightVector; 2],
    repairs: Vec<Repair>,
    check_passed: Option<bool>,
    jobs: std::collections::BTreeMap<u64, Target>,
    next_id: u64,
    responses: [Option<Responses>; 3],
    sweep_plan: Vec<(GjbRoad, f64)>,
    sweep: Vec<Option<SweepPoint>>,
    finish_issued: bool,
    /// Every rated allocation on a duty cycle (empty without one).
    archive: Archive,
    /// Every feasible design the single-index searches rated, with the indexes a fused
    /// objective needs (PI1..PI5 and the ride metrics, not the per-wheel data): once e0 is
    /// known, the best of them under U start the fused searches, at no extra evaluation.
    rated: Vec<(Vec<f64>, Indexes)>,
    /// The finish stage's ratings on every condition (baseline, equal, expert, then each
    /// condition's single-condition optimum), and those optima's archive entries.
    conditions: Option<Vec<DutyIndexes>>,
    singles_by_condition: Vec<Option<([f64; 5], usize, f64)>>,
}

impl StudyDriver {
    pub fn new(setup: &Setup) -> Result<StudyDriver, InputError> {
        setup.validate()?;
        // Every job measures over the window of the sized settling time (SPEC §3.3); the
        // report's setup records it.
        let setup = &Setup {
            conditions: setup.run_conditions()?,
            ..setup.clone()
        };
        let base_alloc = setup.design.baseline(&setup.vehicle);
        let mut evaluator = None;
        let mut duty_evaluator = None;
        let bi = match &setup.duty {
            Some(duty) => {
                duty_evaluator
                    .insert(DutyEvaluator::new(
                        &setup.vehicle,
                        &setup.conditions,
                        duty,
                        &setup.constraints,
                    )?)
                    .evaluate(&base_alloc)?
                    .overall
            }
            None => evaluator
                .insert(
                    Evaluator::new(&setup.vehicle, &setup.conditions, &setup.constraints)?
                        .with_ride_indexes(setup.uses_ride_metrics()),
                )
                .evaluate(&base_alloc)?,
        };
        // A flat road (a custom spectrum of zero amplitude) moves nothing: every index but PI5
        // is 0 for every allocation, so e0_j = 0 and D_j = (e_j − e0_j)/e0_j is 0/0.
        if !bi.pi[..4].iter().all(|&p| p > 0.0) {
            return Err(InputError::new(
                "conditions.road.spectrum",
                format!(
                    "the road gives the vehicle no motion to optimise (baseline PI1..PI4 = {:?}): a study needs a road with some roughness",
                    &bi.pi[..4]
                ),
            ));
        }
        let baseline = Baseline {
            pi: bi.pi,
            ks: base_alloc.ks_n_per_m.clone(),
            cs: base_alloc.cs_ns_per_m.clone(),
            violation: bi.violation,
            max_disp: bi.max_disp.clone(),
            u_equal: None,
            u_expert: None,
            ride: bi.ride,
        };
        let extras = setup.extra.indexes.clone();
        let m = extras.len();
        let weights = if m == 0 {
            [
                WeightVector {
                    w: EQUAL_WEIGHTS,
                    normalised: false,
                    extra: Vec::new(),
                },
                setup.weights.expert()?,
            ]
        } else {
            // Equal weights share 1 over all 5 + m indexes; the expert (or custom) five and
            // the extras' expert weights are normalised together.
            let each = 1.0 / (5 + m) as f64;
            let (field, five) = match &setup.weights.custom {
                Some(c) => ("weights.custom", *c),
                None => ("weights.expert_table", setup.weights.expert_mean()?),
            };
            let ew: Vec<f64> = (0..m).map(|k| setup.extra.expert_weight(k)).collect();
            [
                WeightVector {
                    w: [each; 5],
                    normalised: false,
                    extra: vec![each; m],
                },
                normalise_with_extra(field, &five, &ew)?,
            ]
        };
        if let Some(k) = extras
            .iter()
            .position(|x| bi.extra(*x).is_nan() || bi.extra(*x) <= 0.0)
        {
            return Err(InputError::new(
                format!("extra.indexes[{}]", k + 1),
                format!(
                    "the baseline's {} is {}: an extra index needs a positive value to optimise",
                    extras[k].key(),
                    bi.extra(extras[k])
                ),
            ));
        }
        let sweep_plan = if setup.study.sweep {
            GjbRoad::ALL
                .iter()
                .flat_map(|&r| setup.study.sweep_speeds_kmh.iter().map(move |&v| (r, v)))
                .collect()
        } else {
            Vec::new()
        };
        let mut d = StudyDriver {
            baseline_pos: setup.design.position(&setup.vehicle, &base_alloc),
            setup: setup.clone(),
            phase: Phase::Singles,
            runs: Vec::new(),
            baseline,
            e0: None,
            e0_extra: None,
            extras,
            baseline_ix: bi,
            evaluator,
            duty_evaluator,
            weights,
            repairs: Vec::new(),
            check_passed: None,
            jobs: Default::default(),
            next_id: 1,
            responses: [None, None, None],
            sweep: vec![None; sweep_plan.len()],
            sweep_plan,
            finish_issued: false,
            archive: Archive::default(),
            rated: Vec::new(),
            conditions: None,
            singles_by_condition: Vec::new(),
        };
        d.runs = (0..FIRST_EXTRA + m)
            .map(|_| Run {
                goal: None,
                branches: Vec::new(),
                state: RunState::Waiting,
                evaluations: 0,
                history_before: Vec::new(),
            })
            .collect();
        // The smallest first-pass share must still hold one generation of every restart.
        let allowance = d
            .single_runs()
            .into_iter()
            .filter_map(|r| single_allowance(&d.setup, r))
            .chain(first_pass_allowance(&d.setup))
            .min();
        if let Some(a) = allowance {
            let plan = run_plan(&d.setup, 0, None);
            let least = plan.restarts * plan.particles;
            let n = searches(&d.setup);
            if a < least {
                return Err(InputError::new(
                    "search.budget_evaluations",
                    format!(
                        "is too small: the smallest share of the {n} first-pass searches is {a} evaluations, fewer than one generation of every restart ({least}); allow at least {}",
                        ((n * least) as f64 / (1.0 - REPAIR_RESERVE_FRACTION) / smallest_share(&d.setup) / d.setup.search.length as f64).ceil() + 1.0
                    ),
                ));
            }
        }
        for r in d.single_runs() {
            let start = vec![d.baseline_pos.clone()];
            let goal = d.single_goal(r);
            d.start_run(r, goal, &start, 0, single_allowance(&d.setup, r))?;
        }
        Ok(d)
    }

    /// The single-index searches: PI1..PI5, then the extra indexes'.
    fn single_runs(&self) -> Vec<usize> {
        (0..5)
            .chain(FIRST_EXTRA..FIRST_EXTRA + self.extras.len())
            .collect()
    }

    fn single_goal(&self, r: usize) -> Goal {
        if r < 5 {
            Goal::Single { index: r }
        } else {
            Goal::Extra {
                index: self.extras[r - FIRST_EXTRA],
            }
        }
    }

    /// Value of single-index search `r`'s index in an evaluation.
    fn single_value(&self, r: usize, ix: &Indexes) -> f64 {
        if r < 5 {
            ix.pi[r]
        } else {
            ix.extra(self.extras[r - FIRST_EXTRA])
        }
    }

    fn e0_of(&self, r: usize) -> f64 {
        if r < 5 {
            self.e0.map_or(f64::NAN, |e| e[r])
        } else {
            self.e0_extra
                .as_ref()
                .and_then(|e| e.get(r - FIRST_EXTRA).copied())
                .unwrap_or(f64::NAN)
        }
    }

    fn run_name(&self, r: usize) -> RunName {
        if r < FIRST_EXTRA {
            RunName::ALL[r]
        } else {
            RunName::extra(self.extras[r - FIRST_EXTRA])
        }
    }

    fn extra_terms(&self, k: usize) -> Vec<ExtraTerm> {
        self.extras
            .iter()
            .enumerate()
            .map(|(i, &index)| ExtraTerm {
                index,
                weight: self.weights[k].extra[i],
                e0: self.e0_of(FIRST_EXTRA + i),
            })
            .collect()
    }

    pub fn setup(&self) -> &Setup {
        &self.setup
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    pub fn is_finished(&self) -> bool {
        matches!(self.phase, Phase::Done | Phase::Cancelled)
    }

    /// Stops handing out work; what finished stays in the report.
    pub fn cancel(&mut self) {
        if self.phase != Phase::Done {
            self.phase = Phase::Cancelled;
        }
        self.jobs.clear();
    }

    /// Evaluations spent so far by every search, polish and repair.
    fn spent(&self) -> usize {
        self.runs.iter().map(|r| r.evaluations).sum()
    }

    /// What is left of the robust study's budget after `reserve` more evaluations are held
    /// back, shared among `runs` searches about to start (none for the paper's search).
    fn share_of_budget(&self, reserve: usize, runs: usize) -> Option<usize> {
        (self.setup.search.method == SearchMethod::Robust).then(|| {
            self.setup
                .search
                .budget()
                .saturating_sub(self.spent() + reserve)
                / runs.max(1)
        })
    }

    /// Starts (or restarts) search `r`. `start` holds the points the caller wants tried
    /// first, most important first (the baseline, a better point found elsewhere, the
    /// single-index optima). The paper's search puts them into its one swarm; the robust
    /// search adds the box corners and deals the list round-robin over its restarts, filling
    /// each restart's other particles from its own Latin hypercube.
    fn start_run(
        &mut self,
        r: usize,
        goal: Goal,
        start: &[Vec<f64>],
        round: u64,
        allowance: Option<usize>,
    ) -> Result<(), InputError> {
        let branches = restart_swarms(&self.setup, r, start, round, allowance)?
            .into_iter()
            .map(|(swarm, polish_cap)| new_branch(swarm, polish_cap))
            .collect();
        let run = &mut self.runs[r];
        if !run.branches.is_empty() {
            let h = run.history();
            run.history_before = h;
        }
        run.goal = Some(goal);
        run.branches = branches;
        run.state = RunState::Running;
        Ok(())
    }

    /// Every job that can start now, with at most `max_per_job` allocations each.
    pub fn next_jobs(&mut self, max_per_job: usize) -> Vec<Job> {
        // On a duty cycle each allocation costs one steady evaluation per condition: a job
        // holds fewer, so its run time (progress and cancel granularity) stays the same.
        let n_conditions = self.setup.duty.as_ref().map_or(1, |d| d.conditions.len());
        let chunk = (max_per_job / n_conditions).max(1);
        let mut out = Vec::new();
        if self.is_finished() {
            return out;
        }
        for r in 0..self.runs.len() {
            if self.runs[r].state != RunState::Running {
                continue;
            }
            for b in 0..self.runs[r].branches.len() {
                let branch = &self.runs[r].branches[b];
                if branch.done || branch.outstanding > 0 {
                    continue;
                }
                if let Some(Polish::Travel(polish)) = &branch.polish {
                    let polish = polish.clone();
                    let goal = self.runs[r].goal.clone();
                    let Some(goal) = goal else { continue };
                    let dimension = self.setup.design.bounds(&self.setup.vehicle).dimension();
                    let penalty = ranking_penalty(&goal, dimension);
                    let id = self.issue(Target::TravelPolish { run: r, branch: b });
                    // A duty cycle polishes this way only with one condition (see `tell`).
                    let conditions = match &self.setup.duty {
                        Some(duty) => duty.conditions_of(&self.setup.conditions, 0),
                        None => self.setup.conditions.clone(),
                    };
                    out.push(Job {
                        id,
                        label: self.run_name(r).as_str().to_string(),
                        conditions,
                        task: Task::TravelPolish {
                            polish,
                            goal,
                            penalty,
                            max_evaluations: POLISH_JOB_EVALUATIONS,
                        },
                    });
                    self.runs[r].branches[b].outstanding = 1;
                    continue;
                }
                let positions: Vec<Vec<f64>> = branch.ask().to_vec();
                let n = positions.len();
                self.runs[r].branches[b].results = vec![None; n];
                let mut start = 0;
                while start < n {
                    let end = (start + chunk).min(n);
                    let allocations = positions[start..end]
                        .iter()
                        .map(|x| self.setup.design.allocation(&self.setup.vehicle, x))
                        .collect();
                    let id = self.issue(Target::Particles {
                        run: r,
                        branch: b,
                        start,
                    });
                    out.push(Job {
                        id,
                        label: self.run_name(r).as_str().to_string(),
                        conditions: self.setup.conditions.clone(),
                        task: match &self.setup.duty {
                            Some(duty) => Task::DutyIndexes {
                                duty: duty.clone(),
                                allocations,
                            },
                            None => Task::Indexes {
                                allocations,
                                objective_only: true,
                            },
                        },
                    });
                    self.runs[r].branches[b].outstanding += 1;
                    start = end;
                }
            }
        }
        if self.phase == Phase::Finish && !self.finish_issued {
            self.finish_issued = true;
            out.extend(self.finish_jobs());
        }
        out
    }

    fn issue(&mut self, target: Target) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        self.jobs.insert(id, target);
        id
    }

    fn optimum_alloc(&self, r: usize) -> Option<Allocation> {
        let (c, _) = self.runs[r].best()?;
        Some(
            self.setup
                .design
                .allocation(&self.setup.vehicle, &c.position),
        )
    }

    fn finish_jobs(&mut self) -> Vec<Job> {
        let mut out = Vec::new();
        let base = self.setup.design.baseline(&self.setup.vehicle);
        let allocs = [
            Some(base),
            self.optimum_alloc(EQUAL),
            self.optimum_alloc(EXPERT),
        ];
        let w = crate::response::Window::new(&self.setup.conditions, &self.setup.vehicle);
        let samples = w.periods * w.time_samples_per_period;
        let keep_every = samples.div_ceil(self.setup.study.history_points).max(1);
        for (which, a) in allocs.iter().enumerate() {
            if let Some(a) = a {
                let id = self.issue(Target::Response { which });
                out.push(Job {
                    id,
                    label: ["baseline", "equal", "expert"][which].to_string() + " responses",
                    conditions: self.setup.conditions.clone(),
                    task: Task::Responses {
                        allocation: a.clone(),
                        keep_every,
                    },
                });
            }
        }
        let three: Vec<Allocation> = allocs.iter().flatten().cloned().collect();
        let mut sweep_allocs = three.clone();
        if let (Some(duty), 3) = (self.setup.duty.clone(), three.len()) {
            self.singles_by_condition = (0..duty.conditions.len())
                .map(|c| self.archive.single_optimum(c))
                .collect();
            let singles: Option<Vec<Allocation>> = self
                .singles_by_condition
                .iter()
                .map(|s| {
                    s.map(|(_, k, _)| {
                        self.setup
                            .design
                            .allocation(&self.setup.vehicle, &self.archive.positions[k])
                    })
                })
                .collect();
            if let Some(singles) = singles {
                let id = self.issue(Target::Conditions);
                let mut allocations = three.clone();
                allocations.extend(singles.iter().cloned());
                out.push(Job {
                    id,
                    label: "duty cycle conditions".to_string(),
                    conditions: self.setup.conditions.clone(),
                    task: Task::DutyIndexes { duty, allocations },
                });
                sweep_allocs.push(singles[sweep_condition(&self.setup)].clone());
            }
        }
        if three.len() == 3 {
            for point in 0..self.sweep_plan.len() {
                let (road, speed) = self.sweep_plan[point];
                let mut c = self.setup.conditions.clone();
                c.road.spectrum = Spectrum::Gjb { road };
                c.speed_kmh = speed;
                let id = self.issue(Target::Sweep { point });
                out.push(Job {
                    id,
                    label: format!("sweep {} {speed} km/h", road.name()),
                    conditions: c,
                    task: Task::Indexes {
                        allocations: sweep_allocs.clone(),
                        objective_only: false,
                    },
                });
            }
        }
        out
    }

    /// Hands back a job's output. Unknown or stale ids (after a cancel, or a retried job
    /// that finished twice) are ignored.
    pub fn complete(&mut self, id: u64, output: JobOutput) -> Result<(), InputError> {
        let Some(target) = self.jobs.remove(&id) else {
            return Ok(());
        };
        let output = match (&target, output) {
            // A duty-cycle search job: the swarm sees the mission's indexes, the archive
            // keeps each condition's.
            (Target::Particles { run, branch, start }, JobOutput::DutyIndexes { indexes }) => {
                let br = self.runs[*run]
                    .branches
                    .get(*branch)
                    .ok_or_else(|| InputError::new("job", "no such restart"))?;
                let positions = br.ask();
                if start + indexes.len() > positions.len() {
                    return Err(InputError::new("job", "more results than particles"));
                }
                let mut overall = Vec::with_capacity(indexes.len());
                for (k, ix) in indexes.into_iter().enumerate() {
                    self.archive.positions.push(positions[start + k].clone());
                    self.archive.per_condition.push(
                        ix.per_condition
                            .iter()
                            .map(|c| (c.pi, c.violation))
                            .collect(),
                    );
                    overall.push(ix.overall);
                }
                JobOutput::Indexes { indexes: overall }
            }
            (_, output) => output,
        };
        match (target, output) {
            (Target::Conditions, JobOutput::DutyIndexes { indexes }) => {
                self.conditions = Some(indexes);
            }
            (Target::Particles { run, branch, start }, JobOutput::Indexes { indexes }) => {
                let (goal, br) = self.goal_and_branch(run, branch)?;
                if start + indexes.len() > br.results.len() {
                    return Err(InputError::new("job", "more results than particles"));
                }
                for (k, ix) in indexes.into_iter().enumerate() {
                    br.results[start + k] = Some((goal.value(&ix), ix.violation, ix));
                }
                br.outstanding -= 1;
                if br.outstanding == 0 {
                    self.tell(run, branch)?;
                }
            }
            (Target::TravelPolish { run, branch }, JobOutput::TravelPolish { steps }) => {
                let steps = *steps;
                if self.setup.duty.is_some() {
                    // The one condition's indexes are the mission's (see `tell`).
                    for p in &steps.rated {
                        self.archive.positions.push(p.position.clone());
                        self.archive
                            .per_condition
                            .push(vec![(p.indexes.pi, p.indexes.violation)]);
                    }
                }
                let (goal, br) = self.goal_and_branch(run, branch)?;
                br.results = steps
                    .rated
                    .iter()
                    .map(|p| {
                        Some((
                            goal.value(&p.indexes),
                            p.indexes.violation,
                            p.indexes.clone(),
                        ))
                    })
                    .collect();
                br.polished = Some(steps);
                br.outstanding = 0;
                self.tell(run, branch)?;
            }
            (Target::Response { which }, JobOutput::Responses { responses }) => {
                self.responses[which] = Some(*responses);
            }
            (Target::Sweep { point }, JobOutput::Indexes { indexes }) => {
                if indexes.len() != 3 && indexes.len() != 4 {
                    return Err(InputError::new("job", "a sweep point needs three results"));
                }
                let (road, speed_kmh) = self.sweep_plan[point];
                self.sweep[point] = Some(SweepPoint {
                    road,
                    speed_kmh,
                    baseline: indexes[0].pi,
                    equal: indexes[1].pi,
                    expert: indexes[2].pi,
                    violation: [
                        indexes[0].violation,
                        indexes[1].violation,
                        indexes[2].violation,
                    ],
                    single: indexes.get(3).map(|ix| (ix.pi, ix.violation)),
                });
            }
            _ => return Err(InputError::new("job", "output does not match the job")),
        }
        self.advance()
    }

    /// Run `run`'s goal and its restart `branch`, for a job's output.
    fn goal_and_branch(
        &mut self,
        run: usize,
        branch: usize,
    ) -> Result<(Goal, &mut Branch), InputError> {
        let r = self
            .runs
            .get_mut(run)
            .ok_or_else(|| InputError::new("job", "no such run"))?;
        let goal = r
            .goal
            .clone()
            .ok_or_else(|| InputError::new("job", "run has no goal"))?;
        let br = r
            .branches
            .get_mut(branch)
            .ok_or_else(|| InputError::new("job", "no such restart"))?;
        Ok((goal, br))
    }

    /// How search `r` polishes a restart's best.
    fn polish_maker(&self, r: usize) -> PolishMaker {
        // PI2 is polished over its travel peaks (src/travel_polish.rs), except on a duty
        // cycle of several conditions, whose PI2 is the worst condition's or a mean: there
        // the pattern search stays. One condition is the mission, bit for bit.
        let travel_goal = match &self.runs[r].goal {
            Some(Goal::Single { index: 1 }) => Some(TRAVEL_PENALTY),
            // U per metre of PI2 is at most sqrt(w_2)/e0_2 ≤ 1/e0_2.
            Some(Goal::Fused { e0, .. }) => Some(TRAVEL_PENALTY / e0[1]),
            _ => None,
        };
        let travel_rule = (travel_goal.is_some() && one_condition(&self.setup))
            .then(|| TravelRule::new(&self.setup.vehicle, &self.setup.constraints));
        PolishMaker {
            bounds: self.setup.design.bounds(&self.setup.vehicle),
            travel: travel_rule.map(|rule| (rule, travel_goal.unwrap_or(TRAVEL_PENALTY))),
            initial_step: self.setup.search.polish_initial_step,
            min_step: self.setup.search.polish_min_step,
        }
    }

    /// Continues the best restart of each fused search with a fresh polish from its best,
    /// each capped by half the budget the study has left (robust search only; the polish
    /// never accepts a worse point, so no optimum can come back worse). Whether any goes on.
    fn continue_fused(&mut self) -> Result<bool, InputError> {
        let d = self.setup.design.bounds(&self.setup.vehicle).dimension();
        let Some(allowance) = self.share_of_budget(0, 2) else {
            return Ok(false);
        };
        if allowance < CONTINUATION_STEPS * (1 + d) {
            return Ok(false);
        }
        let mut any = false;
        for r in [EQUAL, EXPERT] {
            let maker = self.polish_maker(r);
            let run = &mut self.runs[r];
            let Some(b) = run.best_branch_index() else {
                continue;
            };
            let br = &mut run.branches[b];
            let (Some((start, _)), Some(old)) = (br.best.clone(), br.polish.as_ref()) else {
                continue;
            };
            let start_value = start.value;
            let p = maker.make(start, allowance)?;
            if p.is_done() {
                continue;
            }
            br.polish_history_before.extend_from_slice(old.history());
            br.continued_from = Some(start_value);
            br.polish = Some(p);
            br.polish_cap = br.polish_evaluations.saturating_add(allowance);
            br.done = false;
            run.state = RunState::Running;
            any = true;
        }
        Ok(any)
    }

    fn tell(&mut self, r: usize, b: usize) -> Result<(), InputError> {
        let maker = self.polish_maker(r);
        let bounds = maker.bounds.clone();
        let run = &mut self.runs[r];
        // What the swarm and the polish rank by; `br.best` keeps the feasibility rules.
        let penalty = run
            .goal
            .as_ref()
            .and_then(|g| ranking_penalty(g, bounds.dimension()));
        let share = RATED_CAP / (5 + self.extras.len()) / run.branches.len().max(1);
        let br = &mut run.branches[b];
        let results = std::mem::take(&mut br.results);
        let polished = br.polished.take();
        let positions = match &polished {
            Some(steps) => steps.rated.iter().map(|p| p.position.clone()).collect(),
            None => br.ask().to_vec(),
        };
        let mut pairs = Vec::with_capacity(results.len());
        // Each restart keeps at most its share of the cap, in its own order, so which designs
        // are kept does not depend on the order the restarts' jobs completed in.
        let keep = self.phase == Phase::Singles && rated_starts(&self.setup);
        for (k, res) in results.into_iter().enumerate() {
            let (value, violation, ix) =
                res.ok_or_else(|| InputError::new("job", "missing particle result"))?;
            pairs.push(penalised((value, violation), penalty));
            if keep
                && br.rated < share
                && ix.violation == 0.0
                && ix.pi.iter().all(|p| p.is_finite())
            {
                br.rated += 1;
                self.rated.push((
                    positions[k].clone(),
                    Indexes {
                        max_disp: Vec::new(),
                        limit_hits: Vec::new(),
                        ..ix.clone()
                    },
                ));
            }
            let cand = Candidate {
                position: positions[k].clone(),
                value,
                violation,
            };
            let better = match &br.best {
                None => !value.is_nan() && !violation.is_nan(),
                Some((best, _)) => cand.is_better_than(best),
            };
            if better {
                br.best = Some((cand, ix));
            }
        }
        match &mut br.polish {
            Some(Polish::Pattern(p)) => {
                run.evaluations += pairs.len();
                br.polish_evaluations += pairs.len();
                p.tell(&pairs)?;
                br.done = p.is_done();
            }
            Some(Polish::Travel(p)) => {
                let steps = polished
                    .ok_or_else(|| InputError::new("job", "missing travel polish answer"))?;
                if steps.polish.evaluations() < p.evaluations()
                    || !steps.polish.is_consistent(&bounds)
                {
                    return Err(InputError::new(
                        "job",
                        "the travel polish came back changed beyond its steps",
                    ));
                }
                let cost = steps.polish.evaluations() - p.evaluations();
                **p = steps.polish;
                run.evaluations += cost;
                br.polish_evaluations += cost;
                br.done = p.is_done();
            }
            None => {
                run.evaluations += pairs.len();
                br.swarm_evaluations += pairs.len();
                br.swarm.tell(&pairs)?;
                if br.swarm.is_done() {
                    br.swarm_best = br.best.as_ref().map(|(c, _)| c.value);
                    br.done = true;
                    // The polish goes on from the swarm's best under the swarm's ranking
                    // (the trade-off front's anchors do the same, a PI2 anchor with the
                    // pattern search).
                    let start = match penalty {
                        Some(_) => br.swarm.best().cloned(),
                        None => br.best.as_ref().map(|(c, _)| c.clone()),
                    };
                    if br.polish_cap > 0 {
                        if let Some(c) = start {
                            let p = maker.make(c, br.polish_cap)?;
                            br.done = p.is_done();
                            br.polish = Some(p);
                        }
                    }
                }
            }
        }
        if run.branches.iter().all(|x| x.done) {
            run.state = RunState::Done;
        }
        Ok(())
    }

    fn all_done(&self, runs: &[usize]) -> bool {
        runs.iter().all(|&r| self.runs[r].state == RunState::Done)
    }

    /// A repair's index number: 1..5, then 6.. for the extra indexes.
    fn index_number(r: usize) -> usize {
        if r < 5 {
            r + 1
        } else {
            6 + (r - FIRST_EXTRA)
        }
    }

    fn run_of_index_number(n: usize) -> usize {
        if n <= 5 {
            n - 1
        } else {
            FIRST_EXTRA + (n - 6)
        }
    }

    fn advance(&mut self) -> Result<(), InputError> {
        match self.phase {
            Phase::Singles if self.all_done(&self.single_runs()) => {
                let e0: [f64; 5] =
                    std::array::from_fn(|j| self.runs[j].best().map_or(f64::NAN, |(c, _)| c.value));
                self.e0 = Some(e0);
                self.e0_extra = Some(
                    (0..self.extras.len())
                        .map(|k| {
                            self.runs[FIRST_EXTRA + k]
                                .best()
                                .map_or(f64::NAN, |(c, _)| c.value)
                        })
                        .collect(),
                );
                let reserve = self.setup.search.budget() as f64 * REPAIR_RESERVE_FRACTION;
                let allowance = self.share_of_budget(reserve as usize, 2);
                self.start_fused(0, allowance)?;
                self.phase = Phase::Fused;
            }
            Phase::Fused if self.all_done(&[EQUAL, EXPERT]) => {
                let repairs = self.find_shortfalls();
                // Repairs and the two fused searches after them share what is left.
                let allowance = self.share_of_budget(0, repairs.len() + 2);
                let least = self.setup.pso.particles;
                if repairs.is_empty() && self.continue_fused()? {
                    self.phase = Phase::Continued;
                } else if repairs.is_empty() || allowance.is_some_and(|a| a < least) {
                    self.check_passed = Some(repairs.is_empty());
                    self.phase = Phase::Finish;
                } else {
                    for (j, from) in &repairs {
                        let start = vec![
                            self.runs[*from]
                                .best()
                                .map(|(c, _)| c.position.clone())
                                .unwrap_or_default(),
                            self.runs[*j]
                                .best()
                                .map(|(c, _)| c.position.clone())
                                .unwrap_or_default(),
                        ];
                        let beaten_by = self.runs[*from]
                            .best()
                            .map_or(f64::NAN, |(_, ix)| self.single_value(*j, ix));
                        self.repairs.push(Repair {
                            index: Self::index_number(*j),
                            e0_before: self.e0_of(*j),
                            beaten_by,
                            found_by: RunName::ALL[*from],
                            e0_after: None,
                        });
                        let goal = self.single_goal(*j);
                        self.start_run(*j, goal, &start, 1, allowance)?;
                    }
                    self.phase = Phase::Repair;
                }
            }
            Phase::Repair if self.all_done(&self.single_runs()) => {
                let mut e0 = self.e0.unwrap_or([f64::NAN; 5]);
                let mut e0_extra = self.e0_extra.clone().unwrap_or_default();
                for rep in &mut self.repairs {
                    let r = Self::run_of_index_number(rep.index);
                    let v = self.runs[r].best().map_or(f64::NAN, |(c, _)| c.value);
                    if r < 5 {
                        e0[r] = v;
                    } else if let Some(x) = e0_extra.get_mut(r - FIRST_EXTRA) {
                        *x = v;
                    }
                    rep.e0_after = Some(v);
                }
                self.e0 = Some(e0);
                self.e0_extra = Some(e0_extra);
                let allowance = self.share_of_budget(0, 2);
                if allowance.is_some_and(|a| a < self.setup.pso.particles) {
                    self.check_passed = Some(self.find_shortfalls().is_empty());
                    self.phase = Phase::Finish;
                } else {
                    self.start_fused(1, allowance)?;
                    self.phase = Phase::Refused;
                }
            }
            Phase::Refused if self.all_done(&[EQUAL, EXPERT]) => {
                if self.continue_fused()? {
                    self.phase = Phase::Continued;
                } else {
                    self.check_passed = Some(self.find_shortfalls().is_empty());
                    self.phase = Phase::Finish;
                }
            }
            Phase::Continued if self.all_done(&[EQUAL, EXPERT]) => {
                self.check_passed = Some(self.find_shortfalls().is_empty());
                self.phase = Phase::Finish;
            }
            Phase::Finish if self.finish_issued && self.jobs.is_empty() => {
                self.phase = Phase::Done;
            }
            _ => {}
        }
        if let Some(e0) = self.e0 {
            let u = |k: usize| {
                fused_with_extra(
                    &self.weights[k].w,
                    &e0,
                    &self.extra_terms(k),
                    &self.baseline_ix,
                )
            };
            let (equal, expert) = (u(0), u(1));
            self.baseline.u_equal = Some(equal);
            self.baseline.u_expert = Some(expert);
        }
        // A finish stage with nothing to do (no sweep, nothing to simulate) ends at once.
        if self.phase == Phase::Finish && !self.finish_issued && self.optimum_alloc(EQUAL).is_none()
        {
            self.phase = Phase::Done;
        }
        Ok(())
    }

    /// Indexes where a fused optimum beat the single-index optimum, with the run that did.
    fn find_shortfalls(&self) -> Vec<(usize, usize)> {
        if self.e0.is_none() {
            return Vec::new();
        }
        let mut out = Vec::new();
        for j in self.single_runs() {
            let e0 = self.e0_of(j);
            let mut best: Option<(f64, usize)> = None;
            for f in [EQUAL, EXPERT] {
                if let Some((c, ix)) = self.runs[f].best() {
                    let v = self.single_value(j, ix);
                    if c.is_feasible() && v < e0 && best.is_none_or(|(b, _)| v < b) {
                        best = Some((v, f));
                    }
                }
            }
            if let Some((_, f)) = best {
                out.push((j, f));
            }
        }
        out
    }

    fn start_fused(&mut self, round: u64, allowance: Option<usize>) -> Result<(), InputError> {
        let e0 = self.e0.unwrap_or([f64::NAN; 5]);
        for (k, r) in [EQUAL, EXPERT].into_iter().enumerate() {
            let mut start = vec![self.baseline_pos.clone()];
            if let Some((c, _)) = self.runs[r].best() {
                start.insert(0, c.position.clone());
            }
            // The robust search also starts from the single-index optima: each is the best
            // corner of the design space for one term of U.
            if self.setup.search.method == SearchMethod::Robust {
                for j in self.single_runs() {
                    if let Some((c, _)) = self.runs[j].best() {
                        start.push(c.position.clone());
                    }
                }
            }
            let goal = Goal::Fused {
                weights: self.weights[k].w,
                e0,
                extra: self.extra_terms(k),
            };
            // ... and from the designs the single-index searches already rated that are best
            // under this U (known only now that e0 is): free starts near the compromise.
            if rated_starts(&self.setup) {
                start.extend(self.best_rated(&goal, FUSED_RATED_STARTS));
            }
            self.start_run(r, goal, &start, round, allowance)?;
        }
        Ok(())
    }

    /// The `n` best distinct designs the single-index searches rated, under `goal`; ties go
    /// to the smaller position in lexicographic order, so the choice does not depend on the
    /// order the jobs completed in.
    fn best_rated(&self, goal: &Goal, n: usize) -> Vec<Vec<f64>> {
        let mut scored: Vec<(f64, &Vec<f64>)> = self
            .rated
            .iter()
            .map(|(x, ix)| (goal.value(ix), x))
            .filter(|(u, _)| u.is_finite())
            .collect();
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then_with(|| lexicographic(a.1, b.1)));
        let mut out: Vec<Vec<f64>> = Vec::with_capacity(n);
        for (_, x) in scored {
            if out.len() == n {
                break;
            }
            if !out.contains(x) {
                out.push(x.clone());
            }
        }
        out
    }

    pub fn progress(&self) -> Progress {
        let mut left = 0;
        let runs: Vec<StageProgress> = self
            .runs
            .iter()
            .enumerate()
            .map(|(r, run)| {
                let (restarts, particles, per_branch_it, polish_cap) = search_shape(&self.setup, r);
                let iteration: usize = run.branches.iter().map(|b| b.swarm.iteration()).sum();
                left += match run.state {
                    RunState::Waiting => restarts * (per_branch_it * particles + polish_cap),
                    RunState::Running => run
                        .branches
                        .iter()
                        .map(|b| {
                            let cap = b.swarm.settings().max_iterations;
                            (cap - b.swarm.iteration().min(cap)) * b.swarm.particle_count()
                                + b.polish_cap.saturating_sub(b.polish_evaluations)
                        })
                        .sum(),
                    RunState::Done => 0,
                };
                StageProgress {
                    name: self.run_name(r).as_str().to_string(),
                    state: run.state,
                    iteration,
                    max_iterations: restarts * per_branch_it,
                    best: run.best().map(|(c, _)| c.value),
                    evaluations: run.evaluations,
                }
            })
            .collect();
        Progress {
            phase: self.phase,
            evaluations: runs.iter().map(|p| p.evaluations).sum(),
            evaluations_left_at_most: left,
            runs,
            finish_done: self.responses.iter().flatten().count()
                + self.sweep.iter().flatten().count()
                + usize::from(self.conditions.is_some()),
            finish_total: 3 + self.sweep_plan.len() + usize::from(self.setup.duty.is_some()),
        }
    }

    fn certificate(&self, run: &Run) -> Option<Certificate> {
        let finals: Vec<&Candidate> = run
            .branches
            .iter()
            .map(|b| b.best.as_ref().map(|(c, _)| c))
            .collect::<Option<_>>()?;
        let (best, _) = run.best()?;
        let winner = run.best_branch()?;
        let values: Vec<f64> = finals.iter().map(|c| c.value).collect();
        let feasible: Vec<bool> = finals.iter().map(|c| c.is_feasible()).collect();
        let worst = values
            .iter()
            .fold(best.value, |m, &v| if v > m { v } else { m });
        let scale = best.value.abs().max(f64::MIN_POSITIVE);
        let spread_percent = 100.0 * (worst - best.value) / scale;
        let swarm_best = winner.swarm_best.unwrap_or(best.value);
        let gain = 100.0 * (swarm_best - best.value) / swarm_best.abs().max(f64::MIN_POSITIVE);
        Some(Certificate {
            method: self.setup.search.method,
            restarts: run.branches.len(),
            restart_values: values,
            agrees: feasible.iter().all(|&f| f) && spread_percent <= SPREAD_WARNING_PERCENT,
            restart_feasible: feasible,
            best: best.value,
            worst,
            spread_percent,
            search_evaluations: run.branches.iter().map(|b| b.swarm_evaluations).sum(),
            polish_evaluations: run.branches.iter().map(|b| b.polish_evaluations).sum(),
            swarm_best,
            polish_improved: best.value < swarm_best,
            polish_gain_percent: gain,
            continued_from: run.branches.iter().find_map(|b| b.continued_from),
        })
    }

    fn optimum(&self, r: usize) -> Option<Optimum> {
        let run = &self.runs[r];
        let (c, ix) = run.best()?;
        let a = self
            .setup
            .design
            .allocation(&self.setup.vehicle, &c.position);
        let full = match (&self.evaluator, &self.duty_evaluator) {
            (Some(ev), _) => Some(ev.evaluate(&a).ok()?),
            (None, Some(duty)) => Some(duty.evaluate(&a).ok()?.overall),
            (None, None) => None,
        };
        let ix = full.as_ref().unwrap_or(ix);
        let swarm = &run.best_branch()?.swarm;
        let history = run.history();
        Some(Optimum {
            name: self.run_name(r),
            ride: ix.ride,
            pi: ix.pi,
            ks: a.ks_n_per_m,
            cs: a.cs_ns_per_m,
            u: matches!(run.goal, Some(Goal::Fused { .. })).then_some(c.value),
            value: c.value,
            violation: c.violation,
            max_disp: ix.max_disp.clone(),
            iterations: history.len(),
            history,
            stop_reason: swarm.stop_reason(),
            evaluations: run.evaluations,
            certificate: self.certificate(run),
            restart_histories: run.branches.iter().map(Branch::history).collect(),
        })
    }

    pub fn report(&self) -> StudyReport {
        let fused_done = self.check_passed.is_some();
        let equal = fused_done.then(|| self.optimum(EQUAL)).flatten();
        let expert = fused_done.then(|| self.optimum(EXPERT)).flatten();
        let table3 = match (&equal, &expert) {
            (Some(e), Some(x)) => {
                let mut t = Table3::new(self.baseline.pi, e.pi, x.pi);
                let of =
                    |o: &Optimum, k: usize| o.ride.map_or(f64::NAN, |r| self.extras[k].value(&r));
                t.extra = (0..self.extras.len())
                    .map(|k| {
                        Table3Extra::new(
                            self.extras[k],
                            self.baseline_ix.extra(self.extras[k]),
                            of(e, k),
                            of(x, k),
                        )
                    })
                    .collect();
                Some(t)
            }
            _ => None,
        };
        let modes_of = |o: &Option<Optimum>| {
            o.as_ref().and_then(|o| {
                let a = Allocation {
                    ks_n_per_m: o.ks.clone(),
                    cs_ns_per_m: o.cs.clone(),
                };
                Model::new(&self.setup.vehicle, &a).ok().map(|m| m.modes())
            })
        };
        let base_alloc = self.setup.design.baseline(&self.setup.vehicle);
        let singles_final = matches!(
            self.phase,
            Phase::Fused | Phase::Refused | Phase::Continued | Phase::Finish | Phase::Done
        ) || (self.phase == Phase::Cancelled && self.e0.is_some());
        StudyReport {
            setup: self.setup.clone(),
            complete: self.phase == Phase::Done,
            cancelled: self.phase == Phase::Cancelled,
            baseline: self.baseline.clone(),
            e0: self.e0,
            singles: (0..5)
                .map(|j| {
                    (singles_final || self.runs[j].state == RunState::Done)
                        .then(|| self.optimum(j))
                        .flatten()
                })
                .collect(),
            modes: ModalSet {
                baseline: Model::new(&self.setup.vehicle, &base_alloc)
                    .map(|m| m.modes())
                    .unwrap_or_default(),
                equal: modes_of(&equal),
                expert: modes_of(&expert),
            },
            equal,
            expert,
            weights_equal: self.weights[0].clone(),
            weights_expert: self.weights[1].clone(),
            table3,
            repairs: self.repairs.clone(),
            check_passed: self.check_passed,
            responses: ResponseSet {
                baseline: self.responses[0].clone(),
                equal: self.responses[1].clone(),
                expert: self.responses[2].clone(),
            },
            sweep: self
                .setup
                .study
                .sweep
                .then(|| self.sweep.iter().flatten().cloned().collect()),
            duty: self.duty_report(),
            extra_indexes: self.extras.clone(),
            e0_extra: self.e0_extra.clone().filter(|e| !e.is_empty()),
            extra_singles: (FIRST_EXTRA..FIRST_EXTRA + self.extras.len())
                .map(|r| {
                    (singles_final || self.runs[r].state == RunState::Done)
                        .then(|| self.optimum(r))
                        .flatten()
                })
                .collect(),
        }
    }

    fn duty_report(&self) -> Option<DutyReport> {
        let duty = self.setup.duty.as_ref()?;
        let shares = duty.shares().ok()?;
        let mut conditions = Vec::new();
        if let Some(rated) = &self.conditions {
            for (c, cond) in duty.conditions.iter().enumerate() {
                let Some((e0, k, u)) = self.singles_by_condition.get(c).copied().flatten() else {
                    continue;
                };
                let on = |i: usize| rated.get(i).map(|ix| &ix.per_condition[c]);
                let (Some(base), Some(eq), Some(ex), Some(single)) =
                    (on(0), on(1), on(2), on(3 + c))
                else {
                    continue;
                };
                let a = self
                    .setup
                    .design
                    .allocation(&self.setup.vehicle, &self.archive.positions[k]);
                conditions.push(ConditionReport {
                    road: cond.road.clone(),
                    speed_kmh: cond.speed_kmh,
                    share: shares.share[c],
                    table3: Table3::new(base.pi, eq.pi, ex.pi),
                    violation: [base.violation, eq.violation, ex.violation],
                    single: SingleConditionOptimum {
                        pi: single.pi,
                        ks: a.ks_n_per_m,
                        cs: a.cs_ns_per_m,
                        violation: single.violation,
                        e0,
                        u,
                    },
                    robust_u: fused(&EQUAL_WEIGHTS, &e0, &eq.pi),
                });
            }
        }
        Some(DutyReport {
            sweep_condition: sweep_condition(&self.setup),
            shares,
            aggregate: duty.aggregate,
            conditions,
        })
    }
}
