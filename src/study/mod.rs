//! The paper's study (SPEC §9) as a job state machine.
//!
//! The driver owns every swarm and decides what to evaluate next; it never evaluates a
//! particle itself. Callers pump it: take [`Job`]s, run them anywhere ([`JobRunner`]), hand the
//! outputs back. Natively a thread pool does that, in the page a pool of Web Workers. A run's
//! swarm only moves once its whole generation is back, and stages change only when every run
//! of a stage is done, so the report is the same bits whatever the number of threads or
//! workers and whatever order the jobs finish in.
//!
//! Stages: the five single-index searches (e0_j) in parallel; then the equal- and
//! expert-weight fused searches; then a self-check (a fused optimum with PI_j < e0_j means a
//! single search fell short: that search re-runs from the better point, and the fused
//! searches re-run against the corrected e0); then the response histories and the sweep.
//!
//! Files: `job` (the unit of work and its runner), `report` (what a study produces),
//! `driver` (the state machine), `native` (loops that pump the driver here), `wire` (a
//! particle job's output as one flat array, for the page's workers).

mod driver;
mod job;
mod native;
mod report;
mod wire;

pub use driver::{
    evaluations_at_most, single_index_swarms, Phase, Progress, RunState, StageProgress,
    StudyDriver, RUN_NAMES,
};
pub use job::{Job, JobOutput, JobRunner, PolishSteps, RatedPoint, Responses, Task};
#[cfg(not(target_arch = "wasm32"))]
pub use native::run_native;
pub use native::run_serial;
pub use report::{
    Baseline, Certificate, ConditionReport, Continuation, DutyReport, ModalSet, Optimum, Repair,
    ResponseSet, RunName, SingleConditionOptimum, StudyReport, SweepPoint, Table3, Table3Extra,
    SPREAD_WARNING_PERCENT,
};
pub use wire::{decode_output, encode_output};
