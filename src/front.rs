//! The trade-off (Pareto) front of two indexes, by an ε-constraint sweep over the existing
//! swarm (docs/MODEL.md, "Trade-off front", says why this method).
//!
//! Stage 1, two anchor searches: minimise index x alone and index y alone (the two
//! single-index optima). Stage 2, `points − 2` sweep searches: for ε_k evenly spaced between
//! the anchors' x values, minimise y subject to `x ≤ ε_k`. The ε bound is one more
//! constraint, so the swarm's feasibility rules (SPEC §5) handle it: its excess, relative to
//! ε_k, adds to the physical violation. Every search is an ordinary [`Swarm`] driven by
//! ask/tell, seeded from the run number, so the sweep searches are independent of each other.
//!
//! Every feasible point any search evaluates goes into that search's archive of
//! non-dominated (x, y) points; the front is chosen from the union of the archives (for each
//! ε_k the lowest y with `x ≤ ε_k`), then filtered to the non-dominated set. A generation is
//! told to its swarm only when all of it is back, stage 2 starts only when both anchors are
//! done, and archives merge in run order, so the front is the same bits for any number of
//! threads or workers and any completion order.
//!
//! The driver never evaluates anything itself: callers take [`Batch`]es of positions, rate
//! them with any [`Rater`] (one condition, or a duty cycle) and hand the [`Rating`]s back.

use crate::duty::DutyEvaluator;
use crate::error::InputError;
use crate::objective::Design;
use crate::pso::{
    is_feasible, penalised, travel_penalty, Bounds, PatternSearch, PsoSettings, SearchMethod,
    SearchSettings, Swarm,
};
use crate::response::Evaluator;
use crate::setup::Setup;
use crate::vehicle::{Allocation, Vehicle};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Fewest and most points a front may have.
pub const MIN_POINTS: usize = 20;
pub const MAX_POINTS: usize = 50;

/// What the front is of, and how hard each sweep search works.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrontSettings {
    /// Index on the x axis, 1..5 (default PI1, driver acceleration).
    pub x_pi: usize,
    /// Index on the y axis, 1..5 (default PI5, dynamic load).
    pub y_pi: usize,
    /// Searches, and so the most points the front has: two anchors plus `points − 2` sweeps.
    pub points: usize,
    /// Generation cap of each sweep search, at most the anchors' cap (the anchors use the
    /// setup's PSO settings). A
    /// sweep search starts from the anchors and from the best archived point for its ε, so
    /// it needs fewer generations than a search from scratch.
    pub sweep_iterations: usize,
    /// Stall window of each sweep search (generations).
    pub sweep_stall_iterations: usize,
}

impl Default for FrontSettings {
    fn default() -> Self {
        FrontSettings {
            x_pi: 1,
            y_pi: 5,
            points: 30,
            sweep_iterations: 60,
            sweep_stall_iterations: 20,
        }
    }
}

impl FrontSettings {
    pub fn validate(&self) -> Result<(), InputError> {
        for (name, v) in [("front.x_pi", self.x_pi), ("front.y_pi", self.y_pi)] {
            if !(1..=5).contains(&v) {
                return Err(InputError::new(
                    name,
                    format!("must be an index number from 1 to 5 (PI1..PI5), got {v}"),
                ));
            }
        }
        if self.x_pi == self.y_pi {
            return Err(InputError::new(
                "front.y_pi",
                format!(
                    "must differ from front.x_pi (both are PI{}): a front needs two indexes",
                    self.x_pi
                ),
            ));
        }
        if !(MIN_POINTS..=MAX_POINTS).contains(&self.points) {
            return Err(InputError::new(
                "front.points",
                format!(
                    "must be a whole number from {MIN_POINTS} to {MAX_POINTS}, got {}",
                    self.points
                ),
            ));
        }
        if !(1..=100_000).contains(&self.sweep_iterations) {
            return Err(InputError::new(
                "front.sweep_iterations",
                format!(
                    "must be a whole number from 1 to 100000, got {}",
                    self.sweep_iterations
                ),
            ));
        }
        if !(1..=100_000).contains(&self.sweep_stall_iterations) {
            return Err(InputError::new(
                "front.sweep_stall_iterations",
                format!(
                    "must be a whole number from 1 to 100000, got {}",
                    self.sweep_stall_iterations
                ),
            ));
        }
        Ok(())
    }
}

/// What a rater says about one position: PI1..PI5 and the constraint violation (≤ 0
/// feasible). A failed evaluation is NaN, which ranks last.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rating {
    pub pi: [f64; 5],
    pub violation: f64,
}

impl Rating {
    pub const FAILED: Rating = Rating {
        pi: [f64::NAN; 5],
        violation: f64::NAN,
    };
}

/// Rates a position of the design space: one condition, a duty cycle, or a test function.
pub trait Rater {
    fn rate(&self, position: &[f64]) -> Rating;

    /// Rates a batch, in order: bit for bit what [`Rater::rate`] gives each position (a
    /// rater may share scratch space across the batch).
    fn rate_batch(&self, positions: &[Vec<f64>]) -> Vec<Rating> {
        positions.iter().map(|x| self.rate(x)).collect()
    }
}

impl<F: Fn(&[f64]) -> Rating> Rater for F {
    fn rate(&self, position: &[f64]) -> Rating {
        self(position)
    }
}

/// The model's rater: a position becomes an allocation by the design, then one condition's
/// or the duty cycle's steady indexes. An allocation the model refuses (a wheel lifted off)
/// rates as failed.
#[derive(Debug, Clone)]
pub enum ModelRater {
    Single {
        evaluator: Box<Evaluator>,
        design: Design,
    },
    Duty {
        evaluator: Box<DutyEvaluator>,
        design: Design,
        vehicle: Box<Vehicle>,
    },
}

impl ModelRater {
    /// The rater a study of `setup` rates with: the setup's conditions with the sized settling
    /// window (as every study job uses), its duty cycle when it has one, its constraints
    /// (ride limits included, as the study checks them), so the front's anchors aim at the
    /// study's single-index optima e0.
    pub fn for_setup(setup: &Setup) -> Result<ModelRater, InputError> {
        setup.validate()?;
        let run = setup.run_conditions()?;
        Ok(match &setup.duty {
            Some(duty) => ModelRater::Duty {
                evaluator: Box::new(DutyEvaluator::new(
                    &setup.vehicle,
                    &run,
                    duty,
                    &setup.constraints,
                )?),
                design: setup.design.clone(),
                vehicle: Box::new(setup.vehicle.clone()),
            },
            None => ModelRater::Single {
                evaluator: Box::new(
                    Evaluator::new(&setup.vehicle, &run, &setup.constraints)?
                        .with_ride_indexes(setup.uses_ride_metrics()),
                ),
                design: setup.design.clone(),
            },
        })
    }

    pub fn allocation(&self, position: &[f64]) -> Allocation {
        match self {
            ModelRater::Single { evaluator, design } => {
                design.allocation(&evaluator.vehicle, position)
            }
            ModelRater::Duty {
                design, vehicle, ..
            } => design.allocation(vehicle, position),
        }
    }
}

impl Rater for ModelRater {
    fn rate(&self, position: &[f64]) -> Rating {
        let a = self.allocation(position);
        let ix = match self {
            // A rating is PI1..PI5 and the violation only: the objective path gives their bits.
            ModelRater::Single { evaluator, .. } => evaluator.evaluate_objective(&a),
            ModelRater::Duty { evaluator, .. } => evaluator.evaluate(&a).map(|d| d.overall),
        };
        match ix {
            Ok(ix) => Rating {
                pi: ix.pi,
                violation: ix.violation,
            },
            Err(_) => Rating::FAILED,
        }
    }

    fn rate_batch(&self, positions: &[Vec<f64>]) -> Vec<Rating> {
        match self {
            ModelRater::Single { evaluator, design } => {
                let allocs: Vec<Allocation> = positions
                    .iter()
                    .map(|x| design.allocation(&evaluator.vehicle, x))
                    .collect();
                evaluator
                    .evaluate_objective_batch(&allocs)
                    .into_iter()
                    .map(|ix| match ix {
                        Ok(ix) => Rating {
                            pi: ix.pi,
                            violation: ix.violation,
                        },
                        Err(_) => Rating::FAILED,
                    })
                    .collect()
            }
            ModelRater::Duty { .. } => positions.iter().map(|x| self.rate(x)).collect(),
        }
    }
}

/// One evaluated, feasible design on the (x, y) plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontPoint {
    pub position: Vec<f64>,
    pub pi: [f64; 5],
    pub violation: f64,
}

/// Whether `a` dominates `b` in (x, y): no worse in both, better in one.
pub fn dominates(a: [f64; 2], b: [f64; 2]) -> bool {
    a[0] <= b[0] && a[1] <= b[1] && (a[0] < b[0] || a[1] < b[1])
}

/// The non-dominated subset of `points` (by `key`), sorted by x ascending (so y descending).
/// Of points with equal (x, y) the first in input order stays, so the result depends only on
/// the input order.
pub fn non_dominated<T: Clone>(points: &[T], key: impl Fn(&T) -> [f64; 2]) -> Vec<T> {
    let mut idx: Vec<usize> = (0..points.len())
        .filter(|&i| key(&points[i]).iter().all(|v| v.is_finite()))
        .collect();
    // x ascending, then y ascending, then input order: a stable, total order.
    idx.sort_by(|&a, &b| {
        let (ka, kb) = (key(&points[a]), key(&points[b]));
        ka[0]
            .total_cmp(&kb[0])
            .then(ka[1].total_cmp(&kb[1]))
            .then(a.cmp(&b))
    });
    let mut out = Vec::new();
    let mut best_y = f64::INFINITY;
    for i in idx {
        let y = key(&points[i])[1];
        // After the sort, a point is dominated exactly when an earlier one has y ≤ its y.
        if y < best_y {
            best_y = y;
            out.push(points[i].clone());
        }
    }
    out
}

/// Area of the (x, y) region dominated by `points` and bounded by `reference` (both minimised).
/// Points not strictly better than the reference in both coordinates add nothing.
pub fn hypervolume(points: &[[f64; 2]], reference: [f64; 2]) -> f64 {
    let inside: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|p| p[0] < reference[0] && p[1] < reference[1])
        .collect();
    let front = non_dominated(&inside, |p| *p);
    let mut area = 0.0;
    for (k, p) in front.iter().enumerate() {
        let x_next = front.get(k + 1).map_or(reference[0], |q| q[0]);
        area += (x_next - p[0]) * (reference[1] - p[1]);
    }
    area
}

/// A batch of positions for a worker to rate, in the order [`FrontDriver::complete`] wants
/// the ratings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Batch {
    pub id: u64,
    /// Which search it serves (0, 1 the anchors; then the sweeps), for progress displays.
    pub run: usize,
    pub positions: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Goal {
    /// Minimise one index (0-based) alone.
    Anchor { index: usize },
    /// Minimise y subject to `x ≤ epsilon`.
    Sweep { epsilon: f64 },
}

/// What drives one search: a swarm, or (for an anchor after its swarm) the study's pattern
/// search polishing the swarm's best.
#[derive(Debug, Clone)]
enum Optimizer {
    Swarm(Box<Swarm>),
    Pattern(Box<PatternSearch>),
}

impl Optimizer {
    fn ask(&self) -> &[Vec<f64>] {
        match self {
            Optimizer::Swarm(s) => s.ask(),
            Optimizer::Pattern(p) => p.ask(),
        }
    }

    fn is_done(&self) -> bool {
        match self {
            Optimizer::Swarm(s) => s.is_done(),
            Optimizer::Pattern(p) => p.is_done(),
        }
    }

    fn tell(&mut self, pairs: &[(f64, f64)]) -> Result<(), InputError> {
        match self {
            Optimizer::Swarm(s) => s.tell(pairs),
            Optimizer::Pattern(p) => p.tell(pairs),
        }
    }
}

/// The pattern-search polish an anchor gets after its swarm, as the study's robust search
/// polishes each restart (`SearchSettings`): first and last step as fractions of each
/// variable's range, and the evaluation cap.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Polish {
    initial_step: f64,
    min_step: f64,
    max_evaluations: usize,
}

#[derive(Debug, Clone)]
struct Search {
    goal: Goal,
    swarm: Optimizer,
    /// The pattern search this search's swarm hands over to when it stops (anchors only);
    /// `None` once handed over, or for none.
    polish: Option<Polish>,
    results: Vec<Option<Rating>>,
    outstanding: usize,
    archive: Vec<FrontPoint>,
    evaluations: usize,
    /// An anchor ranks as the study's search of its index does ([`travel_penalty`]).
    penalty: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrontPhase {
    Anchors,
    Sweep,
    /// An anchor re-runs from a better extreme that a sweep search found on the way.
    Polish,
    Done,
    Cancelled,
}

/// Progress for a progress bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontProgress {
    pub phase: FrontPhase,
    pub searches_done: usize,
    pub searches: usize,
    pub evaluations: usize,
}

/// One point of the reported front, as the CLI's JSON and the page show it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontPointReport {
    /// PI1..PI5 (steady state; over a duty cycle, the mission's aggregated values).
    pub pi: [f64; 5],
    /// Per-wheel stiffness (N/m) and damping (N s/m).
    pub ks: Vec<f64>,
    pub cs: Vec<f64>,
    pub violation: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrontReport {
    pub x_pi: usize,
    pub y_pi: usize,
    /// Non-dominated points, x ascending.
    pub points: Vec<FrontPointReport>,
    /// Area dominated by the front up to the reference, in (x unit) × (y unit).
    pub hypervolume: f64,
    /// The hypervolume's reference point: the baseline's (x, y).
    pub reference: [f64; 2],
    /// The baseline's PI1..PI5 and violation.
    pub baseline_pi: [f64; 5],
    pub baseline_violation: f64,
    /// The front's extremes: the lowest x and the lowest y of any feasible point evaluated
    /// (the anchors' optima, after polishing); `None` if nothing feasible was found.
    pub e0_x: Option<f64>,
    pub e0_y: Option<f64>,
    /// The ε bounds of the sweep searches.
    pub epsilons: Vec<f64>,
    pub evaluations: usize,
    pub complete: bool,
}

/// splitmix64 of the seed and the search number: independent, reproducible streams.
fn search_seed(seed: u64, run: usize) -> u64 {
    let mut z = seed
        .wrapping_add(0xF0E1_D2C3_B4A5_9687)
        .wrapping_add((run as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The ε-constraint sweep as a job state machine, like the study's driver.
pub struct FrontDriver {
    settings: FrontSettings,
    pso: PsoSettings,
    bounds: Bounds,
    seed: u64,
    baseline: Vec<f64>,
    baseline_rating: Rating,
    searches: Vec<Search>,
    phase: FrontPhase,
    jobs: BTreeMap<u64, (usize, usize)>,
    next_id: u64,
    epsilons: Vec<f64>,
    polish: Option<Polish>,
}

impl FrontDriver {
    /// `pso` drives the anchors (the sweeps take its particles and coefficients with the
    /// front's own generation cap); `baseline` is a position that starts every anchor search
    /// (with the box's two corners) and whose rating is the hypervolume reference; `anchor_hints` are extra starting points
    /// for the x and the y anchor (for instance a study's single-index optima).
    pub fn new(
        settings: &FrontSettings,
        pso: &PsoSettings,
        bounds: &Bounds,
        seed: u64,
        baseline: &[f64],
        baseline_rating: Rating,
        anchor_hints: [&[Vec<f64>]; 2],
    ) -> Result<FrontDriver, InputError> {
        settings.validate()?;
        pso.validate()?;
        bounds.validate()?;
        let mut d = FrontDriver {
            settings: settings.clone(),
            pso: pso.clone(),
            bounds: bounds.clone(),
            seed,
            baseline: baseline.to_vec(),
            baseline_rating,
            searches: Vec::new(),
            phase: FrontPhase::Anchors,
            jobs: BTreeMap::new(),
            next_id: 1,
            epsilons: Vec::new(),
            polish: None,
        };
        for (k, index) in [settings.x_pi - 1, settings.y_pi - 1]
            .into_iter()
            .enumerate()
        {
            // The box's two corners as well: a single-index optimum of a suspension often
            // sits on the bounds (the softest, least damped design for PI1), and a swarm
            // spread uniformly over the box rarely lands on a corner in 12 or 24 dimensions.
            let mut start = vec![baseline.to_vec(), bounds.lo.clone(), bounds.hi.clone()];
            start.extend(anchor_hints[k].iter().cloned());
            start.truncate(pso.particles);
            let swarm =
                Swarm::with_seeds(pso.clone(), bounds.clone(), search_seed(seed, k), &start)?;
            d.searches.push(Search::new(Goal::Anchor { index }, swarm));
        }
        Ok(d)
    }

    /// The front of `setup`'s design space as `rater` (normally [`ModelRater::for_setup`])
    /// rates it: the setup's PSO settings drive the anchors, its road seed seeds every
    /// search, its baseline allocation is the reference. `anchor_hints` as in [`FrontDriver::new`].
    pub fn for_setup(
        setup: &Setup,
        settings: &FrontSettings,
        rater: &dyn Rater,
        anchor_hints: [&[Vec<f64>]; 2],
    ) -> Result<FrontDriver, InputError> {
        let base = setup
            .design
            .position(&setup.vehicle, &setup.design.baseline(&setup.vehicle));
        let mut d = FrontDriver::new(
            settings,
            &setup.pso,
            &setup.design.bounds(&setup.vehicle),
            setup.conditions.seed,
            &base,
            rater.rate(&base),
            anchor_hints,
        )?
        .with_polish(&setup.search);
        // The anchors are the study's own first-pass e0 searches of the two indexes (same
        // seeds, restarts, starts and polish), so the front's ends reach at least the e0 that
        // pass finds. An anchor given hints keeps its own swarm from them as well.
        let mut k = 0;
        d.searches.retain(|_| {
            k += 1;
            !anchor_hints[k - 1].is_empty()
        });
        for index in [settings.x_pi - 1, settings.y_pi - 1] {
            for (swarm, cap) in crate::study::single_index_swarms(setup, index)? {
                let mut search = Search::new(Goal::Anchor { index }, swarm);
                search.polish = d.polish.filter(|_| cap > 0).map(|p| Polish {
                    max_evaluations: cap,
                    ..p
                });
                d.searches.push(search);
            }
        }
        Ok(d)
    }

    /// Polishes each anchor's swarm optimum with the pattern search of a robust study
    /// (`search`'s step sizes and its per-variable evaluation cap), so the front's two ends
    /// are found as the study finds e0; the paper's plain search has no polish, nor then do
    /// the anchors.
    pub fn with_polish(mut self, search: &SearchSettings) -> FrontDriver {
        self.polish = match search.method {
            SearchMethod::Robust if search.polish_evaluations_per_variable > 0 => Some(Polish {
                initial_step: search.polish_initial_step,
                min_step: search.polish_min_step,
                max_evaluations: search.polish_evaluations_per_variable * self.bounds.dimension(),
            }),
            _ => None,
        };
        self
    }

    pub fn settings(&self) -> &FrontSettings {
        &self.settings
    }

    pub fn phase(&self) -> FrontPhase {
        self.phase
    }

    pub fn is_finished(&self) -> bool {
        matches!(self.phase, FrontPhase::Done | FrontPhase::Cancelled)
    }

    pub fn cancel(&mut self) {
        if self.phase != FrontPhase::Done {
            self.phase = FrontPhase::Cancelled;
        }
        self.jobs.clear();
    }

    fn xy(&self, pi: &[f64; 5]) -> [f64; 2] {
        [pi[self.settings.x_pi - 1], pi[self.settings.y_pi - 1]]
    }

    /// Every batch that can start now, at most `max_per_batch` positions each.
    pub fn next_batches(&mut self, max_per_batch: usize) -> Vec<Batch> {
        let chunk = max_per_batch.max(1);
        let mut out = Vec::new();
        if self.is_finished() {
            return out;
        }
        for r in 0..self.searches.len() {
            let s = &self.searches[r];
            if s.swarm.is_done() || s.outstanding > 0 {
                continue;
            }
            let positions = s.swarm.ask().to_vec();
            let n = positions.len();
            self.searches[r].results = vec![None; n];
            let mut start = 0;
            while start < n {
                let end = (start + chunk).min(n);
                let id = self.next_id;
                self.next_id += 1;
                self.jobs.insert(id, (r, start));
                out.push(Batch {
                    id,
                    run: r,
                    positions: positions[start..end].to_vec(),
                });
                self.searches[r].outstanding += 1;
                start = end;
            }
        }
        out
    }

    /// Hands back a batch's ratings. Unknown or stale ids are ignored.
    pub fn complete(&mut self, id: u64, ratings: &[Rating]) -> Result<(), InputError> {
        let Some((r, start)) = self.jobs.remove(&id) else {
            return Ok(());
        };
        let s = &mut self.searches[r];
        if start + ratings.len() > s.results.len() {
            return Err(InputError::new("ratings", "more ratings than positions"));
        }
        for (k, &rt) in ratings.iter().enumerate() {
            s.results[start + k] = Some(rt);
        }
        s.outstanding -= 1;
        if s.outstanding == 0 {
            let (x, y) = (self.settings.x_pi - 1, self.settings.y_pi - 1);
            self.searches[r].tell(x, y)?;
            self.searches[r].start_polish_if_due(&self.bounds)?;
        }
        self.advance()
    }

    fn advance(&mut self) -> Result<(), InputError> {
        let all_done = |d: &FrontDriver| d.searches.iter().all(|s| s.swarm.is_done());
        match self.phase {
            FrontPhase::Anchors if all_done(self) => {
                self.start_sweep()?;
                self.phase = if self.searches.len() > 2 {
                    FrontPhase::Sweep
                } else {
                    FrontPhase::Done
                };
            }
            FrontPhase::Sweep if all_done(self) => {
                self.phase = if self.start_polish()? {
                    FrontPhase::Polish
                } else {
                    FrontPhase::Done
                };
            }
            FrontPhase::Polish if all_done(self) => self.phase = FrontPhase::Done,
            _ => {}
        }
        Ok(())
    }

    /// An anchor's optimum: of the merged archives (feasible, non-dominated, x ascending) of
    /// every search of that anchor (its restarts and re-runs), the lowest x for the x anchor
    /// (k = 0), the lowest y for the y anchor; `None` if they found nothing feasible. Of equal
    /// optima it is the one better in the other index.
    fn anchor_best(&self, k: usize) -> Option<FrontPoint> {
        let index = [self.settings.x_pi - 1, self.settings.y_pi - 1][k];
        let all: Vec<FrontPoint> = self
            .searches
            .iter()
            .filter(|s| s.goal == Goal::Anchor { index })
            .flat_map(|s| s.archive.iter().cloned())
            .collect();
        let archive = non_dominated(&all, |p| self.xy(&p.pi));
        if k == 0 {
            archive.first().cloned()
        } else {
            archive.last().cloned()
        }
    }

    fn merged_archive(&self) -> Vec<FrontPoint> {
        let all: Vec<FrontPoint> = self
            .searches
            .iter()
            .flat_map(|s| s.archive.iter().cloned())
            .collect();
        non_dominated(&all, |p| self.xy(&p.pi))
    }

    fn start_sweep(&mut self) -> Result<(), InputError> {
        let (Some(a), Some(b)) = (self.anchor_best(0), self.anchor_best(1)) else {
            return Ok(());
        };
        let (xa, xb) = (self.xy(&a.pi)[0], self.xy(&b.pi)[0]);
        if xb <= xa {
            // One design is best in both: the front is that point.
            return Ok(());
        }
        let archive = self.merged_archive();
        let n = self.settings.points;
        let mut sweep = self.pso.clone();
        // A sweep search never runs longer than the anchors.
        sweep.max_iterations = self.settings.sweep_iterations.min(self.pso.max_iterations);
        sweep.stall_iterations = self.settings.sweep_stall_iterations;
        let rough: Vec<[f64; 2]> = archive.iter().map(|p| self.xy(&p.pi)).collect();
        let (ya, yb) = (self.xy(&a.pi)[1], self.xy(&b.pi)[1]);
        for eps in arc_epsilons(&rough, [xa, ya], [xb, yb], n - 2) {
            self.epsilons.push(eps);
            let mut start = Vec::new();
            if let Some(p) = best_under(&archive, |p| self.xy(&p.pi), eps) {
                start.push(p.position.clone());
            }
            start.push(a.position.clone());
            start.push(b.position.clone());
            start.truncate(sweep.particles);
            let run = self.searches.len();
            let swarm = Swarm::with_seeds(
                sweep.clone(),
                self.bounds.clone(),
                search_seed(self.seed, run),
                &start,
            )?;
            self.searches
                .push(Search::new(Goal::Sweep { epsilon: eps }, swarm));
        }
        Ok(())
    }

    /// After the sweep: an anchor whose optimum a sweep search beat on the way (the merged
    /// archive's extreme is better in the anchor's own index) re-runs from that point and from
    /// its own best, as the study repairs a single-index search. Returns whether any did.
    fn start_polish(&mut self) -> Result<bool, InputError> {
        let archive = self.merged_archive();
        let extremes = [archive.first().cloned(), archive.last().cloned()];
        let mut any = false;
        for k in 0..2 {
            let (Some(ext), Some(own)) = (&extremes[k], self.anchor_best(k)) else {
                continue;
            };
            if self.xy(&ext.pi)[k] >= self.xy(&own.pi)[k] {
                continue;
            }
            let index = [self.settings.x_pi - 1, self.settings.y_pi - 1][k];
            let start = [ext.position.clone(), own.position.clone()];
            let run = self.searches.len();
            let swarm = Swarm::with_seeds(
                self.pso.clone(),
                self.bounds.clone(),
                search_seed(self.seed, run),
                &start[..start.len().min(self.pso.particles)],
            )?;
            let mut search = Search::new(Goal::Anchor { index }, swarm);
            search.polish = self.polish;
            self.searches.push(search);
            any = true;
        }
        Ok(any)
    }

    pub fn progress(&self) -> FrontProgress {
        FrontProgress {
            phase: self.phase,
            searches_done: self.searches.iter().filter(|s| s.swarm.is_done()).count(),
            searches: if self.phase == FrontPhase::Anchors {
                self.searches.len() + self.settings.points - 2
            } else {
                self.searches.len()
            },
            evaluations: self.searches.iter().map(|s| s.evaluations).sum(),
        }
    }

    /// The front so far: for each ε (and the two anchors) the archived point with the lowest y
    /// and `x ≤ ε`, then the non-dominated set of those. `allocation` maps a position to the
    /// per-wheel allocation.
    pub fn report(&self, allocation: impl Fn(&[f64]) -> Allocation) -> FrontReport {
        let archive = self.merged_archive();
        let key = |p: &FrontPoint| self.xy(&p.pi);
        let mut chosen: Vec<FrontPoint> = Vec::new();
        if let Some(a) = archive.first() {
            chosen.push(a.clone());
        }
        for &eps in &self.epsilons {
            if let Some(p) = best_under(&archive, key, eps) {
                chosen.push(p.clone());
            }
        }
        if let Some(b) = archive.last() {
            chosen.push(b.clone());
        }
        let front = non_dominated(&chosen, key);
        let reference = self.xy(&self.baseline_rating.pi);
        let xy: Vec<[f64; 2]> = front.iter().map(key).collect();
        let extreme = |k: usize| {
            let p = if k == 0 {
                archive.first()
            } else {
                archive.last()
            };
            p.map(|p| self.xy(&p.pi)[k])
        };
        FrontReport {
            x_pi: self.settings.x_pi,
            y_pi: self.settings.y_pi,
            points: front
                .iter()
                .map(|p| {
                    let a = allocation(&p.position);
                    FrontPointReport {
                        pi: p.pi,
                        ks: a.ks_n_per_m,
                        cs: a.cs_ns_per_m,
                        violation: p.violation,
                    }
                })
                .collect(),
            hypervolume: hypervolume(&xy, reference),
            reference,
            baseline_pi: self.baseline_rating.pi,
            baseline_violation: self.baseline_rating.violation,
            e0_x: extreme(0),
            e0_y: extreme(1),
            epsilons: self.epsilons.clone(),
            evaluations: self.progress().evaluations,
            complete: self.phase == FrontPhase::Done,
        }
    }

    pub fn baseline(&self) -> &[f64] {
        &self.baseline
    }
}

/// `count` ε bounds on x, spaced evenly along the arc length of the rough front (a
/// non-dominated set, x ascending) from anchor `a` (min x) to anchor `b` (min y), both axes
/// scaled to [0, 1] between the anchors. Even spacing in x alone would crowd the flat end of a
/// front and leave gaps on its steep end.
pub fn arc_epsilons(rough: &[[f64; 2]], a: [f64; 2], b: [f64; 2], count: usize) -> Vec<f64> {
    let (dx, dy) = (b[0] - a[0], a[1] - b[1]);
    let norm = |p: [f64; 2]| {
        [
            ((p[0] - a[0]) / dx).clamp(0.0, 1.0),
            if dy > 0.0 {
                ((p[1] - b[1]) / dy).clamp(0.0, 1.0)
            } else {
                0.0
            },
        ]
    };
    let mut line = vec![norm(a)];
    line.extend(
        rough
            .iter()
            .copied()
            .filter(|p| p[0] > a[0] && p[0] < b[0])
            .map(norm),
    );
    line.push(norm(b));
    let mut cum = vec![0.0];
    for w in line.windows(2) {
        let l = libm::hypot(w[1][0] - w[0][0], w[1][1] - w[0][1]);
        cum.push(cum[cum.len() - 1] + l);
    }
    let total = cum[cum.len() - 1];
    (1..=count)
        .map(|k| {
            let s = total * (k as f64 / (count + 1) as f64);
            let seg = (1..cum.len())
                .find(|&i| cum[i] >= s)
                .unwrap_or(cum.len() - 1);
            let (l0, l1) = (cum[seg - 1], cum[seg]);
            let t = if l1 > l0 { (s - l0) / (l1 - l0) } else { 0.0 };
            let u = line[seg - 1][0] + t * (line[seg][0] - line[seg - 1][0]);
            a[0] + u * dx
        })
        .collect()
}

/// The point of a non-dominated archive (x ascending) with `x ≤ eps` and the lowest y: the
/// last one with `x ≤ eps`.
fn best_under<T>(archive: &[T], key: impl Fn(&T) -> [f64; 2], eps: f64) -> Option<&T> {
    archive.iter().rev().find(|p| key(p)[0] <= eps)
}

impl Search {
    fn new(goal: Goal, swarm: Swarm) -> Search {
        let penalty = match goal {
            Goal::Anchor { index } => travel_penalty(index, swarm.dimension()),
            Goal::Sweep { .. } => None,
        };
        Search {
            penalty,
            goal,
            swarm: Optimizer::Swarm(Box::new(swarm)),
            polish: None,
            results: Vec::new(),
            outstanding: 0,
            archive: Vec::new(),
            evaluations: 0,
        }
    }

    /// An anchor whose swarm has just stopped hands its best over to the pattern search
    /// (once). Depends on this search's own state only, so on no completion order.
    fn start_polish_if_due(&mut self, bounds: &Bounds) -> Result<(), InputError> {
        let Some(p) = self.polish else {
            return Ok(());
        };
        let Optimizer::Swarm(swarm) = &self.swarm else {
            return Ok(());
        };
        if !swarm.is_done() {
            return Ok(());
        }
        self.polish = None;
        if let Some(best) = swarm.best() {
            let ps = PatternSearch::new(
                bounds.clone(),
                best.clone(),
                p.initial_step,
                p.min_step,
                p.max_evaluations,
            )?;
            self.swarm = Optimizer::Pattern(Box::new(ps));
        }
        Ok(())
    }

    /// What the swarm minimises for a rating: (value, violation).
    fn score(&self, x: usize, y: usize, r: &Rating) -> (f64, f64) {
        match self.goal {
            Goal::Anchor { index } => penalised((r.pi[index], r.violation), self.penalty),
            Goal::Sweep { epsilon } => {
                // The ε bound as one more constraint, its excess relative to ε.
                let excess = ((r.pi[x] - epsilon) / epsilon.abs().max(f64::MIN_POSITIVE)).max(0.0);
                (r.pi[y], r.violation + excess)
            }
        }
    }

    fn tell(&mut self, x: usize, y: usize) -> Result<(), InputError> {
        let results = std::mem::take(&mut self.results);
        let positions = self.swarm.ask().to_vec();
        let mut pairs = Vec::with_capacity(results.len());
        let mut fresh = Vec::new();
        for (k, r) in results.into_iter().enumerate() {
            let r = r.ok_or_else(|| InputError::new("ratings", "missing rating"))?;
            pairs.push(self.score(x, y, &r));
            let finite = r.pi.iter().all(|v| v.is_finite()) && r.violation.is_finite();
            if finite && is_feasible(r.violation) {
                fresh.push(FrontPoint {
                    position: positions[k].clone(),
                    pi: r.pi,
                    violation: r.violation,
                });
            }
        }
        self.evaluations += pairs.len();
        if !fresh.is_empty() {
            let mut all = std::mem::take(&mut self.archive);
            all.extend(fresh);
            self.archive = non_dominated(&all, |p| [p.pi[x], p.pi[y]]);
        }
        self.swarm.tell(&pairs)
    }
}

/// Runs a whole front on this thread.
pub fn run_serial(driver: &mut FrontDriver, rater: &dyn Rater) -> Result<(), InputError> {
    let chunk = driver.pso.particles.max(1);
    while !driver.is_finished() {
        let batches = driver.next_batches(chunk);
        if batches.is_empty() {
            return Err(InputError::new(
                "front",
                "the front stalled with no work to do",
            ));
        }
        for b in batches {
            driver.complete(b.id, &rater.rate_batch(&b.positions))?;
        }
    }
    Ok(())
}

/// Runs a whole front natively on `threads` threads (1 = on this thread). The front is the
/// same bits for any thread count.
#[cfg(not(target_arch = "wasm32"))]
pub fn run_native(
    driver: &mut FrontDriver,
    rater: &(dyn Rater + Sync),
    threads: usize,
) -> Result<(), InputError> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let threads = threads.max(1);
    if threads == 1 {
        return run_serial(driver, rater);
    }
    // Small batches so a generation of many sweep searches spreads over the threads.
    let chunk = driver.pso.particles.div_ceil(2 * threads).max(1);
    while !driver.is_finished() {
        let batches = driver.next_batches(chunk);
        if batches.is_empty() {
            return Err(InputError::new(
                "front",
                "the front stalled with no work to do",
            ));
        }
        let outputs: Vec<Mutex<Vec<Rating>>> =
            batches.iter().map(|_| Mutex::new(Vec::new())).collect();
        let next = AtomicUsize::new(0);
        std::thread::scope(|s| {
            for _ in 0..threads {
                let (batches, outputs, next) = (&batches, &outputs, &next);
                s.spawn(move || loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= batches.len() {
                        break;
                    }
                    let r = rater.rate_batch(&batches[k].positions);
                    *outputs[k].lock().unwrap_or_else(|e| e.into_inner()) = r;
                });
            }
        });
        for (b, slot) in batches.iter().zip(outputs) {
            let r = slot.into_inner().unwrap_or_else(|e| e.into_inner());
            driver.complete(b.id, &r)?;
        }
    }
    Ok(())
}
