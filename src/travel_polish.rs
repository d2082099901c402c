//! The polish of a PI2 search and of a fused search: wheel 1's largest travel (or U, which
//! rises with it) minimised by sequential linear programming over the travel peaks
//! (trackride; docs/MODEL.md §7).
//!
//! Why not the pattern search the other indexes get: PI2 is the largest of many nearly
//! equal peaks of wheel 1's travel, and under the front-wheel rule every other wheel's
//! largest peak must stay below it. At the optimum several peaks of several wheels are equal
//! at once, so the function has a kink along every direction a pattern search polls, and
//! the search stops at a kink that is not the optimum (measured: 0.5–1.6 % above it in free
//! mode). Each peak alone is smooth in the allocation, though (its slope in time is zero, so
//! to first order it moves as the travel at its fixed time does). So each step here rates
//! the travel at every tall peak at the centre and one step along each variable, and solves
//! the linear program of the minimax: minimise `z` over a step `d` inside a trust region and
//! the box, with `z` above every peak of wheel 1 and each other wheel's peaks below its
//! side's front wheel's tallest (and under the travel limit, if any) up to a slack that costs
//! `pso::TRAVEL_PENALTY` per metre, the exact penalty of the minimax. The step is taken when the
//! rated point ranks better than the centre; the trust region grows when the linear model
//! predicted the gain well and shrinks when it did not. A fused objective is modelled as
//! `c·d + a·z`, with `c` its gradient with wheel 1's travel held ([`HeldTravel`]) and `a` its
//! slope per metre of that travel.
//!
//! The linear programs are solved by [`crate::linear_program`], a dense simplex in plain
//! `f64` arithmetic with a cap on its pivots, so every step ends within a known time and the
//! bits are the same natively and in wasm.

use crate::error::InputError;
use crate::indexes::{Constraints, Indexes};
use crate::linear_program::LinearProgram;
use crate::objective::Goal;
use crate::pso::{better, Bounds, Candidate};
use crate::response::steady::Peak;
use crate::vehicle::{Side, Vehicle};
use serde::{Deserialize, Serialize};

/// Forward-difference step of each variable, as a share of its range.
const DIFFERENCE_STEP: f64 = 1e-6;

/// The linear model keeps every other wheel's peaks this share below its front wheel's
/// tallest (and below the travel limit): the peaks curve, and a step that only just meets
/// the rule in the model breaks it by a hair in the rated design, which then loses to the
/// centre under the feasibility rules (measured on 6 PI2 optima: with no margin the best
/// feasible design was up to 1.3 % higher).
const RULE_MARGIN: f64 = 1e-4;

/// The trust region grows up to this many times the first step.
const MOST_GROWTH: f64 = 4.0;

/// Which travels the polish minimises and bounds, from the vehicle and the constraints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TravelRule {
    /// Per wheel, the front wheel whose largest travel bounds it under the front-wheel rule
    /// (none for the front wheels, or without the rule).
    pub bounded_by: Vec<Option<usize>>,
    /// The bump-stop clearance of every wheel (m), if any.
    pub travel_limit_m: Option<f64>,
}

impl TravelRule {
    pub fn new(vehicle: &Vehicle, constraints: &Constraints) -> TravelRule {
        let fronts = [Side::Left, Side::Right].map(|s| vehicle.front_wheel(s));
        let bounded_by = vehicle
            .wheels
            .iter()
            .enumerate()
            .map(|(i, w)| {
                let front = fronts[usize::from(w.side() == Side::Right)];
                (constraints.front_wheel_rule && i != front).then_some(front)
            })
            .collect();
        TravelRule {
            bounded_by,
            travel_limit_m: constraints.travel_limit_m,
        }
    }
}

/// One peak as the linear model sees it: its height |travel| (m) and the height's gradient
/// per unit step of each variable measured in its range.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Piece {
    wheel: usize,
    height_m: f64,
    gradient: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Centre {
    position: Vec<f64>,
    /// The rating as the search ranks it.
    ranked: (f64, f64),
    /// `value + penalty · violation`, what the linear model predicts.
    merit: f64,
    pieces: Vec<Piece>,
    /// The objective's gradient per unit step of each variable (in its range) with wheel 1's
    /// largest travel held; zero for PI2 itself.
    held_gradient: Vec<f64>,
    /// The objective's change per metre of wheel 1's largest travel; 1 for PI2 itself.
    per_travel: f64,
}

/// How a fused objective depends on the allocation besides wheel 1's largest travel, at the
/// rated point: its value at each difference point with that travel held at the rated
/// point's, and its change per metre of that travel.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldTravel {
    pub values: Vec<f64>,
    pub per_travel: f64,
}

impl HeldTravel {
    /// How a fused `goal` moves with wheel 1's largest travel held at `centre`'s: its value
    /// at each perturbed point with PI2 set to the centre's, and its slope per metre of PI2
    /// (by a forward difference of 10⁻⁷ of PI2). `None` for any other goal.
    pub fn of(goal: &Goal, centre: &Indexes, perturbed: &[Indexes]) -> Option<HeldTravel> {
        if !matches!(goal, Goal::Fused { .. }) {
            return None;
        }
        let held = |ix: &Indexes, pi2: f64| {
            let mut pi = ix.pi;
            pi[1] = pi2;
            goal.value(&Indexes { pi, ..ix.clone() })
        };
        let step = 1e-7 * centre.pi[1].abs().max(f64::MIN_POSITIVE);
        Some(HeldTravel {
            values: perturbed.iter().map(|ix| held(ix, centre.pi[1])).collect(),
            per_travel: (held(centre, centre.pi[1] + step) - goal.value(centre)) / step,
        })
    }
}

/// The polish, ask/tell like [`crate::pso::PatternSearch`]: `ask` gives the point to rate
/// and one point a small step along each variable; `tell` takes the point's rating and
/// [`crate::response::Evaluator::linearise`]'s peaks and travels. Its whole state
/// serialises, so a study job can carry it to a worker, which runs a chunk of steps there
/// and hands it back (`study::Task::TravelPolish`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TravelPolish {
    bounds: Bounds,
    rule: TravelRule,
    /// Weight of the constraints' excess (per metre) in the model and in its merit.
    penalty: f64,
    radius: f64,
    min_radius: f64,
    max_radius: f64,
    cap: usize,
    spent: usize,
    centre: Option<Centre>,
    /// The point to rate, then the point one difference step along each variable.
    asked: Vec<Vec<f64>>,
    /// What the linear model predicted the asked point's merit to fall by.
    predicted_gain: f64,
    done: bool,
    history: Vec<f64>,
}

impl TravelPolish {
    /// Starts at `start` (whose rating is taken again with its peaks) with a trust region of
    /// `initial_step` of each range, ending when it falls below `min_step` or when another
    /// step would take the evaluations past `cap` (each step rates `1 + variables` points).
    /// `penalty` weighs the constraints' excess (per metre) against the objective: at least
    /// the objective's change per metre of wheel 1's travel (`pso::TRAVEL_PENALTY` for PI2).
    pub fn new(
        bounds: Bounds,
        rule: TravelRule,
        penalty: f64,
        start: Candidate,
        initial_step: f64,
        min_step: f64,
        cap: usize,
    ) -> Result<TravelPolish, InputError> {
        let n = bounds.dimension();
        if start.position.len() != n {
            return Err(InputError::new(
                "polish",
                format!("start has {} variables, bounds {n}", start.position.len()),
            ));
        }
        let mut p = TravelPolish {
            radius: initial_step,
            min_radius: min_step,
            max_radius: MOST_GROWTH * initial_step,
            cap,
            spent: 0,
            centre: None,
            asked: Vec::new(),
            predicted_gain: 0.0,
            done: false,
            history: Vec::new(),
            bounds,
            rule,
            penalty,
        };
        p.ask_at(start.position);
        Ok(p)
    }

    /// Evaluations one step costs: the point and one difference point per variable.
    pub fn evaluations_per_step(&self) -> usize {
        1 + self.bounds.dimension()
    }

    /// Asks for `x` and its difference points, or ends the polish if the cap forbids.
    fn ask_at(&mut self, x: Vec<f64>) {
        if self.spent.saturating_add(self.evaluations_per_step()) > self.cap {
            self.done = true;
            self.asked.clear();
            return;
        }
        let mut asked = vec![x.clone()];
        for j in 0..x.len() {
            let mut xj = x.clone();
            xj[j] += self.difference_step(&x, j);
            asked.push(xj);
        }
        self.asked = asked;
    }

    fn difference_step(&self, x: &[f64], j: usize) -> f64 {
        let h = DIFFERENCE_STEP * (self.bounds.hi[j] - self.bounds.lo[j]);
        if x[j] + h > self.bounds.hi[j] {
            -h
        } else {
            h
        }
    }

    /// The point to rate, then one point per variable: empty once done.
    pub fn ask(&self) -> &[Vec<f64>] {
        &self.asked
    }

    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Points rated so far.
    pub fn evaluations(&self) -> usize {
        self.spent
    }

    /// Whether a state that travelled (a job's) is one this type could have built in the
    /// search box `bounds`: every length as `new` and `tell` leave them, so `tell` cannot
    /// index past them.
    pub fn is_consistent(&self, bounds: &Bounds) -> bool {
        let n = bounds.dimension();
        self.bounds == *bounds
            && [
                self.radius,
                self.min_radius,
                self.max_radius,
                self.predicted_gain,
            ]
            .iter()
            .all(|x| x.is_finite())
            && self.asked.len() == if self.done { 0 } else { n + 1 }
            && self
                .asked
                .iter()
                .all(|x| x.len() == n && x.iter().all(|v| v.is_finite()))
            && self.centre.as_ref().is_none_or(|c| {
                c.position.len() == n
                    && c.held_gradient.len() == n
                    && c.pieces.iter().all(|p| p.gradient.len() == n)
            })
    }

    /// The centre's ranked value after each step.
    pub fn history(&self) -> &[f64] {
        &self.history
    }

    /// Takes the asked point's rating (`raw` as rated, `ranked` as the search ranks it), its
    /// peaks, and the travel at those peaks for each difference point, in `ask` order; for a
    /// fused objective also `held` (PI2 itself: `None`).
    pub fn tell(
        &mut self,
        raw: (f64, f64),
        ranked: (f64, f64),
        peaks: &[Peak],
        travel_m: &[Vec<f64>],
        held: Option<&HeldTravel>,
    ) -> Result<(), InputError> {
        if self.done {
            return Ok(());
        }
        let n = self.bounds.dimension();
        if travel_m.len() != n
            || travel_m.iter().any(|t| t.len() != peaks.len())
            || held.is_some_and(|h| h.values.len() != n)
        {
            return Err(InputError::new(
                "job",
                "the travel polish's answer does not match what it asked",
            ));
        }
        self.spent = self.spent.saturating_add(self.evaluations_per_step());
        let x = self.asked[0].clone();
        let pieces = peaks
            .iter()
            .enumerate()
            .filter(|(_, p)| p.wheel < self.rule.bounded_by.len())
            .map(|(k, p)| {
                let sign = if p.travel_m < 0.0 { -1.0 } else { 1.0 };
                let gradient = (0..n)
                    .map(|j| {
                        let h = self.difference_step(&x, j);
                        let range = self.bounds.hi[j] - self.bounds.lo[j];
                        sign * (travel_m[j][k] - p.travel_m) / h * range
                    })
                    .collect();
                Piece {
                    wheel: p.wheel,
                    height_m: p.travel_m.abs(),
                    gradient,
                }
            })
            .collect();
        let held_gradient: Vec<f64> = (0..n)
            .map(|j| {
                held.map_or(0.0, |h| {
                    let range = self.bounds.hi[j] - self.bounds.lo[j];
                    (h.values[j] - raw.0) / self.difference_step(&x, j) * range
                })
            })
            .collect();
        let rated = Centre {
            position: x,
            ranked,
            merit: raw.0 + self.penalty * raw.1.max(0.0),
            pieces,
            per_travel: held.map_or(1.0, |h| h.per_travel),
            held_gradient,
        };
        let finite = rated.merit.is_finite()
            && rated.pieces.iter().all(|p| p.is_finite())
            && rated.per_travel.is_finite()
            && rated.held_gradient.iter().all(|g| g.is_finite());
        match &self.centre {
            None if finite => self.centre = Some(rated),
            None => {
                self.done = true;
                return Ok(());
            }
            Some(c) => {
                let gain = c.merit - rated.merit;
                let taken = finite && better(rated.ranked, c.ranked);
                if taken && gain >= 0.75 * self.predicted_gain {
                    self.radius = (2.0 * self.radius).min(self.max_radius);
                } else if !taken || gain < 0.25 * self.predicted_gain {
                    self.radius *= 0.5;
                }
                if taken {
                    self.centre = Some(rated);
                }
            }
        }
        let Some(centre) = self.centre.clone() else {
            self.done = true;
            return Ok(());
        };
        self.history.push(centre.ranked.0);
        // A step the model sees no gain in ends at this radius; the next, smaller one may
        // still find one, until the radius is spent.
        while self.radius >= self.min_radius {
            let Some((step, gain)) = self.model_step(&centre) else {
                break;
            };
            let trial: Vec<f64> = (0..n)
                .map(|j| {
                    let range = self.bounds.hi[j] - self.bounds.lo[j];
                    (centre.position[j] + step[j] * range)
                        .clamp(self.bounds.lo[j], self.bounds.hi[j])
                })
                .collect();
            if gain > 1e-12 * centre.merit.abs() && trial != centre.position {
                self.predicted_gain = gain;
                self.ask_at(trial);
                return Ok(());
            }
            self.radius *= 0.5;
        }
        self.done = true;
        self.asked.clear();
        Ok(())
    }

    /// The linear program at `centre` within the present radius: the step (in units of each
    /// range) and the merit the model predicts it to gain; `None` if it has no solution.
    fn model_step(&self, centre: &Centre) -> Option<(Vec<f64>, f64)> {
        let n = self.bounds.dimension();
        let pieces = &centre.pieces;
        let wheels = self.rule.bounded_by.len();
        let tallest = |w: usize| {
            pieces
                .iter()
                .filter(|p| p.wheel == w)
                .max_by(|a, b| a.height_m.total_cmp(&b.height_m))
        };
        // The model needs a peak of wheel 1 to minimise.
        tallest(0)?;
        // The program starts at the centre (d = 0), which every row allows: `z` at the
        // tallest of wheel 1's modelled peaks and each slack at its bound's excess.
        let mut lp = LinearProgram::new();
        let mut start = Vec::new();
        let step: Vec<usize> = (0..n)
            .map(|j| {
                let range = self.bounds.hi[j] - self.bounds.lo[j];
                let x = centre.position[j];
                let lo = ((self.bounds.lo[j] - x) / range).max(-self.radius);
                let hi = ((self.bounds.hi[j] - x) / range).min(self.radius);
                start.push(0.0);
                lp.add_variable(0.0, lo.min(0.0), hi.max(0.0))
            })
            .collect();
        // PI2's model is a travel, never below 0; a fused objective's may be.
        let plain = centre.held_gradient.iter().all(|&c| c == 0.0);
        let z = lp.add_variable(
            1.0,
            if plain { 0.0 } else { f64::NEG_INFINITY },
            f64::INFINITY,
        );
        let row = |g: &[f64], scale: f64| -> Vec<(usize, f64)> {
            step.iter()
                .zip(g)
                .map(|(&v, &gj)| (v, scale * gj))
                .collect()
        };
        // The model's merit at the centre, term by term as the program counts it: the
        // objective as `a · (wheel 1's tallest peak) + c · d` (a = 1, c = 0 for PI2).
        let a = centre.per_travel;
        let mut z_start = if plain { 0.0 } else { f64::NEG_INFINITY };
        for p in pieces.iter().filter(|p| p.wheel == 0) {
            let g: Vec<f64> = p
                .gradient
                .iter()
                .zip(&centre.held_gradient)
                .map(|(gp, c)| a * gp + c)
                .collect();
            let mut e = row(&g, 1.0);
            e.push((z, -1.0));
            lp.add_row(e, -a * p.height_m);
            z_start = z_start.max(a * p.height_m);
        }
        start.push(z_start);
        let mut at_centre = z_start;
        for w in 0..wheels {
            let front = self.rule.bounded_by[w].and_then(tallest);
            let own: Vec<&Piece> = pieces.iter().filter(|p| p.wheel == w).collect();
            if own.is_empty() {
                continue;
            }
            // The wheel's bounds, each with a slack of its own: its front wheel's tallest peak,
            // which moves with the step, and the travel limit, which does not.
            let limits = [
                front.map(|f| ((1.0 - RULE_MARGIN) * f.height_m, Some(&f.gradient))),
                self.rule
                    .travel_limit_m
                    .map(|limit| ((1.0 - RULE_MARGIN) * limit, None)),
            ];
            for (bound, moving) in limits.into_iter().flatten() {
                let s = lp.add_variable(self.penalty, 0.0, f64::INFINITY);
                let mut excess = 0.0f64;
                for p in &own {
                    let g: Vec<f64> = match moving {
                        Some(fg) => p.gradient.iter().zip(fg).map(|(a, b)| a - b).collect(),
                        None => p.gradient.clone(),
                    };
                    let mut e = row(&g, 1.0);
                    e.push((s, -1.0));
                    lp.add_row(e, bound - p.height_m);
                    excess = excess.max(p.height_m - bound);
                }
                start.push(excess);
                at_centre += self.penalty * excess;
            }
        }
        // A program the simplex cannot finish within its pivot cap gives no step, and the
        // polish ends there: bounded, at the best point it has rated.
        let solution = lp.minimise_from(&start).ok()?;
        let d: Vec<f64> = step.iter().map(|&v| solution.x[v]).collect();
        let gain = at_centre - solution.objective;
        (gain.is_finite() && d.iter().all(|x| x.is_finite())).then_some((d, gain))
    }
}

impl Piece {
    fn is_finite(&self) -> bool {
        self.height_m.is_finite() && self.gradient.iter().all(|g| g.is_finite())
    }
}
