//! wasm-bindgen bindings: the page's and the workers' door into the core. No physics here:
//! each function converts JS values with serde-wasm-bindgen, calls the core and converts back
//! (the study's jobs travel as JSON text, [`PageJob`], and a particle job's output as one
//! `Float64Array`, src/study/wire.rs: both are most of a study's messages).
//!
//! Errors reach JS as tagged plain objects, one shape per kind of [`Error`]:
//! `{kind: "input", field, message}` for input the core refuses (the page shows it next to
//! the input it names) and `{kind: "fault", message}` for an internal fault (a bug; the page
//! retries it on a fresh worker). Absent options are `null`, as in the JSON schema.

use crate::error::{Error, Fault, InputError};
use crate::response::{Evaluator, Method, Window};
use crate::setup::Setup;
use crate::study::{Job, JobOutput, JobRunner, StudyDriver};
use crate::vehicle::Allocation;
use serde::Serialize;
use wasm_bindgen::prelude::*;

/// Plain objects, not JS Maps, so the page can read fields directly and JSON.stringify works;
/// `None` becomes `null`, so a value reads the same whether it came from here or from JSON.
fn serializer() -> serde_wasm_bindgen::Serializer {
    serde_wasm_bindgen::Serializer::new()
        .serialize_maps_as_objects(true)
        .serialize_missing_as_null(true)
}

fn to_js<T: Serialize>(value: &T) -> Result<JsValue, JsValue> {
    value
        .serialize(&serializer())
        .map_err(|e| fault(format!("a result could not be converted for JS: {e}")))
}

/// The one place an [`Error`] becomes a JS value.
fn js_error(e: &Error) -> JsValue {
    #[derive(Serialize)]
    #[serde(tag = "kind", rename_all = "snake_case")]
    enum Tagged<'a> {
        Input { field: &'a str, message: &'a str },
        Fault { message: &'a str },
    }
    let tagged = match e {
        Error::Input(e) => Tagged::Input {
            field: &e.field,
            message: &e.message,
        },
        Error::Fault(e) => Tagged::Fault {
            message: &e.message,
        },
    };
    tagged
        .serialize(&serializer())
        .unwrap_or_else(|_| JsValue::from_str(&e.to_string()))
}

fn input_error(e: InputError) -> JsValue {
    js_error(&Error::Input(e))
}

fn input(field: &str, message: &str) -> JsValue {
    input_error(InputError::new(field, message))
}

fn fault(message: impl Into<String>) -> JsValue {
    js_error(&Error::Fault(Fault::new(message)))
}

/// Reads a value the user supplied (an allocation, a report from a file): a mismatch is
/// theirs, named by `what`.
fn from_user<T: serde::de::DeserializeOwned>(value: JsValue, what: &str) -> Result<T, JsValue> {
    serde_wasm_bindgen::from_value(value).map_err(|e| input(what, &e.to_string()))
}

/// Reads a value the page itself built (a job, a job's output): a mismatch is a bug.
fn from_page<T: serde::de::DeserializeOwned>(value: JsValue, what: &str) -> Result<T, JsValue> {
    serde_wasm_bindgen::from_value(value)
        .map_err(|e| fault(format!("the page sent a malformed {what}: {e}")))
}

/// Setups go through JSON text and the share module's strict reader: serde-wasm-bindgen
/// would quietly take the first five entries of a six-entry weight list.
fn setup_from(value: JsValue) -> Result<Setup, JsValue> {
    let text: String = js_sys::JSON::stringify(&value)
        .map_err(|_| input("setup", "is not representable as JSON"))?
        .into();
    crate::share::decode_setup_json(&text).map_err(input_error)
}

/// The embedded default setup: paper Table 5 vehicle, Gobi at 50 km/h, SPEC defaults.
#[wasm_bindgen]
pub fn default_setup() -> Result<JsValue, JsValue> {
    to_js(&Setup::default())
}

/// The trade-off front's default settings and its range of points (`{settings, min_points,
/// max_points}`), so the page's controls start from the core's values, not a copy of them.
#[wasm_bindgen]
pub fn front_defaults() -> Result<JsValue, JsValue> {
    #[derive(Serialize)]
    struct FrontDefaults {
        settings: crate::front::FrontSettings,
        min_points: usize,
        max_points: usize,
    }
    to_js(&FrontDefaults {
        settings: crate::front::FrontSettings::default(),
        min_points: crate::front::MIN_POINTS,
        max_points: crate::front::MAX_POINTS,
    })
}

/// `null` when the setup is valid, else `{kind: "input", field, message}`.
#[wasm_bindgen]
pub fn validate_setup(setup: JsValue) -> JsValue {
    match setup_from(setup) {
        Ok(_) => JsValue::NULL,
        Err(e) => e,
    }
}

#[derive(Serialize)]
struct SetupInfo {
    period_s: f64,
    window_start_s: f64,
    window_s: f64,
    periods: usize,
    time_step_s: f64,
    time_steps: usize,
    /// Wheel indexes that share one ks/cs under the allocation mode.
    groups: Vec<Vec<usize>>,
    expert_mean: [f64; 5],
    expert_weights: crate::objective::WeightVector,
    /// Most particle evaluations a study can take (7 runs, no repairs), for the cost estimate.
    evaluations_at_most: usize,
    sweep_points: usize,
    static_load_baseline: Vec<f64>,
    /// The duty cycle's shares as the study uses them (normalised), or null without one.
    duty_shares: Option<crate::duty::Shares>,
}

/// Derived facts the page shows beside the inputs: the window, the cost of a study, the
/// expert mean. Throws `{kind: "input", field, message}` for an invalid setup.
#[wasm_bindgen]
pub fn setup_info(setup: JsValue) -> Result<JsValue, JsValue> {
    let s = setup_from(setup)?;
    let run = s.run_conditions().map_err(input_error)?;
    let w = Window::new(&run, &s.vehicle);
    let base = s.design.baseline(&s.vehicle);
    let loads = crate::model::Model::new(&s.vehicle, &base)
        .map_err(input_error)?
        .static_loads_n();
    to_js(&SetupInfo {
        period_s: w.period_s,
        window_start_s: w.t0_s,
        window_s: w.duration_s(),
        periods: w.periods,
        time_step_s: w.time_step_s(),
        time_steps: w.time_steps(),
        groups: s.design.groups(&s.vehicle),
        expert_mean: s.weights.expert_mean().map_err(input_error)?,
        expert_weights: s.weights.expert().map_err(input_error)?,
        evaluations_at_most: crate::study::evaluations_at_most(&s),
        sweep_points: if s.study.sweep {
            4 * s.study.sweep_speeds_kmh.len()
        } else {
            0
        },
        static_load_baseline: loads,
        duty_shares: s
            .duty
            .as_ref()
            .map(|d| d.shares())
            .transpose()
            .map_err(input_error)?,
    })
}

/// The example mission the page's duty-cycle panel starts from ([`crate::duty::DutyCycle`]'s
/// default): roads as the names `--road` takes.
#[wasm_bindgen]
pub fn default_duty() -> Result<JsValue, JsValue> {
    to_js(&crate::duty::DutyCycle::default())
}

/// Indexes, static loads and modes of one allocation (`null` = the setup's baseline).
/// `method` is "steady" or "time".
#[wasm_bindgen]
pub fn simulate(setup: JsValue, allocation: JsValue, method: &str) -> Result<JsValue, JsValue> {
    let s = setup_from(setup)?;
    let alloc: Allocation = if allocation.is_null() || allocation.is_undefined() {
        s.design.baseline(&s.vehicle)
    } else {
        from_user(allocation, "allocation")?
    };
    let method = match method {
        "steady" => Method::Steady,
        "time" => Method::Time,
        other => {
            return Err(input(
                "method",
                &format!("expected steady or time, got '{other}'"),
            ))
        }
    };
    let run = s.run_conditions().map_err(input_error)?;
    let ev = Evaluator::new(&s.vehicle, &run, &s.constraints).map_err(input_error)?;
    let report = ev.report(&alloc, method).map_err(input_error)?;
    // The ride metrics (a_w and its band, absorbed power, VDV) beside the indexes.
    let ride = crate::ride::RideMetrics::evaluate(&s.vehicle, &alloc, &run).map_err(input_error)?;
    #[derive(Serialize)]
    struct WithRide<'a> {
        #[serde(flatten)]
        report: &'a crate::response::Report,
        ride: crate::ride::RideMetrics,
        comfort_label: String,
    }
    to_js(&WithRide {
        comfort_label: ride.comfort_label(),
        report: &report,
        ride,
    })
}

/// The study driver. The page keeps it in a worker of its own (www/coordinator.js), off the
/// main thread: building the report computes modes and can take long.
#[wasm_bindgen]
pub struct Study {
    driver: StudyDriver,
}

#[wasm_bindgen]
impl Study {
    #[wasm_bindgen(constructor)]
    pub fn new(setup: JsValue) -> Result<Study, JsValue> {
        let s = setup_from(setup)?;
        Ok(Study {
            driver: StudyDriver::new(&s).map_err(input_error)?,
        })
    }

    /// Jobs that can start now, each with at most `max_per_job` allocations, as the page
    /// carries them ([`PageJob`]).
    pub fn next_jobs(&mut self, max_per_job: usize) -> Result<JsValue, JsValue> {
        let jobs = self.driver.next_jobs(max_per_job);
        to_js(
            &jobs
                .iter()
                .map(PageJob::new)
                .collect::<Result<Vec<_>, _>>()?,
        )
    }

    /// Takes a job's output: a particle job's as [`Runner::run`]'s `Float64Array`
    /// ([`crate::study::encode_output`]), any other as the object it returned.
    pub fn complete(&mut self, id: f64, output: JsValue) -> Result<(), JsValue> {
        let output: JobOutput = match output.dyn_into::<js_sys::Float64Array>() {
            Ok(wire) => crate::study::decode_output(&wire.to_vec())
                .map_err(|e| fault(format!("the page sent a malformed job output: {e}")))?,
            Err(object) => from_page(object, "job output")?,
        };
        // The driver refuses only outputs that do not fit the job it issued: a bug, not input.
        self.driver
            .complete(id as u64, output)
            .map_err(|e| fault(format!("the study driver refused a job's output ({e})")))
    }

    pub fn cancel(&mut self) {
        self.driver.cancel();
    }

    pub fn is_finished(&self) -> bool {
        self.driver.is_finished()
    }

    pub fn progress(&self) -> Result<JsValue, JsValue> {
        to_js(&self.driver.progress())
    }

    pub fn report(&self) -> Result<JsValue, JsValue> {
        to_js(&self.driver.report())
    }

    /// The report as JSON text, byte-identical to `trackride study --json`.
    pub fn report_json(&self) -> Result<String, JsValue> {
        serde_json::to_string(&self.driver.report())
            .map_err(|e| fault(format!("the report could not be written as JSON: {e}")))
    }

    /// `{report, json}`: the report as a plain object and as `trackride study --json` text,
    /// built once (building it computes the modes of up to three allocations).
    pub fn snapshot(&self) -> Result<JsValue, JsValue> {
        #[derive(Serialize)]
        struct Snapshot<'a> {
            report: &'a crate::study::StudyReport,
            json: String,
        }
        let report = self.driver.report();
        let json = serde_json::to_string(&report)
            .map_err(|e| fault(format!("the report could not be written as JSON: {e}")))?;
        to_js(&Snapshot {
            report: &report,
            json,
        })
    }
}

/// A study job as the page carries it from the driver's worker to a pool worker: what the
/// main thread reads (budgets, step names) beside the job itself as JSON text. Each job holds
/// its run conditions (and a duty job its duty cycle), and as an object it cost a conversion
/// at each end and a structured clone at each hop; one string clones as one block.
/// `serde_json` writes every `f64` in its shortest round-trip form and (`float_roundtrip`)
/// reads it back correctly rounded, so the worker rates exactly the driver's allocations.
#[derive(Serialize, serde::Deserialize)]
struct PageJob {
    id: u64,
    label: String,
    /// The task's kind: `indexes`, `responses`, `duty_indexes` or `travel_polish`.
    kind: String,
    allocation_count: usize,
    /// Conditions each allocation is rated in (a duty job's; 1 otherwise).
    condition_count: usize,
    json: String,
}

impl PageJob {
    fn new(job: &Job) -> Result<PageJob, JsValue> {
        use crate::study::Task;
        let (kind, allocation_count, condition_count) = match &job.task {
            Task::Indexes { allocations, .. } => ("indexes", allocations.len(), 1),
            Task::Responses { .. } => ("responses", 1, 1),
            Task::DutyIndexes { duty, allocations } => {
                ("duty_indexes", allocations.len(), duty.conditions.len())
            }
            // The polish steps' solves, each cheaper than a rating: a budget on the safe side.
            Task::TravelPolish {
                max_evaluations, ..
            } => ("travel_polish", *max_evaluations, 1),
        };
        Ok(PageJob {
            id: job.id,
            label: job.label.clone(),
            kind: kind.to_string(),
            allocation_count,
            condition_count,
            json: serde_json::to_string(job)
                .map_err(|e| fault(format!("a job could not be written as JSON: {e}")))?,
        })
    }
}

/// A worker's evaluator: runs jobs, keeping the last road's plan between them.
#[wasm_bindgen]
pub struct Runner {
    runner: JobRunner,
    setup: Option<Setup>,
}

#[wasm_bindgen]
impl Runner {
    #[wasm_bindgen(constructor)]
    pub fn new() -> Runner {
        Runner {
            runner: JobRunner::new(),
            setup: None,
        }
    }

    /// Sets the study's setup once, so jobs need not carry it.
    pub fn set_setup(&mut self, setup: JsValue) -> Result<(), JsValue> {
        self.setup = Some(setup_from(setup)?);
        Ok(())
    }

    pub fn run(&mut self, job: JsValue) -> Result<JsValue, JsValue> {
        let setup = self
            .setup
            .as_ref()
            .ok_or_else(|| fault("Runner.run before Runner.set_setup"))?;
        let page: PageJob = from_page(job, "job")?;
        let job: Job = serde_json::from_str(&page.json)
            .map_err(|e| fault(format!("the page sent a malformed job: {e}")))?;
        let output = self.runner.run(setup, &job).map_err(input_error)?;
        // The bulk of a study's messages: one flat array (src/study/wire.rs says why).
        match crate::study::encode_output(&output) {
            Some(wire) => Ok(js_sys::Float64Array::from(&wire[..]).into()),
            None => to_js(&output),
        }
    }
}

impl Default for Runner {
    fn default() -> Self {
        Self::new()
    }
}

/// What a URL fragment carried, applied over `base` (the defaults or the autosaved setup):
/// `{setup, had_setup, had_weights, had_expert_table}`. Throws `{kind: "input", field, message}` for a bad,
/// truncated or tampered link; the caller keeps `base`.
#[wasm_bindgen]
pub fn decode_link(fragment: &str, base: JsValue) -> Result<JsValue, JsValue> {
    let base = setup_from(base)?;
    let f = crate::share::decode_fragment(fragment).map_err(input_error)?;
    #[derive(Serialize)]
    struct Decoded {
        setup: Setup,
        had_setup: bool,
        had_weights: bool,
        had_expert_table: bool,
    }
    let (had_setup, had_weights, had_expert_table) = (
        f.setup.is_some(),
        f.weights.is_some(),
        f.expert_table.is_some(),
    );
    let setup = f.apply_to(&base).map_err(input_error)?;
    to_js(&Decoded {
        setup,
        had_setup,
        had_weights,
        had_expert_table,
    })
}

/// Fragment (without `#`) sharing the whole setup: `s=1.<deflate+base64url>`.
#[wasm_bindgen]
pub fn setup_link(setup: JsValue) -> Result<String, JsValue> {
    Ok(crate::share::encode_setup(&setup_from(setup)?))
}

/// Fragment sharing only the weights: the custom vector as `w=…` when set, else the expert
/// table as `e=…`.
#[wasm_bindgen]
pub fn weights_link(setup: JsValue) -> Result<String, JsValue> {
    let s = setup_from(setup)?;
    Ok(match &s.weights.custom {
        Some(w) => crate::share::encode_weights(w),
        None => crate::share::encode_expert_table(&s.weights.expert_table),
    })
}

/// A project file (JSON text) with the setup and, when given, the report.
#[wasm_bindgen]
pub fn project_file(setup: JsValue, report: JsValue) -> Result<String, JsValue> {
    let s = setup_from(setup)?;
    let report: Option<crate::study::StudyReport> = if report.is_null() || report.is_undefined() {
        None
    } else {
        Some(from_user(report, "report")?)
    };
    Ok(crate::share::encode_project(&s, report.as_ref()))
}

/// Reads a project file: `{setup, report}` (report may be null). Throws `{kind: "input", field, message}`.
#[wasm_bindgen]
pub fn read_project_file(text: &str) -> Result<JsValue, JsValue> {
    let (setup, report) = crate::share::decode_project(text).map_err(input_error)?;
    #[derive(Serialize)]
    struct Project {
        setup: Setup,
        report: Option<crate::study::StudyReport>,
    }
    to_js(&Project { setup, report })
}

/// Table 3 as CSV, or null before the fused runs finish.
#[wasm_bindgen]
pub fn table3_csv(report: JsValue) -> Result<Option<String>, JsValue> {
    let r: crate::study::StudyReport = from_user(report, "report")?;
    Ok(crate::share::table3_csv(&r))
}

#[derive(Serialize)]
struct LongerSearch {
    setup: Setup,
    /// Whether the setup continues the report's optima (`search.starts`).
    continued: bool,
    /// Why a study of this very set-up is not continued (`Continuation::note`), if so.
    #[serde(skip_serializing_if = "Option::is_none")]
    note: Option<String>,
}

/// The page's "Search again, longer": the form's set-up at search length `length`,
/// continuing the report's optima when the report is a study of that set-up
/// (`StudyReport::continued_setup`). `{setup, continued, note?}`: the note says why a study of
/// this set-up is not continued (a swarm too small for its optima).
#[wasm_bindgen]
pub fn search_longer_setup(
    setup: JsValue,
    report: JsValue,
    length: usize,
) -> Result<JsValue, JsValue> {
    let s = setup_from(setup)?;
    let r: crate::study::StudyReport = from_user(report, "report")?;
    let (setup, continuation) = r.continued_setup(&s, length);
    setup.validate().map_err(input_error)?;
    to_js(&LongerSearch {
        setup,
        continued: continuation.continues(),
        note: continuation.note(),
    })
}

/// The speed sweep as CSV, or null without a sweep.
#[wasm_bindgen]
pub fn sweep_csv(report: JsValue) -> Result<Option<String>, JsValue> {
    let r: crate::study::StudyReport = from_user(report, "report")?;
    Ok(crate::share::sweep_csv(&r))
}

/// Benchmark entry for scripts/bench-web: steady evaluations per second on the default
/// setup of the fast evaluator, of a generation rated at once and of the reference
/// per-harmonic sum, their windows taken in turn over at least `min_ms` of wall time in all
/// (run it in a worker).
#[wasm_bindgen]
pub fn bench_steady(min_ms: f64) -> Result<JsValue, JsValue> {
    let setup = Setup::default();
    let ev = Evaluator::new(&setup.vehicle, &setup.conditions, &setup.constraints)
        .map_err(input_error)?;
    let a = setup.design.baseline(&setup.vehicle);
    let generation = crate::response::steady::bench_generation(&setup);
    // The best of `WINDOWS` windows each, taken in turn, as `trackride bench` measures
    // natively (src/timing.rs says why); wall time, the only clock a worker has.
    let mut fast_call = || {
        let _ = ev.evaluate_objective(&a);
    };
    let mut batch_call = || {
        let _ = ev.evaluate_objective_batch(&generation);
    };
    let mut reference_call = || {
        let _ = ev.plan().evaluate_reference(&setup.vehicle, &a, None);
    };
    let calls: &mut [(usize, &mut dyn FnMut())] = &mut [
        (1, &mut fast_call),
        (generation.len(), &mut batch_call),
        (1, &mut reference_call),
    ];
    let window_s = min_ms / 1000.0 / (crate::timing::WINDOWS * calls.len()) as f64;
    let r = crate::timing::best_rates(
        crate::timing::WINDOWS,
        window_s,
        calls,
        &|| js_sys::Date::now() / 1000.0,
        &|| None,
    );
    let (fast, batch, reference) = (r[0], r[1], r[2]);
    to_js(&serde_json::json!({
        "evaluate_per_s": fast,
        "batch_per_s": batch,
        "reference_per_s": reference,
    }))
}

/// Ride-metric computations for the page's ride panel, run in a compute worker:
/// `op` is "limits" (the ride-limited speed of each named allocation on all four GJB roads;
/// `args` = `{allocations: [{name, ks_n_per_m, cs_ns_per_m}], limit_w}`) or "shock" (the
/// obstacle response of one allocation; `args` = `{allocation|null, shock: ShockSetup}`).
#[wasm_bindgen]
pub fn ride_task(op: &str, setup: JsValue, args: JsValue) -> Result<JsValue, JsValue> {
    use crate::ride::ride_limit::{ride_limited_speed, RideLimit};
    use crate::road::{GjbRoad, Spectrum};
    #[derive(serde::Deserialize)]
    struct Named {
        name: String,
        #[serde(flatten)]
        allocation: Allocation,
    }
    #[derive(serde::Deserialize)]
    struct Limits {
        allocations: Vec<Named>,
        limit_w: f64,
    }
    #[derive(serde::Deserialize)]
    struct Shock {
        allocation: Option<Allocation>,
        shock: crate::ride::shock::ShockSetup,
    }
    #[derive(Serialize)]
    struct Row {
        name: String,
        road: GjbRoad,
        result: crate::ride::ride_limit::RideLimitResult,
        text: String,
    }
    let s = setup_from(setup)?;
    let run = s.run_conditions().map_err(input_error)?;
    match op {
        "limits" => {
            let a: Limits = from_user(args, "args")?;
            let mut rows = Vec::new();
            for n in &a.allocations {
                for road in GjbRoad::ALL {
                    let mut c = run.clone();
                    c.road.spectrum = Spectrum::Gjb { road };
                    let r = ride_limited_speed(
                        &s.vehicle,
                        &n.allocation,
                        &c,
                        RideLimit::AbsorbedPowerW(a.limit_w),
                    )
                    .map_err(input_error)?;
                    rows.push(Row {
                        name: n.name.clone(),
                        road,
                        text: r.describe(),
                        result: r,
                    });
                }
            }
            to_js(&rows)
        }
        "shock" => {
            let a: Shock = from_user(args, "args")?;
            let alloc = a
                .allocation
                .unwrap_or_else(|| s.design.baseline(&s.vehicle));
            to_js(
                &crate::ride::shock::obstacle_response(&s.vehicle, &alloc, &a.shock)
                    .map_err(input_error)?,
            )
        }
        other => Err(input(
            "op",
            &format!("expected limits or shock, got '{other}'"),
        )),
    }
}

/// The trade-off front's driver (src/front.rs): the page keeps it in a driver worker, as it
/// keeps the study's, and the pool's workers rate its batches with [`FrontRater`]. The front
/// is of `setup.front` (the defaults, PI1 against PI5 with 30 points, when absent), with no
/// anchor hints, so a link that carries the set-up gives the same front in any browser.
#[wasm_bindgen]
pub struct Front {
    driver: crate::front::FrontDriver,
    design: crate::objective::Design,
    vehicle: crate::vehicle::Vehicle,
}

#[wasm_bindgen]
impl Front {
    /// Validates the set-up and rates the baseline (the hypervolume's reference) once.
    #[wasm_bindgen(constructor)]
    pub fn new(setup: JsValue) -> Result<Front, JsValue> {
        let s = setup_from(setup)?;
        let settings = s.front.clone().unwrap_or_default();
        let rater = crate::front::ModelRater::for_setup(&s).map_err(input_error)?;
        let driver = crate::front::FrontDriver::for_setup(&s, &settings, &rater, [&[], &[]])
            .map_err(input_error)?;
        Ok(Front {
            driver,
            design: s.design,
            vehicle: s.vehicle,
        })
    }

    /// Batches that can start now (`[{id, run, positions}]`), at most `max_per_batch` each.
    pub fn next_batches(&mut self, max_per_batch: usize) -> Result<JsValue, JsValue> {
        to_js(&self.driver.next_batches(max_per_batch))
    }

    /// A batch's ratings (`[{pi, violation}]`, in the batch's order).
    pub fn complete(&mut self, id: f64, ratings: JsValue) -> Result<(), JsValue> {
        let ratings: Vec<crate::front::Rating> = from_page(ratings, "batch of ratings")?;
        self.driver.complete(id as u64, &ratings).map_err(|e| {
            fault(format!(
                "the front's driver refused a batch's ratings ({e})"
            ))
        })
    }

    pub fn cancel(&mut self) {
        self.driver.cancel();
    }

    pub fn is_finished(&self) -> bool {
        self.driver.is_finished()
    }

    pub fn progress(&self) -> Result<JsValue, JsValue> {
        to_js(&self.driver.progress())
    }

    /// `{report, csv}`: the front so far (as `trackride front --json` writes it) and its CSV
    /// (as `trackride front --csv` writes it).
    pub fn snapshot(&self) -> Result<JsValue, JsValue> {
        #[derive(Serialize)]
        struct Snapshot {
            report: crate::front::FrontReport,
            csv: String,
        }
        let report = self
            .driver
            .report(|x| self.design.allocation(&self.vehicle, x));
        let csv = crate::share::front_csv(&report);
        to_js(&Snapshot { report, csv })
    }
}

/// A worker's rater for the front's batches: the set-up's conditions (or duty cycle), built
/// once per front.
#[wasm_bindgen]
pub struct FrontRater {
    rater: crate::front::ModelRater,
}

#[wasm_bindgen]
impl FrontRater {
    #[wasm_bindgen(constructor)]
    pub fn new(setup: JsValue) -> Result<FrontRater, JsValue> {
        let s = setup_from(setup)?;
        Ok(FrontRater {
            rater: crate::front::ModelRater::for_setup(&s).map_err(input_error)?,
        })
    }

    /// The ratings of a batch's positions, in order.
    pub fn rate(&self, positions: JsValue) -> Result<JsValue, JsValue> {
        use crate::front::Rater;
        let positions: Vec<Vec<f64>> = from_page(positions, "batch of positions")?;
        to_js(&self.rater.rate_batch(&positions))
    }
}
