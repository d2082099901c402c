//! Global-best particle swarm optimiser (SPEC §8) with feasibility-rule ranking (SPEC §5).
//!
//! The swarm is driven by ask/tell rather than by owning the objective, because the objective
//! is expensive and may run elsewhere: a web worker runs a chunk of iterations, reports
//! progress, serialises the swarm and carries on later. For that to be trustworthy the whole
//! state, random stream included, round-trips exactly, and every arithmetic step is plain IEEE
//! `f64` with a fixed order of random draws, so a seed gives bit-identical runs natively and in
//! wasm.

use crate::error::InputError;
use crate::vehicle::Allocation;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Swarm sizes the settings accept (particles).
pub const PARTICLES: (usize, usize) = (2, 1000);
/// Generation caps the settings accept.
pub const MAX_ITERATIONS: (usize, usize) = (1, 100_000);
/// Restart counts the robust search accepts.
pub const RESTARTS: (usize, usize) = (1, 64);

/// Tuning of the swarm. The defaults are the SPEC §8 values (the paper's setup); missing
/// fields in JSON fall back to them so a saved setup stays valid when a field is added.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PsoSettings {
    pub particles: usize,
    /// Hard cap on generations; also the span over which the inertia falls.
    pub max_iterations: usize,
    /// Inertia at the first move: high, so the swarm explores first.
    pub inertia_start: f64,
    /// Inertia at the last move: low, so the swarm settles.
    pub inertia_end: f64,
    /// Cognitive weight (pull towards each particle's own best).
    pub c1: f64,
    /// Social weight (pull towards the swarm's best).
    pub c2: f64,
    /// Largest velocity component as a fraction of that variable's range; keeps an
    /// exploring particle from jumping across the whole box in one step.
    pub velocity_clamp: f64,
    /// Window, in iterations, over which too little progress stops the run.
    pub stall_iterations: usize,
    /// Relative improvement over the window below which the run counts as stalled.
    pub stall_tolerance: f64,
}

impl Default for PsoSettings {
    fn default() -> Self {
        Self {
            particles: 40,
            max_iterations: 200,
            inertia_start: 0.9,
            inertia_end: 0.4,
            c1: 2.0,
            c2: 2.0,
            velocity_clamp: 0.2,
            stall_iterations: 40,
            stall_tolerance: 1e-6,
        }
    }
}

fn check_count(field: &str, value: usize, lo: usize, hi: usize) -> Result<(), InputError> {
    if value < lo || value > hi {
        return Err(InputError::new(
            field,
            format!("must be a whole number from {lo} to {hi}, got {value}"),
        ));
    }
    Ok(())
}

fn check_closed(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), InputError> {
    // Written so that NaN fails as well.
    if !(value >= lo && value <= hi) {
        return Err(InputError::new(
            field,
            format!("must be a number from {lo} to {hi} inclusive, got {value}"),
        ));
    }
    Ok(())
}

impl PsoSettings {
    /// Rejects settings that would make the swarm meaningless or unbounded in cost, so the
    /// user sees which field is wrong before a long run starts instead of a silent bad run.
    pub fn validate(&self) -> Result<(), InputError> {
        check_count("pso.particles", self.particles, PARTICLES.0, PARTICLES.1)?;
        check_count(
            "pso.max_iterations",
            self.max_iterations,
            MAX_ITERATIONS.0,
            MAX_ITERATIONS.1,
        )?;
        check_closed("pso.inertia_start", self.inertia_start, 0.0, 1.5)?;
        check_closed("pso.inertia_end", self.inertia_end, 0.0, 1.5)?;
        check_closed("pso.c1", self.c1, 0.0, 4.0)?;
        check_closed("pso.c2", self.c2, 0.0, 4.0)?;
        if !(self.velocity_clamp > 0.0 && self.velocity_clamp <= 1.0) {
            return Err(InputError::new(
                "pso.velocity_clamp",
                format!(
                    "must be a fraction of the range greater than 0 and at most 1, got {}",
                    self.velocity_clamp
                ),
            ));
        }
        check_count("pso.stall_iterations", self.stall_iterations, 1, 100_000)?;
        if !(self.stall_tolerance >= 0.0 && self.stall_tolerance < 1.0) {
            return Err(InputError::new(
                "pso.stall_tolerance",
                format!(
                    "must be a relative tolerance from 0 (inclusive) to 1 (exclusive), got {}",
                    self.stall_tolerance
                ),
            ));
        }
        Ok(())
    }

    /// Inertia for the move after the `k`-th evaluated generation (0-based): linear from
    /// `inertia_start` at the first move to `inertia_end` at the last one the cap allows.
    pub fn inertia(&self, k: usize) -> f64 {
        if self.max_iterations <= 1 {
            return self.inertia_start;
        }
        let t = (k.min(self.max_iterations - 1)) as f64 / (self.max_iterations - 1) as f64;
        self.inertia_start + (self.inertia_end - self.inertia_start) * t
    }
}

/// The search box. Particles never leave it, so every evaluated point is a valid design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl Bounds {
    /// Builds and validates in one step, so a `Bounds` from here is always usable.
    pub fn new(lo: Vec<f64>, hi: Vec<f64>) -> Result<Self, InputError> {
        let b = Self { lo, hi };
        b.validate()?;
        Ok(b)
    }

    /// The fields are public (for serde and literals), so the swarm re-checks them: a box with
    /// an empty, inverted or infinite side would give NaN or infinite velocities. Indexes in
    /// the messages are 0-based.
    pub fn validate(&self) -> Result<(), InputError> {
        if self.lo.is_empty() {
            return Err(InputError::new("bounds.lo", "needs at least one variable"));
        }
        if self.lo.len() != self.hi.len() {
            return Err(InputError::new(
                "bounds.hi",
                format!(
                    "must have as many entries as bounds.lo ({}), got {}",
                    self.lo.len(),
                    self.hi.len()
                ),
            ));
        }
        for (j, (&lo, &hi)) in self.lo.iter().zip(&self.hi).enumerate() {
            if !lo.is_finite() {
                return Err(InputError::new(
                    format!("bounds.lo[{j}]"),
                    format!("must be a finite number, got {lo}"),
                ));
            }
            if !hi.is_finite() {
                return Err(InputError::new(
                    format!("bounds.hi[{j}]"),
                    format!("must be a finite number, got {hi}"),
                ));
            }
            if lo >= hi {
                return Err(InputError::new(
                    format!("bounds.hi[{j}]"),
                    format!("must be greater than bounds.lo[{j}] = {lo}, got {hi}"),
                ));
            }
            if !(hi - lo).is_finite() {
                return Err(InputError::new(
                    format!("bounds.hi[{j}]"),
                    format!("the range hi - lo must be finite, got {lo} to {hi}"),
                ));
            }
        }
        Ok(())
    }

    pub fn dimension(&self) -> usize {
        self.lo.len()
    }

    /// Moves a point into the box, so a restart point from an older, wider search is usable.
    pub fn clamp(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(self.lo.iter().zip(&self.hi))
            .map(|(&v, (&lo, &hi))| v.max(lo).min(hi))
            .collect()
    }
}

/// An evaluated point. `violation <= 0` means feasible (SPEC §5: the violation is a number,
/// a sum of excesses, never an error).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub position: Vec<f64>,
    pub value: f64,
    pub violation: f64,
}

impl Candidate {
    pub fn is_feasible(&self) -> bool {
        is_feasible(self.violation)
    }

    /// Feasibility-rule comparison, see [`better`].
    pub fn is_better_than(&self, other: &Candidate) -> bool {
        better((self.value, self.violation), (other.value, other.violation))
    }
}

/// A violation of zero or less is feasible. Negative values are accepted because a
/// constraint written as `g(x) <= 0` naturally yields them; NaN is not feasible.
pub fn is_feasible(violation: f64) -> bool {
    violation <= 0.0
}

/// Whether `a = (value, violation)` ranks strictly ahead of `b` under the SPEC §5 feasibility
/// rules: feasible beats infeasible, two infeasible ones are ranked by violation, two feasible
/// ones by value. A NaN in either number ranks last, so a failed evaluation can never become
/// a best; anything that is not NaN beats it. Ties are not "better", so the incumbent stays,
/// which keeps the run independent of evaluation noise at the last bit.
pub fn better(a: (f64, f64), b: (f64, f64)) -> bool {
    let a_bad = a.0.is_nan() || a.1.is_nan();
    let b_bad = b.0.is_nan() || b.1.is_nan();
    if a_bad {
        return false;
    }
    if b_bad {
        return true;
    }
    match (is_feasible(a.1), is_feasible(b.1)) {
        (true, false) => true,
        (false, true) => false,
        (false, false) => a.1 < b.1,
        (true, true) => a.0 < b.0,
    }
}

/// Weight (per metre of excess, so dimensionless against PI2's metres) of the exact penalty
/// a free-mode PI2 search ranks by; see [`travel_penalty`].
pub const TRAVEL_PENALTY: f64 = 2.0;

/// The penalty weight the search for index `index` (0-based) ranks by in a design of
/// `variables` variables: [`TRAVEL_PENALTY`] for PI2 (wheel 1's largest travel) in free mode
/// (more than [`AUTO_RESTARTS_MAX_VARIABLES`] variables), otherwise none.
///
/// Why: at PI2's optimum several of the front-wheel rule's constraints `d_i ≤ d_1` are active
/// at once, so under the feasibility rules the feasible descent directions form a thin cone
/// that neither the swarm nor the polish keeps inside in 24 dimensions. Ranked by
/// `d_1 + μ·Σ max(0, d_i − d_front)` they may cut across the boundary. The penalty is exact
/// for `μ` above the constraints' Lagrange multipliers, which are at most 1 here (minimising
/// `d_1` subject to `d_i ≤ d_1` is the minimax of the side's travels, whose multipliers sum
/// to 1), and what the study reports is still the best *feasible* design the search rated.
/// Measured over 8 free-mode problems (4 roads, 2 seeds): e0_2 lower on 7, by 0.48 % on
/// average (docs/MODEL.md §7); in symmetric mode it gained nothing, so it is left off there.
pub fn travel_penalty(index: usize, variables: usize) -> Option<f64> {
    (index == 1 && is_large_design(variables)).then_some(TRAVEL_PENALTY)
}

/// A rating `(value, violation)` as a search ranks it: as it is, or with `penalty` the
/// feasible-looking pair `(value + penalty·max(0, violation), 0)`. NaN stays NaN.
pub fn penalised(rating: (f64, f64), penalty: Option<f64>) -> (f64, f64) {
    match penalty {
        Some(mu) if !rating.1.is_nan() => (rating.0 + mu * rating.1.max(0.0), 0.0),
        Some(_) => (rating.0, f64::NAN),
        None => rating,
    }
}

/// Why a swarm stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// `max_iterations` generations were evaluated.
    MaxIterations,
    /// The feasible best improved by no more than `stall_tolerance` (relative) over the last
    /// `stall_iterations` generations.
    Stalled,
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopReason::MaxIterations => write!(f, "reached the iteration limit"),
            StopReason::Stalled => write!(f, "stalled"),
        }
    }
}

/// Uniform in [0, 1) from the top 53 bits. Spelled out rather than taken from `rand`'s
/// distributions so the mapping from the ChaCha stream is fixed by this file, not by a
/// dependency version.
fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The whole optimiser state, driven by `ask` then `tell`. It lives in memory only: the
/// study and front drivers own their swarms, and neither the page nor a project file ever
/// stores one (a page worker rates positions; the driver stays in its own worker).
#[derive(Debug, Clone, PartialEq)]
pub struct Swarm {
    settings: PsoSettings,
    bounds: Bounds,
    seed: u64,
    rng: ChaCha8Rng,
    positions: Vec<Vec<f64>>,
    velocities: Vec<Vec<f64>>,
    /// Empty until the first `tell`, then one per particle.
    personal: Vec<Candidate>,
    best: Option<Candidate>,
    iteration: usize,
    history: Vec<f64>,
    history_violation: Vec<f64>,
    stop: Option<StopReason>,
    /// See [`Swarm::with_stall_guard`].
    stall_guard: bool,
}

impl Swarm {
    /// A swarm with positions uniform in the box and velocities uniform in ±clamp·range.
    pub fn new(settings: PsoSettings, bounds: Bounds, seed: u64) -> Result<Self, InputError> {
        Self::with_seeds(settings, bounds, seed, &[])
    }

    /// Like [`Swarm::new`], but the first particles start at the given points (clamped into
    /// the box), so a search can restart from a known good design instead of rediscovering
    /// it. The random stream is the same as for `new` with the same seed; only the replaced
    /// positions differ.
    pub fn with_seeds(
        settings: PsoSettings,
        bounds: Bounds,
        seed: u64,
        initial: &[Vec<f64>],
    ) -> Result<Self, InputError> {
        settings.validate()?;
        bounds.validate()?;
        let n = settings.particles;
        let d = bounds.dimension();
        if initial.len() > n {
            return Err(InputError::new(
                "initial",
                format!(
                    "at most one starting point per particle ({n}), got {}",
                    initial.len()
                ),
            ));
        }
        for (i, x) in initial.iter().enumerate() {
            if x.len() != d {
                return Err(InputError::new(
                    format!("initial[{i}]"),
                    format!("must have {d} coordinates, got {}", x.len()),
                ));
            }
            if let Some(j) = x.iter().position(|v| !v.is_finite()) {
                return Err(InputError::new(
                    format!("initial[{i}][{j}]"),
                    format!("must be a finite number, got {}", x[j]),
                ));
            }
        }

        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut positions = Vec::with_capacity(n);
        let mut velocities = Vec::with_capacity(n);
        for _ in 0..n {
            let mut x = Vec::with_capacity(d);
            let mut v = Vec::with_capacity(d);
            for j in 0..d {
                let (lo, hi) = (bounds.lo[j], bounds.hi[j]);
                let range = hi - lo;
                // Rounding can land lo + u·range on hi; keep it inside.
                x.push((lo + uniform(&mut rng) * range).min(hi));
                let vmax = settings.velocity_clamp * range;
                v.push((2.0 * uniform(&mut rng) - 1.0) * vmax);
            }
            positions.push(x);
            velocities.push(v);
        }
        for (i, x) in initial.iter().enumerate() {
            positions[i] = bounds.clamp(x);
        }

        Ok(Self {
            settings,
            bounds,
            seed,
            rng,
            positions,
            velocities,
            personal: Vec::new(),
            best: None,
            iteration: 0,
            history: Vec::new(),
            history_violation: Vec::new(),
            stop: None,
            stall_guard: false,
        })
    }

    /// The stall rule may then fire only once the inertia has fallen half way from
    /// `inertia_start` to `inertia_end`. Before that the swarm is still exploring, and a best
    /// that has not moved for a while says nothing about convergence. The paper's search
    /// (SPEC §8) runs without the guard.
    pub fn with_stall_guard(mut self) -> Self {
        self.stall_guard = true;
        self
    }

    pub fn has_stall_guard(&self) -> bool {
        self.stall_guard
    }

    /// The points to evaluate this generation, one per particle, in the order `tell` expects
    /// the results. After the swarm stops they are the last points evaluated.
    pub fn ask(&self) -> &[Vec<f64>] {
        &self.positions
    }

    /// Feeds back `(objective value, violation)` for every point from [`Swarm::ask`], in the
    /// same order, then moves the swarm unless it has stopped. NaN results are allowed and rank
    /// last. A wrong count, or a call after the swarm stopped, is an error and leaves the
    /// state unchanged.
    pub fn tell(&mut self, results: &[(f64, f64)]) -> Result<(), InputError> {
        if let Some(reason) = self.stop {
            return Err(InputError::new(
                "results",
                format!("the swarm has already stopped ({reason}); start a new one"),
            ));
        }
        let n = self.positions.len();
        if results.len() != n {
            return Err(InputError::new(
                "results",
                format!(
                    "expected one (value, violation) pair per particle ({n}), got {}",
                    results.len()
                ),
            ));
        }

        if self.personal.is_empty() {
            self.personal = self
                .positions
                .iter()
                .zip(results)
                .map(|(x, &(value, violation))| Candidate {
                    position: x.clone(),
                    value,
                    violation,
                })
                .collect();
        } else {
            for ((p, x), &r) in self.personal.iter_mut().zip(&self.positions).zip(results) {
                if better(r, (p.value, p.violation)) {
                    p.position.clone_from(x);
                    p.value = r.0;
                    p.violation = r.1;
                }
            }
        }

        // Index order and strict comparison make the winner among ties the lowest index.
        let mut best_index = None;
        let mut best_key = self
            .best
            .as_ref()
            .map_or((f64::NAN, f64::NAN), |b| (b.value, b.violation));
        for (i, p) in self.personal.iter().enumerate() {
            if better((p.value, p.violation), best_key) {
                best_key = (p.value, p.violation);
                best_index = Some(i);
            }
        }
        if let Some(i) = best_index {
            self.best = Some(self.personal[i].clone());
        }

        let (value, violation) = self
            .best
            .as_ref()
            .map_or((f64::INFINITY, f64::INFINITY), |b| (b.value, b.violation));
        self.history.push(value);
        self.history_violation.push(violation);
        let k = self.iteration;
        self.iteration += 1;

        if self.stalled() {
            self.stop = Some(StopReason::Stalled);
        } else if self.iteration >= self.settings.max_iterations {
            self.stop = Some(StopReason::MaxIterations);
        } else {
            self.advance(self.settings.inertia(k));
        }
        Ok(())
    }

    /// Compares the best now with the best `stall_iterations` generations ago. The best is
    /// monotone, so this is the total progress over the window. Only a feasible best can
    /// stall: while infeasible, the swarm is still looking for the feasible region and a flat
    /// objective says nothing.
    fn stalled(&self) -> bool {
        let window = self.settings.stall_iterations;
        let t = self.history.len();
        if t <= window {
            return false;
        }
        // The next move would use inertia(t - 1); half way down the schedule is
        // t - 1 ≥ (max_iterations - 1)/2.
        if self.stall_guard && 2 * (t - 1) < self.settings.max_iterations - 1 {
            return false;
        }
        let (old, old_violation) = (
            self.history[t - 1 - window],
            self.history_violation[t - 1 - window],
        );
        let (new, new_violation) = (self.history[t - 1], self.history_violation[t - 1]);
        if !is_feasible(old_violation) || !is_feasible(new_violation) {
            return false;
        }
        old == new
            || (old - new).abs() <= self.settings.stall_tolerance * old.abs().max(f64::MIN_POSITIVE)
    }

    /// One velocity and position update. The draw order (particle, then dimension, r1 then r2)
    /// is part of the reproducibility contract. A clamped coordinate loses that velocity
    /// component so the particle does not keep pushing against the wall.
    fn advance(&mut self, inertia: f64) {
        let s = &self.settings;
        let global = self.best.as_ref().map(|b| b.position.as_slice());
        for ((x, v), p) in self
            .positions
            .iter_mut()
            .zip(self.velocities.iter_mut())
            .zip(&self.personal)
        {
            for j in 0..x.len() {
                let r1 = uniform(&mut self.rng);
                let r2 = uniform(&mut self.rng);
                let (lo, hi) = (self.bounds.lo[j], self.bounds.hi[j]);
                let vmax = s.velocity_clamp * (hi - lo);
                let mut vj = inertia * v[j] + s.c1 * r1 * (p.position[j] - x[j]);
                if let Some(g) = global {
                    vj += s.c2 * r2 * (g[j] - x[j]);
                }
                vj = vj.max(-vmax).min(vmax);
                let mut xj = x[j] + vj;
                if xj < lo {
                    xj = lo;
                    vj = 0.0;
                } else if xj > hi {
                    xj = hi;
                    vj = 0.0;
                }
                x[j] = xj;
                v[j] = vj;
            }
        }
    }

    pub fn is_done(&self) -> bool {
        self.stop.is_some()
    }

    pub fn stop_reason(&self) -> Option<StopReason> {
        self.stop
    }

    /// Counts evaluated generations (completed `tell`s), not moves.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// Best point so far under the feasibility rules; `None` until some result was not NaN.
    pub fn best(&self) -> Option<&Candidate> {
        self.best.as_ref()
    }

    /// Best-so-far objective value after each generation (the convergence curve);
    /// `+inf` while every result so far was NaN.
    pub fn history(&self) -> &[f64] {
        &self.history
    }

    /// Violation of the best-so-far after each generation, so the curve can show when the
    /// swarm first became feasible.
    pub fn history_violation(&self) -> &[f64] {
        &self.history_violation
    }

    /// Each particle's own best; empty before the first `tell`.
    pub fn personal_bests(&self) -> &[Candidate] {
        &self.personal
    }

    pub fn settings(&self) -> &PsoSettings {
        &self.settings
    }

    pub fn bounds(&self) -> &Bounds {
        &self.bounds
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    pub fn particle_count(&self) -> usize {
        self.positions.len()
    }

    pub fn dimension(&self) -> usize {
        self.bounds.dimension()
    }
}

/// Which search finds each optimum of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SearchMethod {
    /// Independent restarts of the swarm from structured and Latin-hypercube starts, each
    /// polished by a bounded pattern search (trackride's default).
    Robust,
    /// The paper's plain PSO: one swarm with the `pso` settings, nothing more (SPEC §8).
    Paper,
}

impl SearchMethod {
    pub fn parse(s: &str) -> Option<SearchMethod> {
        match s {
            "robust" => Some(SearchMethod::Robust),
            "paper" => Some(SearchMethod::Paper),
            _ => None,
        }
    }
}

/// Largest design (variables) that gets three restarts by default; larger ones get two.
pub const AUTO_RESTARTS_MAX_VARIABLES: usize = 12;

/// Whether a design of `variables` is a large one (more than [`AUTO_RESTARTS_MAX_VARIABLES`]:
/// free mode on Table 5, 24 variables). A large design gets two restarts by default, PI2's
/// exact penalty ([`travel_penalty`]) and the study's free-mode budget shares.
pub fn is_large_design(variables: usize) -> bool {
    variables > AUTO_RESTARTS_MAX_VARIABLES
}

/// Evaluations the default study may spend in all (search + polish + repair, all runs).
pub const DEFAULT_STUDY_BUDGET: usize = 60_000;

/// How a study searches: the paper's single swarm, or restarts plus a polish. Missing fields
/// in JSON fall back to the defaults, so old links and project files still decode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchSettings {
    pub method: SearchMethod,
    /// Independent swarms per optimum (robust only). Each gets `pso.particles` particles and
    /// `pso.max_iterations / restarts` generations (rounded up), so the swarms together cost
    /// no more than the paper's one swarm; the stall window shrinks in proportion. 0 (the
    /// default) sizes it by the design: see [`SearchSettings::restarts_for`].
    pub restarts: usize,
    /// Polish evaluations allowed per restart, per design variable (robust only); never more
    /// than that restart's swarm budget. The fused searches' polish gets 3/5 of it
    /// (`FUSED_POLISH_SHARE` in the study driver).
    pub polish_evaluations_per_variable: usize,
    /// First pattern-search step, as a fraction of each variable's range.
    pub polish_initial_step: f64,
    /// The pattern search ends when its step falls below this fraction of the range.
    pub polish_min_step: f64,
    /// Most steady evaluations a whole robust study may spend: every search, polish and
    /// repair of all seven optima. The driver divides it before each stage starts (see
    /// `StudyDriver`), so no stage can overrun it.
    pub budget_evaluations: usize,
    /// Give every restart all the structured starts (baseline, box corners, the single
    /// optima for a fused run) rather than dealing them round-robin.
    pub structured_starts_every_restart: bool,
    /// Search length (robust only), 1 to [`SEARCH_LENGTH`]`.1`: every swarm runs this many
    /// times `pso.max_iterations` (its stall window as much longer) and the study may spend
    /// this many times `budget_evaluations`. The default 1 is the study the budget allows;
    /// longer searches miss the 20× reference searches less often (docs/MODEL.md §7). Left
    /// out of the JSON at 1, so setups and reports read and write as before.
    #[serde(skip_serializing_if = "is_one")]
    pub length: usize,
    /// Allocations every search of the study starts from, besides its own structured starts
    /// (both methods): the page's "Search again, longer" hands over the optima of the study on
    /// screen, so the longer study rates each of them in its first generation and can only
    /// match or better every optimum it continues. They make a restart of their own (robust
    /// search: one more restart in the same allowance; the others start as without them, for
    /// the certificate; the paper's one swarm takes them first), in the design's variables
    /// (the first wheel of each group speaks for it, as for the baseline). At most
    /// [`MAX_STARTS`] and at most `pso.particles`, so they fit that swarm (`Setup::validate`
    /// checks them against the vehicle and the design box). Left out of the JSON when empty.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub starts: Vec<Allocation>,
}

/// Most allocations `search.starts` may hold: the seven optima of a study and one per extra
/// index, with room to spare.
pub const MAX_STARTS: usize = 16;

/// Allowed search lengths (`search.length`).
pub const SEARCH_LENGTH: (usize, usize) = (1, 8);

/// Most steady evaluations a robust study may spend, `search.length` included.
pub const MAX_STUDY_BUDGET: usize = 100_000_000;

fn is_one(x: &usize) -> bool {
    *x == 1
}

impl Default for SearchSettings {
    fn default() -> Self {
        SearchSettings {
            method: SearchMethod::Robust,
            restarts: 0,
            polish_evaluations_per_variable: 50,
            polish_initial_step: 0.05,
            polish_min_step: 1e-4,
            budget_evaluations: DEFAULT_STUDY_BUDGET,
            structured_starts_every_restart: false,
            length: 1,
            starts: Vec::new(),
        }
    }
}

impl SearchSettings {
    pub fn is_default(&self) -> bool {
        *self == SearchSettings::default()
    }

    pub fn validate(&self) -> Result<(), InputError> {
        check_count("search.restarts", self.restarts, 0, RESTARTS.1)?;
        check_count(
            "search.polish_evaluations_per_variable",
            self.polish_evaluations_per_variable,
            0,
            10_000,
        )?;
        check_count(
            "search.budget_evaluations",
            self.budget_evaluations,
            1_000,
            MAX_STUDY_BUDGET,
        )?;
        check_count(
            "search.length",
            self.length,
            SEARCH_LENGTH.0,
            SEARCH_LENGTH.1,
        )?;
        if self.budget() > MAX_STUDY_BUDGET {
            return Err(InputError::new(
                "search.length",
                format!(
                    "times search.budget_evaluations ({}) must be at most {MAX_STUDY_BUDGET} evaluations, got {}",
                    self.budget_evaluations,
                    self.length
                ),
            ));
        }
        if !(self.polish_initial_step > 0.0 && self.polish_initial_step <= 0.5) {
            return Err(InputError::new(
                "search.polish_initial_step",
                format!(
                    "must be a fraction of the range greater than 0 and at most 0.5, got {}",
                    self.polish_initial_step
                ),
            ));
        }
        if !(self.polish_min_step > 0.0 && self.polish_min_step <= self.polish_initial_step) {
            return Err(InputError::new(
                "search.polish_min_step",
                format!(
                    "must be greater than 0 and at most search.polish_initial_step ({}), got {}",
                    self.polish_initial_step, self.polish_min_step
                ),
            ));
        }
        Ok(())
    }

    /// Restarts per optimum for a design of `variables` variables: the setting, or with 0
    /// three up to 12 variables (symmetric and uniform mode) and two beyond (free mode, 24).
    /// Within the study's budget a longer swarm is worth more than a third restart in 24
    /// dimensions, and fewer in 12 (`bench --optima`, docs/MODEL.md §7).
    pub fn restarts_for(&self, variables: usize) -> usize {
        match self.restarts {
            0 if is_large_design(variables) => 2,
            0 => 3,
            r => r,
        }
    }

    /// Swarm settings for one restart of a robust search: the same coefficients, the
    /// generation cap and the stall window times the search length, divided among the
    /// restarts.
    pub fn restart_settings(&self, pso: &PsoSettings, variables: usize) -> PsoSettings {
        let r = self.restarts_for(variables);
        PsoSettings {
            max_iterations: (pso.max_iterations * self.length).div_ceil(r).max(1),
            stall_iterations: (pso.stall_iterations * self.length).div_ceil(r).max(1),
            ..pso.clone()
        }
    }

    /// Most steady evaluations the robust study may spend: the budget times the length.
    pub fn budget(&self) -> usize {
        self.budget_evaluations.saturating_mul(self.length)
    }
}

/// `n` points of a Latin hypercube in the box: each variable's range is cut into `n` equal
/// strata, every stratum holds exactly one point, and the pairing of strata across variables
/// is a seeded shuffle. Spreads a swarm's starts more evenly than independent draws.
pub fn latin_hypercube(bounds: &Bounds, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let d = bounds.dimension();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut points = vec![vec![0.0; d]; n];
    for j in 0..d {
        let mut strata: Vec<usize> = (0..n).collect();
        // Fisher–Yates with the fixed uniform mapping, so the shuffle is ours, not rand's.
        for i in (1..n).rev() {
            let k = ((uniform(&mut rng) * (i + 1) as f64) as usize).min(i);
            strata.swap(i, k);
        }
        let (lo, hi) = (bounds.lo[j], bounds.hi[j]);
        for (p, &stratum) in points.iter_mut().zip(&strata) {
            let t = (stratum as f64 + uniform(&mut rng)) / n as f64;
            p[j] = (lo + t * (hi - lo)).min(hi);
        }
    }
    points
}

/// Which poll a [`PatternSearch`] uses. The study's robust search uses
/// [`PollDirections::Rotating`]; the plain compass is kept for comparison and tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PollDirections {
    /// `±` every variable's axis and the Hooke–Jeeves pattern point, nothing more.
    Compass,
    /// An orthonormal basis (in units of each variable's range) that starts as the axes and
    /// turns so its first direction points along the centre's travel (Rosenbrock's
    /// rotation), a pattern move that doubles while it wins, and after a failed poll the
    /// model steps of [`PatternSearch::tell`]: a valley or a constraint boundary that no
    /// axis runs along is then followed instead of being zig-zagged down at an ever smaller
    /// step, or not at all.
    Rotating,
}

/// A bounded pattern search, driven by ask/tell like the swarm. Each poll tries
/// `x ± step·(d ⊙ range)` along every direction `d` of its basis, projected onto the box (a
/// point the projection leaves at `x` is skipped), and after a successful poll first the
/// pattern point `x + m` that repeats the last move `m` (Hooke–Jeeves). The best poll point
/// under the feasibility rules replaces `x` if it is strictly better; otherwise the step
/// halves. It ends when the step falls below the minimum or the evaluation budget is spent.
/// Every point it visits is a valid design, and it never accepts a worse one, so it can only
/// improve on its start. All arithmetic is plain IEEE `f64` (`sqrt` included), so it gives
/// the same bits natively and in wasm.
///
/// With [`PollDirections::Rotating`] (the study's polish):
/// - a pattern point that wins doubles `m` for the next poll, so a long valley is run down
///   in a few polls;
/// - once the centre has travelled at least three steps off the basis directions, or when a
///   poll fails after any such travel, the basis turns: Gram–Schmidt over the travel, then
///   the old basis (a failed poll then polls the new directions at the same step before it
///   halves);
/// - a failed poll around `x` yields difference estimates along the basis of the
///   objective's gradient and curvature and, from the points that broke a limit, of the
///   violated constraints' gradient (a violation is a sum of excesses, 0 where feasible,
///   hence one-sided differences). The next poll leads with *model steps*: the diagonal
///   Newton step in the basis (at most 16 steps long) and half of it, and the steepest
///   descent at one and two steps, each with any outward component removed (projected onto
///   the constraints' tangent plane) and the descent steps also with 1/16 and 1/4 of their
///   length inward, so that a minimum on a curved constraint boundary is followed along it.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternSearch {
    bounds: Bounds,
    center: Candidate,
    start_value: f64,
    step: f64,
    min_step: f64,
    max_evaluations: usize,
    evaluations: usize,
    poll: Vec<Vec<f64>>,
    /// What each poll point is, in poll order.
    kinds: Vec<PollKind>,
    /// The move the next pattern point makes (after a success).
    last_move: Option<Vec<f64>>,
    history: Vec<f64>,
    moves: usize,
    directions: PollDirections,
    /// Poll directions, orthonormal, each component in units of that variable's range.
    basis: Vec<Vec<f64>>,
    /// The centre when the basis last turned (or the start).
    anchor: Vec<f64>,
    rotations: usize,
    model_moves: usize,
    /// A winning pattern point doubles the next pattern move ([`PollDirections::Rotating`]).
    expand: bool,
    /// Failed polls add model steps ([`PollDirections::Rotating`]).
    model: bool,
}

/// Where a poll point came from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PollKind {
    /// The Hooke–Jeeves point that repeats the last move.
    Pattern,
    /// `x + sign·step·basis[direction]`; `exact` when the box did not cut the step short.
    Basis {
        direction: usize,
        sign: f64,
        exact: bool,
    },
    /// A step along the estimated feasible descent direction (see [`PatternSearch::tell`]).
    Model,
}

impl PatternSearch {
    /// A rotating-direction pattern search (the study's polish).
    pub fn new(
        bounds: Bounds,
        start: Candidate,
        initial_step: f64,
        min_step: f64,
        max_evaluations: usize,
    ) -> Result<PatternSearch, InputError> {
        Self::with_directions(
            bounds,
            start,
            initial_step,
            min_step,
            max_evaluations,
            PollDirections::Rotating,
        )
    }

    pub fn with_directions(
        bounds: Bounds,
        start: Candidate,
        initial_step: f64,
        min_step: f64,
        max_evaluations: usize,
        directions: PollDirections,
    ) -> Result<PatternSearch, InputError> {
        bounds.validate()?;
        let d = bounds.dimension();
        if start.position.len() != d {
            return Err(InputError::new(
                "start",
                format!("must have {d} coordinates, got {}", start.position.len()),
            ));
        }
        let position = bounds.clamp(&start.position);
        let mut p = PatternSearch {
            start_value: start.value,
            anchor: position.clone(),
            center: Candidate { position, ..start },
            bounds,
            step: initial_step,
            min_step,
            max_evaluations,
            evaluations: 0,
            poll: Vec::new(),
            kinds: Vec::new(),
            last_move: None,
            history: Vec::new(),
            moves: 0,
            directions,
            basis: (0..d)
                .map(|i| (0..d).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
                .collect(),
            rotations: 0,
            model_moves: 0,
            expand: directions == PollDirections::Rotating,
            model: directions == PollDirections::Rotating,
        };
        p.make_poll();
        Ok(p)
    }

    fn make_poll(&mut self) {
        self.make_poll_with(&[]);
    }

    /// The next poll: the pattern point, the given model steps (in units of each range), then
    /// `±step` along every basis direction, as many as the budget has left.
    fn make_poll_with(&mut self, model_steps: &[Vec<f64>]) {
        self.poll.clear();
        self.kinds.clear();
        if self.step < self.min_step {
            return;
        }
        let left = self.max_evaluations.saturating_sub(self.evaluations);
        let x = self.center.position.clone();
        let d = x.len();
        let range: Vec<f64> = (0..d)
            .map(|j| self.bounds.hi[j] - self.bounds.lo[j])
            .collect();
        if let Some(dx) = &self.last_move {
            let p = self
                .bounds
                .clamp(&x.iter().zip(dx).map(|(a, d)| a + d).collect::<Vec<f64>>());
            if p != x && left > 0 {
                self.poll.push(p);
                self.kinds.push(PollKind::Pattern);
            }
        }
        for m in model_steps {
            if self.poll.len() >= left {
                break;
            }
            let p = self
                .bounds
                .clamp(&(0..d).map(|j| x[j] + m[j] * range[j]).collect::<Vec<f64>>());
            if p != x && !self.poll.contains(&p) {
                self.poll.push(p);
                self.kinds.push(PollKind::Model);
            }
        }
        'outer: for (i, dir) in self.basis.iter().enumerate() {
            for sign in [-1.0, 1.0] {
                if self.poll.len() >= left {
                    break 'outer;
                }
                let free: Vec<f64> = (0..d)
                    .map(|j| x[j] + sign * self.step * dir[j] * range[j])
                    .collect();
                let p = self.bounds.clamp(&free);
                if p != x {
                    self.kinds.push(PollKind::Basis {
                        direction: i,
                        sign,
                        exact: p == free,
                    });
                    self.poll.push(p);
                }
            }
        }
    }

    /// Model steps after a poll around the current centre failed (see [`PatternSearch`]),
    /// in units of each range; `None` without a descent estimate.
    fn model_steps(&self, results: &[(f64, f64)]) -> Option<Vec<Vec<f64>>> {
        let d = self.basis.len();
        let h = self.step;
        let mut plus = vec![None; d];
        let mut minus = vec![None; d];
        for (k, r) in self.kinds.iter().zip(results) {
            if let PollKind::Basis {
                direction,
                sign,
                exact: true,
            } = *k
            {
                if r.0.is_nan() || r.1.is_nan() {
                    continue;
                }
                if sign > 0.0 {
                    plus[direction] = Some(*r);
                } else {
                    minus[direction] = Some(*r);
                }
            }
        }
        let (f0, v0) = (self.center.value, self.center.violation.max(0.0));
        if f0.is_nan() {
            return None;
        }
        // Derivatives along each basis direction (per unit of normalised step).
        let mut df = vec![0.0; d];
        let mut dg = vec![0.0; d];
        // Newton's step along each basis direction where both sides give a convex parabola.
        let mut newton = vec![0.0; d];
        for i in 0..d {
            if let (Some(p), Some(m)) = (plus[i], minus[i]) {
                let curvature = (p.0 - 2.0 * f0 + m.0) / (h * h);
                if curvature > 0.0 {
                    newton[i] = -(p.0 - m.0) / (2.0 * h) / curvature;
                }
            }
            df[i] = match (plus[i], minus[i]) {
                (Some(p), Some(m)) => (p.0 - m.0) / (2.0 * h),
                (Some(p), None) => (p.0 - f0) / h,
                (None, Some(m)) => (f0 - m.0) / h,
                (None, None) => 0.0,
            };
            let vp = plus[i].map(|p| p.1.max(0.0));
            let vm = minus[i].map(|m| m.1.max(0.0));
            dg[i] = match (vp, vm) {
                (Some(p), Some(m)) if p > v0 && m > v0 => (p - m) / (2.0 * h),
                (Some(p), _) if p > v0 => (p - v0) / h,
                (_, Some(m)) if m > v0 => (v0 - m) / h,
                _ => 0.0,
            };
        }
        // Back to the variables (normalised): Σ derivative_i · basis_i.
        let to_vars = |c: &[f64]| -> Vec<f64> {
            let mut out = vec![0.0; d];
            for (ci, b) in c.iter().zip(&self.basis) {
                for (o, bj) in out.iter_mut().zip(b) {
                    *o += ci * bj;
                }
            }
            out
        };
        let mut newton = to_vars(&newton);
        let gf = to_vars(&df);
        let gg = to_vars(&dg);
        let gg_norm = dot(&gg, &gg).sqrt();
        let mut descent: Vec<f64> = gf.iter().map(|g| -g).collect();
        let mut normal = vec![0.0; d];
        if gg_norm > 0.0 {
            normal = gg.iter().map(|g| g / gg_norm).collect();
            // Descent that points outward (more violation) is projected onto the tangent
            // plane; descent that points inward is kept, it leaves the boundary.
            let c = dot(&descent, &normal);
            if c > 0.0 {
                for (t, n) in descent.iter_mut().zip(&normal) {
                    *t -= c * n;
                }
            }
        }
        let norm = dot(&descent, &descent).sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return None;
        }
        let mut out = Vec::new();
        if gg_norm > 0.0 {
            let c = dot(&newton, &normal);
            if c > 0.0 {
                for (t, n) in newton.iter_mut().zip(&normal) {
                    *t -= c * n;
                }
            }
        }
        // The diagonal Newton step (in the turned basis, which lies along a valley, this is
        // nearly the full one), and half of it; at most 16 steps long.
        let newton_norm = dot(&newton, &newton).sqrt();
        if newton_norm > 0.0 && newton_norm.is_finite() {
            let scale = (16.0 * h / newton_norm).min(1.0);
            for k in [1.0, 0.5] {
                out.push(newton.iter().map(|v| k * scale * v).collect());
            }
        }
        for t in [h, 2.0 * h] {
            for inward in [0.0, 1.0 / 16.0, 1.0 / 4.0] {
                if inward > 0.0 && gg_norm == 0.0 {
                    continue;
                }
                out.push(
                    descent
                        .iter()
                        .zip(&normal)
                        .map(|(dj, nj)| t * (dj / norm) - inward * t * nj)
                        .collect(),
                );
            }
        }
        Some(out)
    }

    /// The travel since the last turn, in units of each range, if it runs along none of the
    /// basis directions (so turning the basis would give new ones).
    fn travel_off_basis(&self) -> Option<Vec<f64>> {
        let t: Vec<f64> = (0..self.anchor.len())
            .map(|j| {
                (self.center.position[j] - self.anchor[j]) / (self.bounds.hi[j] - self.bounds.lo[j])
            })
            .collect();
        let norm = dot(&t, &t).sqrt();
        if norm.is_nan() || norm <= 0.0 {
            return None;
        }
        let along = self
            .basis
            .iter()
            .any(|b| dot(b, &t).abs() >= (1.0 - 1e-9) * norm);
        (!along).then_some(t)
    }

    /// Gram–Schmidt (modified, in order) over the travel, then the old basis: the first
    /// direction is the travel, the rest complete it to an orthonormal basis. A vector whose
    /// remainder is negligible is dropped; the old basis spans the space, so `d` remain.
    fn turn_basis(&mut self, travel: Vec<f64>) {
        let d = travel.len();
        let mut out: Vec<Vec<f64>> = Vec::with_capacity(d);
        for mut v in std::iter::once(travel).chain(self.basis.iter().cloned()) {
            if out.len() == d {
                break;
            }
            for u in &out {
                let c = dot(u, &v);
                for (vj, uj) in v.iter_mut().zip(u) {
                    *vj -= c * uj;
                }
            }
            let n = dot(&v, &v).sqrt();
            if n > 1e-6 {
                out.push(v.iter().map(|x| x / n).collect());
            }
        }
        if out.len() == d {
            self.basis = out;
            self.rotations += 1;
        }
        self.anchor = self.center.position.clone();
    }

    /// The points to evaluate next; empty once the search has ended.
    pub fn ask(&self) -> &[Vec<f64>] {
        &self.poll
    }

    pub fn is_done(&self) -> bool {
        self.poll.is_empty()
    }

    /// Feeds back `(value, violation)` for every point from [`PatternSearch::ask`], in order.
    pub fn tell(&mut self, results: &[(f64, f64)]) -> Result<(), InputError> {
        if results.len() != self.poll.len() {
            return Err(InputError::new(
                "results",
                format!(
                    "expected one result per poll point ({}), got {}",
                    self.poll.len(),
                    results.len()
                ),
            ));
        }
        self.evaluations += results.len();
        let mut best: Option<usize> = None;
        let mut key = (self.center.value, self.center.violation);
        for (i, &r) in results.iter().enumerate() {
            if better(r, key) {
                key = r;
                best = Some(i);
            }
        }
        let mut model = None;
        match best {
            Some(i) => {
                let grow = if self.kinds[i] == PollKind::Pattern && self.expand {
                    2.0
                } else {
                    1.0
                };
                if self.kinds[i] == PollKind::Model {
                    self.model_moves += 1;
                }
                self.last_move = Some(
                    self.poll[i]
                        .iter()
                        .zip(&self.center.position)
                        .map(|(a, b)| grow * (a - b))
                        .collect(),
                );
                self.center = Candidate {
                    position: self.poll[i].clone(),
                    value: key.0,
                    violation: key.1,
                };
                self.moves += 1;
                // Zig-zagging down a valley moves the centre along it in small steps: once it
                // has travelled a few steps off the basis, turn the basis along the travel.
                if self.directions == PollDirections::Rotating {
                    if let Some(t) = self.travel_off_basis() {
                        if dot(&t, &t).sqrt() >= 3.0 * self.step {
                            self.turn_basis(t);
                        }
                    }
                }
            }
            None => {
                self.last_move = None;
                if self.model {
                    model = self.model_steps(results);
                }
                match self.directions {
                    PollDirections::Rotating => match self.travel_off_basis() {
                        Some(t) => self.turn_basis(t),
                        None => self.step *= 0.5,
                    },
                    PollDirections::Compass => self.step *= 0.5,
                }
            }
        }
        self.history.push(self.center.value);
        self.make_poll_with(model.as_deref().unwrap_or(&[]));
        Ok(())
    }

    /// The best point so far (the start until a poll beats it).
    pub fn best(&self) -> &Candidate {
        &self.center
    }

    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// Best value after each poll.
    pub fn history(&self) -> &[f64] {
        &self.history
    }

    /// Polls that moved the point (each one strictly improved it).
    pub fn moves(&self) -> usize {
        self.moves
    }

    /// Polls won by a model step.
    pub fn model_moves(&self) -> usize {
        self.model_moves
    }

    /// Times the basis turned along the travel.
    pub fn rotations(&self) -> usize {
        self.rotations
    }

    /// The poll directions now (orthonormal, in units of each range).
    pub fn basis(&self) -> &[Vec<f64>] {
        &self.basis
    }

    pub fn start_value(&self) -> f64 {
        self.start_value
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
