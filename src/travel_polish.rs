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
//! predicted the gain well and shrinks when it did not. A fused objective U is the norm of its
//! terms `√w_j · D_j` ([`FusedTerms`]): each term but PI2's is linearised in the step and
//! PI2's is taken at `z`, and the norm of those affine terms (convex, with the curvature of a
//! Gauss–Newton model) is minimised over the same rows by cutting planes.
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

/// The norm model's cutting planes stop once the best answer's model value is within this
/// share of the predicted gain of the planes' lower bound, or after `MOST_CUTS` planes.
const CUT_GAP: f64 = 0.05;
const MOST_CUTS: usize = 16;

/// A variable whose steps keep going the same way at the edge of the trust region gets a
/// wider region of its own (twice as wide each time, up to this many times the radius, and
/// never past the largest radius); one whose step turns back gets half of it again, down to
/// the radius. Why: U's terms are large residuals (U ≈ 0.8 at a fused optimum), which the
/// Gauss–Newton model takes for linear, so it predicts about twice the gain a step makes,
/// the radius never grows, and the steps zig-zag in the variables that overshoot while the
/// few that run along the valley move one radius a step (measured on Gobi 50 free, equal
/// weights: 60 steps at 1.6e-3 of each range gained 1.4e-5 of U each, while U falls all the
/// way along a line that moves three stiffnesses by 0.3–0.4 of their range).
const MOST_SCALE: f64 = 16.0;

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
    /// A fused objective as the norm of its terms, linearised term by term; none for PI2.
    norm: Option<NormModel>,
}

/// `U(d, z) ≈ |(t + T·d, q · max(z − e0_2, 0))|`: a fused objective's terms other than
/// PI2's, each linearised in the step `d`, and PI2's term in the modelled travel `z`. The
/// norm of affine terms is convex, so cutting planes find its minimum over the program's
/// rows (a Gauss–Newton model: its curvature comes from the terms' gradients alone).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct NormModel {
    terms: Vec<f64>,
    /// Per term, its gradient per unit step of each variable (in its range).
    gradient: Vec<Vec<f64>>,
    /// `√w_2 / e0_2`, per metre.
    per_metre: f64,
    e0_m: f64,
}

impl NormModel {
    /// The model at step `d` and travel `z` (m), and its gradient in `d` and in `z`.
    fn at(&self, d: &[f64], z: f64) -> (f64, Vec<f64>, f64) {
        let moved: Vec<f64> = self
            .terms
            .iter()
            .zip(&self.gradient)
            .map(|(t, g)| t + g.iter().zip(d).map(|(g, d)| g * d).sum::<f64>())
            .collect();
        let travel = self.per_metre * (z - self.e0_m).max(0.0);
        let value = (moved.iter().map(|m| m * m).sum::<f64>() + travel * travel).sqrt();
        if value == 0.0 {
            return (0.0, vec![0.0; d.len()], 0.0);
        }
        let by_d = (0..d.len())
            .map(|j| {
                moved
                    .iter()
                    .zip(&self.gradient)
                    .map(|(m, g)| m * g[j])
                    .sum::<f64>()
                    / value
            })
            .collect();
        (value, by_d, self.per_metre * travel / value)
    }

    fn is_finite(&self) -> bool {
        self.per_metre.is_finite()
            && self.e0_m.is_finite()
            && self.terms.iter().all(|t| t.is_finite())
            && self.gradient.iter().flatten().all(|g| g.is_finite())
    }
}

/// A fused objective's terms ([`Goal::fused_terms`]) at the rated point and at each
/// difference point, from which the polish linearises each term.
#[derive(Debug, Clone, PartialEq)]
pub struct FusedTerms {
    pub terms: Vec<f64>,
    pub perturbed_terms: Vec<Vec<f64>>,
    /// `√w_2 / e0_2` (per metre) and `e0_2` (m).
    pub travel_per_metre: f64,
    pub travel_e0_m: f64,
}

impl FusedTerms {
    /// A fused `goal`'s terms at `centre` and at each `perturbed` point; `None` for any
    /// other goal.
    pub fn of(goal: &Goal, centre: &Indexes, perturbed: &[Indexes]) -> Option<FusedTerms> {
        let (terms, travel_per_metre, travel_e0_m) = goal.fused_terms(centre)?;
        Some(FusedTerms {
            terms,
            perturbed_terms: perturbed
                .iter()
                .map(|ix| goal.fused_terms(ix).map_or_else(Vec::new, |t| t.0))
                .collect(),
            travel_per_metre,
            travel_e0_m,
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
    /// Per variable, how many times the radius its step may take (1 to `MOST_SCALE`).
    scale: Vec<f64>,
    /// The last step taken, per variable in its range (empty before the first).
    last_step: Vec<f64>,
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
            scale: vec![1.0; n],
            last_step: Vec::new(),
            done: false,
            history: Vec::new(),
            bounds,
            rule,
            penalty,
        };
        p.ask_at(start.position);
        Ok(p)
    }

    /// How far variable `j` may step (in its range): the radius times its scale, at most
    /// the largest radius.
    fn width(&self, j: usize) -> f64 {
        (self.radius * self.scale[j]).min(self.max_radius)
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
            && self.scale.len() == n
            && self.scale.iter().all(|s| (1.0..=MOST_SCALE).contains(s))
            && (self.last_step.is_empty() || self.last_step.len() == n)
            && self
                .asked
                .iter()
                .all(|x| x.len() == n && x.iter().all(|v| v.is_finite()))
            && self.centre.as_ref().is_none_or(|c| {
                c.position.len() == n
                    && c.pieces.iter().all(|p| p.gradient.len() == n)
                    && c.norm.as_ref().is_none_or(|m| {
                        m.gradient.len() == m.terms.len() && m.gradient.iter().all(|g| g.len() == n)
                    })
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
        held: Option<&FusedTerms>,
    ) -> Result<(), InputError> {
        if self.done {
            return Ok(());
        }
        let n = self.bounds.dimension();
        if travel_m.len() != n
            || travel_m.iter().any(|t| t.len() != peaks.len())
            || held.is_some_and(|h| {
                h.perturbed_terms.len() != n
                    || h.perturbed_terms.iter().any(|t| t.len() != h.terms.len())
            })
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
        let norm = held.map(|h| NormModel {
            gradient: h
                .terms
                .iter()
                .enumerate()
                .map(|(k, t)| {
                    (0..n)
                        .map(|j| {
                            let range = self.bounds.hi[j] - self.bounds.lo[j];
                            (h.perturbed_terms[j][k] - t) / self.difference_step(&x, j) * range
                        })
                        .collect()
                })
                .collect(),
            terms: h.terms.clone(),
            per_metre: h.travel_per_metre,
            e0_m: h.travel_e0_m,
        });
        let rated = Centre {
            position: x,
            ranked,
            merit: raw.0 + self.penalty * raw.1.max(0.0),
            pieces,
            norm,
        };
        let finite = rated.merit.is_finite()
            && rated.pieces.iter().all(|p| p.is_finite())
            && rated.norm.as_ref().is_none_or(NormModel::is_finite);
        match &self.centre {
            None if finite => self.centre = Some(rated),
            None => {
                self.done = true;
                return Ok(());
            }
            Some(c) => {
                let gain = c.merit - rated.merit;
                let taken = finite && better(rated.ranked, c.ranked);
                // PI2's minimax steps from vertex to vertex of its peaks, and there wider
                // regions moved Paved 70 free's e0_2 from 0.28 to 0.99 % above the
                // reference; so only a fused objective's norm model gets them.
                if taken && rated.norm.is_some() {
                    let step: Vec<f64> = (0..n)
                        .map(|j| {
                            (rated.position[j] - c.position[j])
                                / (self.bounds.hi[j] - self.bounds.lo[j])
                        })
                        .collect();
                    for j in 0..n {
                        let width = self.width(j);
                        let at_edge = step[j].abs() >= 0.5 * width;
                        match self.last_step.get(j) {
                            Some(&last) if at_edge && last * step[j] > 0.0 => {
                                self.scale[j] = (2.0 * self.scale[j]).min(MOST_SCALE);
                            }
                            Some(&last) if last * step[j] < 0.0 => {
                                self.scale[j] = (0.5 * self.scale[j]).max(1.0);
                            }
                            _ => {}
                        }
                    }
                    self.last_step = step;
                }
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

    /// The model's best step at `centre` within the present radius (in units of each
    /// range) and the merit it predicts that step to gain; `None` if it has no solution.
    fn model_step(&self, centre: &Centre) -> Option<(Vec<f64>, f64)> {
        match &centre.norm {
            Some(norm) => self.norm_step(centre, norm),
            None => self.minimax_step(centre),
        }
    }

    /// PI2's model: the linear program of the minimax, `z` above wheel 1's linearised peaks.
    /// A program the simplex cannot finish within its pivot cap (here or in the planes of
    /// [`TravelPolish::norm_step`]) gives no step, and the polish ends there: bounded, at the
    /// best point it has rated.
    fn minimax_step(&self, centre: &Centre) -> Option<(Vec<f64>, f64)> {
        let p = self.program(centre)?;
        let solution = p.lp.minimise_from(&p.start).ok()?;
        let d: Vec<f64> = p.step.iter().map(|&v| solution.x[v]).collect();
        let gain = p.at_centre - solution.objective;
        (gain.is_finite() && d.iter().all(|x| x.is_finite())).then_some((d, gain))
    }

    /// The norm model of a fused objective minimised over the program's rows by Kelley's
    /// cutting planes: `z` is wheel 1's modelled travel, `u` lies above a tangent plane of
    /// the model at each point tried so far, and each solve adds the plane at its answer,
    /// until the answer's model value is within `CUT_GAP` of the gain of the solve's
    /// lower bound, or after `MOST_CUTS` planes. The best answer by its model value wins.
    fn norm_step(&self, centre: &Centre, norm: &NormModel) -> Option<(Vec<f64>, f64)> {
        let n = self.bounds.dimension();
        let zeros = vec![0.0; n];
        let mut p = self.program(centre)?;
        let z_start = p.start[p.z];
        let penalty_start = p.at_centre - z_start;
        let at_centre = norm.at(&zeros, z_start).0 + penalty_start;
        let u = p.lp.add_variable(1.0, f64::NEG_INFINITY, f64::INFINITY);
        // The program's own cost on `z` is replaced by the planes': `u` is the model.
        p.lp.set_cost(p.z, 0.0);
        let mut tried: (Vec<f64>, f64) = (zeros.clone(), z_start);
        let mut best: Option<(Vec<f64>, f64)> = None;
        // Each plane's slope in `z` and its offset: what `u` must be at the start.
        let mut planes: Vec<(f64, f64)> = Vec::new();
        for _ in 0..MOST_CUTS {
            let (value, by_d, by_z) = norm.at(&tried.0, tried.1);
            let offset =
                value - by_d.iter().zip(&tried.0).map(|(g, d)| g * d).sum::<f64>() - by_z * tried.1;
            let mut row: Vec<(usize, f64)> = p.step.iter().copied().zip(by_d).collect();
            row.push((p.z, by_z));
            row.push((u, -1.0));
            p.lp.add_row(row, -offset);
            planes.push((by_z, offset));
            let mut start = p.start.clone();
            start.push(
                planes
                    .iter()
                    .map(|(by_z, offset)| by_z * z_start + offset)
                    .fold(f64::NEG_INFINITY, f64::max),
            );
            let solution = p.lp.minimise_from(&start).ok()?;
            let d: Vec<f64> = p.step.iter().map(|&v| solution.x[v]).collect();
            // Wheel 1's modelled travel at `d`: the tallest linearised peak.
            let travel = centre
                .pieces
                .iter()
                .filter(|q| q.wheel == 0)
                .map(|q| q.height_m + q.gradient.iter().zip(&d).map(|(g, d)| g * d).sum::<f64>())
                .fold(0.0f64, f64::max);
            let slack_cost = solution.objective - solution.x[u];
            let merit = norm.at(&d, travel).0 + slack_cost;
            if !merit.is_finite() || d.iter().any(|x| !x.is_finite()) {
                return None;
            }
            let lower = solution.objective;
            if best.as_ref().is_none_or(|b| merit < b.1) {
                best = Some((d.clone(), merit));
            }
            let best_merit = best.as_ref().map_or(merit, |b| b.1);
            if best_merit - lower <= CUT_GAP * (at_centre - lower).max(0.0) {
                break;
            }
            tried = (d, travel);
        }
        best.map(|(d, merit)| (d, at_centre - merit))
    }

    /// The rows every model shares, started at the centre (d = 0), which every row allows:
    /// the step inside the box and the trust region; `z ≥ 0` above each of wheel 1's
    /// linearised peaks (at the tallest), at a cost of 1 per metre; and each other wheel's
    /// bounds, each with a slack at its bound's excess.
    fn program(&self, centre: &Centre) -> Option<Program> {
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
        let mut lp = LinearProgram::new();
        let mut start = Vec::new();
        let step: Vec<usize> = (0..n)
            .map(|j| {
                let range = self.bounds.hi[j] - self.bounds.lo[j];
                let x = centre.position[j];
                let lo = ((self.bounds.lo[j] - x) / range).max(-self.width(j));
                let hi = ((self.bounds.hi[j] - x) / range).min(self.width(j));
                start.push(0.0);
                lp.add_variable(0.0, lo.min(0.0), hi.max(0.0))
            })
            .collect();
        let z = lp.add_variable(1.0, 0.0, f64::INFINITY);
        let row = |g: &[f64]| -> Vec<(usize, f64)> {
            step.iter().copied().zip(g.iter().copied()).collect()
        };
        let mut z_start = 0.0f64;
        for p in pieces.iter().filter(|p| p.wheel == 0) {
            let mut e = row(&p.gradient);
            e.push((z, -1.0));
            lp.add_row(e, -p.height_m);
            z_start = z_start.max(p.height_m);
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
                    let mut e = row(&g);
                    e.push((s, -1.0));
                    lp.add_row(e, bound - p.height_m);
                    excess = excess.max(p.height_m - bound);
                }
                start.push(excess);
                at_centre += self.penalty * excess;
            }
        }
        Some(Program {
            lp,
            start,
            step,
            z,
            at_centre,
        })
    }
}

/// A model's linear program with its start at the centre: the step's variables, `z`, and
/// the merit the program counts at the start.
struct Program {
    lp: LinearProgram,
    start: Vec<f64>,
    step: Vec<usize>,
    z: usize,
    at_centre: f64,
}

impl Piece {
    fn is_finite(&self) -> bool {
        self.height_m.is_finite() && self.gradient.iter().all(|g| g.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A polish of 2 variables on the unit box, centred at (0.5, 0.5) with a trust region
    /// of ± `radius`, and a centre whose norm model is `|(t + T·d, max(h + g·d − e0, 0))|`
    /// (q = 1 per metre) with one peak of wheel 1 and no other wheel.
    fn norm_case(radius: f64, t: Vec<f64>, big_t: Vec<Vec<f64>>, peak: (f64, Vec<f64>)) -> f64 {
        let bounds = Bounds::new(vec![0.0; 2], vec![1.0; 2]).unwrap();
        let rule = TravelRule {
            bounded_by: vec![None],
            travel_limit_m: None,
        };
        let start = Candidate {
            position: vec![0.5; 2],
            value: 0.0,
            violation: 0.0,
        };
        let mut polish = TravelPolish::new(bounds, rule, 2.0, start, radius, 1e-4, 1000).unwrap();
        polish.radius = radius;
        let centre = Centre {
            position: vec![0.5; 2],
            ranked: (0.0, 0.0),
            merit: 0.0,
            pieces: vec![Piece {
                wheel: 0,
                height_m: peak.0,
                gradient: peak.1,
            }],
            norm: Some(NormModel {
                terms: t,
                gradient: big_t,
                per_metre: 1.0,
                e0_m: 1.0,
            }),
        };
        let norm = centre.norm.clone().unwrap();
        polish.norm_step(&centre, &norm).unwrap().1
    }

    /// The cutting planes find the norm model's minimum over the trust region to within
    /// `CUT_GAP` of the gain: where it is 0 inside the region (the gain is the model at the
    /// centre, √(0.3² + 0.1²)), and where the region holds the step to half of it (a norm
    /// of identity-mapped terms at (0.6, 0.8) with a region of ± 0.5: the nearest point of
    /// the square to −t is (−0.5, −0.5), leaving |(0.1, 0.3)|).
    #[test]
    fn the_norm_model_is_minimised_over_the_trust_region() {
        let gain = norm_case(0.5, vec![0.3], vec![vec![1.0, 0.0]], (1.1, vec![0.0, -1.0]));
        let best = 0.1f64.hypot(0.3);
        assert!(
            gain <= best + 1e-12 && gain >= (1.0 - CUT_GAP) * best,
            "{gain}"
        );
        let gain = norm_case(
            0.5,
            vec![0.6, 0.8],
            vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            (0.5, vec![0.0, 0.0]),
        );
        let best = 1.0 - 0.1f64.hypot(0.3);
        assert!(
            gain <= best + 1e-12 && gain >= (1.0 - CUT_GAP) * best,
            "{gain}"
        );
    }
}
