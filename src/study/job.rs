//! The jobs a study hands out, and the runner that does one anywhere (a thread, a Web Worker).

use crate::duty::{DutyCycle, DutyEvaluator, DutyIndexes};
use crate::error::InputError;
use crate::indexes::Indexes;
use crate::objective::Goal;
use crate::pso::penalised;
use crate::response::{Conditions, Evaluator};
use crate::setup::Setup;
use crate::travel_polish::{FusedTerms, TravelPolish};
use crate::vehicle::Allocation;
use serde::{Deserialize, Serialize};

/// A unit of work for a worker: evaluate allocations, or simulate one with histories.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Job {
    pub id: u64,
    /// Which run or stage it serves, for progress displays.
    pub label: String,
    pub conditions: Conditions,
    pub task: Task,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Task {
    Indexes {
        allocations: Vec<Allocation>,
        /// A search's job: only the objective and violation must be exact, so
        /// [`Evaluator::evaluate_objective_batch`] rates it (a wheel's `max_disp` may then be
        /// a bound). Left out when false.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        objective_only: bool,
    },
    Responses {
        allocation: Allocation,
        keep_every: usize,
    },
    /// Rate allocations on every condition of a duty cycle (the job's `conditions` are the
    /// base: seed, band, harmonics, window).
    DutyIndexes {
        duty: DutyCycle,
        allocations: Vec<Allocation>,
    },
    /// Steps of a restart's travel polish, run here one after another until it ends or
    /// another step would take it past `max_evaluations` (at least one step runs). Each step
    /// rates the asked point as a search does ([`Evaluator::linearise`]), ranks it by `goal`
    /// and `penalty` as the driver would, and tells the polish. The polish travels with the
    /// job and comes back advanced: the same steps in the same order as one job a step, so
    /// the same bits, without a round trip through the page's main thread per step.
    TravelPolish {
        polish: Box<TravelPolish>,
        goal: Goal,
        /// The search's exact penalty per unit of violation, if it ranks by one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        penalty: Option<f64>,
        max_evaluations: usize,
    },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum JobOutput {
    Indexes { indexes: Vec<Indexes> },
    Responses { responses: Box<Responses> },
    DutyIndexes { indexes: Vec<DutyIndexes> },
    TravelPolish { steps: Box<PolishSteps> },
}

/// A [`Task::TravelPolish`] job's answer: the polish as it stands after the steps, and each
/// step's rated point with its indexes, in order (the driver keeps the best of them and the
/// designs it hands the fused searches, as it does for any rated point).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolishSteps {
    pub polish: TravelPolish,
    pub rated: Vec<RatedPoint>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RatedPoint {
    pub position: Vec<f64>,
    pub indexes: Indexes,
}

/// The histories the paper plots (Figures 1, 5b and 14), for one allocation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Responses {
    pub t_s: Vec<f64>,
    /// Road input under wheel 1 and under wheel 4 (m).
    pub road1_m: Vec<f64>,
    pub road4_m: Vec<f64>,
    pub acc1_m_per_s2: Vec<f64>,
    pub disp1_m: Vec<f64>,
    pub relvel1_m_per_s: Vec<f64>,
    pub pitch_acc_rad_per_s2: Vec<f64>,
    pub fd1_n: Vec<f64>,
    /// Spectrum of z̈_1 at the road harmonics: frequency (Hz) and PSD ((m/s²)²/Hz).
    pub acc1_freq_hz: Vec<f64>,
    pub acc1_psd: Vec<f64>,
    /// Frequency of the PSD peak (Hz).
    pub acc1_peak_hz: f64,
    /// Time-domain indexes of the same run, beside the steady ones.
    pub indexes: Indexes,
}

/// Runs jobs, keeping the last evaluator so a stream of jobs on one road builds it once.
#[derive(Debug, Default)]
pub struct JobRunner {
    cache: Option<Evaluator>,
    duty_cache: Option<(Conditions, DutyEvaluator)>,
}

impl JobRunner {
    pub fn new() -> JobRunner {
        JobRunner::default()
    }

    pub fn run(&mut self, setup: &Setup, job: &Job) -> Result<JobOutput, InputError> {
        if let Task::DutyIndexes { duty, allocations } = &job.task {
            let fresh = match &self.duty_cache {
                Some((base, ev)) => {
                    *base != job.conditions
                        || ev.duty() != duty
                        || ev.vehicle() != &setup.vehicle
                        || ev.constraints() != &setup.constraints
                }
                None => true,
            };
            if fresh {
                let ev =
                    DutyEvaluator::new(&setup.vehicle, &job.conditions, duty, &setup.constraints)?;
                self.duty_cache = Some((job.conditions.clone(), ev));
            }
            let (_, ev) = self
                .duty_cache
                .as_ref()
                .ok_or_else(|| InputError::new("job", "no evaluator"))?;
            return Ok(JobOutput::DutyIndexes {
                indexes: allocations
                    .iter()
                    .map(|a| ev.evaluate(a))
                    .collect::<Result<_, _>>()?,
            });
        }
        let fresh = match &self.cache {
            Some(ev) => {
                ev.conditions != job.conditions
                    || ev.vehicle != setup.vehicle
                    || ev.constraints != setup.constraints
                    || ev.ride_indexes != setup.uses_ride_metrics()
            }
            None => true,
        };
        if fresh {
            self.cache = Some(
                Evaluator::new(&setup.vehicle, &job.conditions, &setup.constraints)?
                    .with_ride_indexes(setup.uses_ride_metrics()),
            );
        }
        let ev = self
            .cache
            .as_ref()
            .ok_or_else(|| InputError::new("job", "no evaluator"))?;
        match &job.task {
            Task::Indexes {
                allocations,
                objective_only,
            } => Ok(JobOutput::Indexes {
                indexes: if *objective_only {
                    ev.evaluate_objective_batch(allocations)
                } else {
                    ev.evaluate_batch(allocations)
                }
                .into_iter()
                .collect::<Result<_, _>>()?,
            }),
            Task::DutyIndexes { .. } => Err(InputError::new("job", "duty job on the wrong path")),
            Task::TravelPolish {
                polish,
                goal,
                penalty,
                max_evaluations,
            } => Ok(JobOutput::TravelPolish {
                steps: Box::new(polish_steps(
                    setup,
                    ev,
                    polish,
                    goal,
                    *penalty,
                    *max_evaluations,
                )?),
            }),
            Task::Responses {
                allocation,
                keep_every,
            } => {
                let (indexes, r) = ev.simulate(allocation, (*keep_every).max(1))?;
                let (freq, psd) = ev.plan().acc1_psd(&setup.vehicle, allocation);
                let peak = (0..psd.len())
                    .max_by(|&a, &b| psd[a].total_cmp(&psd[b]))
                    .map_or(0.0, |k| freq[k]);
                let h = r.histories;
                let wheel4 = 3.min(h.road_m.len() - 1);
                Ok(JobOutput::Responses {
                    responses: Box::new(Responses {
                        t_s: h.t_s,
                        road1_m: h.road_m[0].clone(),
                        road4_m: h.road_m[wheel4].clone(),
                        acc1_m_per_s2: h.acc1_m_per_s2,
                        disp1_m: h.disp_m[0].clone(),
                        relvel1_m_per_s: h.relvel1_m_per_s,
                        pitch_acc_rad_per_s2: h.pitch_acc_rad_per_s2,
                        fd1_n: h.fd1_n,
                        acc1_freq_hz: freq,
                        acc1_psd: psd,
                        acc1_peak_hz: peak,
                        indexes,
                    }),
                })
            }
        }
    }
}

/// Runs a [`Task::TravelPolish`] job's steps.
fn polish_steps(
    setup: &Setup,
    ev: &Evaluator,
    polish: &TravelPolish,
    goal: &Goal,
    penalty: Option<f64>,
    max_evaluations: usize,
) -> Result<PolishSteps, InputError> {
    if !polish.is_consistent(&setup.design.bounds(&setup.vehicle)) {
        return Err(InputError::new(
            "job",
            "the travel polish does not fit the setup's design space",
        ));
    }
    let mut polish = polish.clone();
    let mut rated = Vec::new();
    let most = polish.evaluations().saturating_add(max_evaluations);
    let fused = matches!(goal, Goal::Fused { .. });
    while !polish.is_done()
        && (rated.is_empty()
            || polish
                .evaluations()
                .saturating_add(polish.evaluations_per_step())
                <= most)
    {
        let Some(position) = polish.ask().first().cloned() else {
            break;
        };
        let mut allocations = polish
            .ask()
            .iter()
            .map(|x| setup.design.allocation(&setup.vehicle, x));
        let Some(allocation) = allocations.next() else {
            break;
        };
        let perturbed: Vec<Allocation> = allocations.collect();
        let l = ev.linearise(&allocation, &perturbed, fused)?;
        let raw = (goal.value(&l.indexes), l.indexes.violation);
        let held = FusedTerms::of(goal, &l.indexes, &l.perturbed_indexes);
        polish.tell(
            raw,
            penalised(raw, penalty),
            &l.peaks,
            &l.travel_m,
            held.as_ref(),
        )?;
        rated.push(RatedPoint {
            position,
            indexes: l.indexes,
        });
    }
    Ok(PolishSteps { polish, rated })
}
