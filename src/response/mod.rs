//! The vehicle's response to a road: two evaluators that must agree (SPEC §4).
//!
//! - [`steady`]: exact steady-state RMS from the frequency response at each road harmonic,
//!   maxima from the FFT-synthesised signal. Fast; the optimiser uses it.
//! - [`time`]: exact discretisation of the state-space model from rest, with the road faded in.
//!   The reference, and the source of the response histories.
//!
//! Both measure over the same window (SPEC §3.3): it starts once the transient of the fade-in
//! has died away and lasts a whole number of road periods, so cross terms between harmonics
//! cancel and the two evaluators can agree to fractions of a per cent.

pub mod steady;
pub mod time;

use crate::error::{check_positive, check_range, InputError};
use crate::road::RoadSetup;
use crate::vehicle::Vehicle;
use serde::{Deserialize, Serialize};

/// Most time steps a time-domain run may take (about 33 minutes of driving at 1 ms): refuses
/// a setup that would freeze a page or exhaust memory, e.g. a 10-minute window at 0.1 ms.
/// Only the time-domain run is bound by it: the steady evaluator does not step in time.
pub const MAX_TIME_STEPS: usize = 2_000_000;

/// Most complex samples the per-wheel signal buffers of one evaluation may hold (256 MB):
/// the steady evaluator's maxima grid (one period per wheel plus the window's carrier) and
/// the time-domain run's road synthesis (one period per wheel). A narrow band makes the road
/// period, and so these buffers, long; this refuses such a setup before allocating them.
pub const MAX_SIGNAL_SAMPLES: usize = 16_000_000;

/// Smallest static load PI5 divides by, as a fraction of the mean wheel load.
pub const LIFT_OFF_LOAD_FLOOR: f64 = 0.01;

/// Fewest time-domain steps per cycle of the highest road harmonic. The first-order hold
/// costs a harmonic about `(ωh)²/12` of its amplitude: 0.8 % at 20 steps a cycle.
pub const STEPS_PER_SHORTEST_CYCLE: f64 = 20.0;

/// Time constants of the least-damped mode that the settling covers (SPEC §3.3).
pub const SETTLE_TIME_CONSTANTS: f64 = 5.0;
/// Longest settling time (s), set or sized: past it the design box's least-damped corner
/// is refused, its start-up transient would outlast any practical run. (Very stiff springs
/// bypass the dampers: at ks = 1e7 N/m and cs = 4080 N s/m the body needs about 6 minutes.)
pub const MAX_SETTLE_S: f64 = 600.0;

/// Settling time of a set-up (s), SPEC §3.3: at least `min_settle_s`, and at least
/// [`SETTLE_TIME_CONSTANTS`] time constants `1/(ζ ω_n)` of the least-damped mode at the
/// low-damping corner of the design box (every wheel at the lowest damping, at either end
/// of the stiffness range). Sized once per set-up, so the window does not move with the
/// allocation. `None` when the corner cannot be assembled (validation reports why).
pub fn sized_settle_s(
    vehicle: &Vehicle,
    ks_bounds_n_per_m: [f64; 2],
    cs_low_ns_per_m: f64,
    min_settle_s: f64,
) -> Option<f64> {
    let mut slowest = f64::INFINITY;
    for ks in ks_bounds_n_per_m {
        let corner = Allocation::uniform(vehicle.wheel_count(), ks, cs_low_ns_per_m);
        let model = Model::new(vehicle, &corner).ok()?;
        slowest = slowest.min(model.slowest_decay_per_s()?);
    }
    Some(min_settle_s.max(SETTLE_TIME_CONSTANTS / slowest))
}

/// Where and how fast the vehicle drives, and how the time window is laid out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Conditions {
    pub road: RoadSetup,
    pub speed_kmh: f64,
    /// Seed of the road phases. Kept within 2^32 so a JS number carries it exactly.
    pub seed: u64,
    /// Time-domain step upper bound (s); the actual step divides a road period exactly.
    pub time_step_s: f64,
    /// Shortest measuring window (s); the window is the next whole number of road periods.
    pub min_window_s: f64,
    /// Length of the raised-cosine fade-in of the profile (m).
    pub fade_m: f64,
    /// Settling time after the last wheel has left the fade-in (s).
    pub settle_s: f64,
}

impl Default for Conditions {
    fn default() -> Self {
        Conditions {
            road: RoadSetup::default(),
            speed_kmh: 50.0,
            seed: 1,
            time_step_s: 1e-3,
            min_window_s: 20.0,
            fade_m: 10.0,
            settle_s: 3.0,
        }
    }
}

pub const MAX_SEED: u64 = u32::MAX as u64;

/// Vehicle speeds a condition accepts (km/h).
pub const SPEED_KMH: (f64, f64) = (1.0, 150.0);

impl Conditions {
    /// Validation for a time-domain run (`simulate`): the ranges, then the time-step and
    /// road-synthesis bounds of [`time::simulate`]. A study runs both evaluators on its main
    /// conditions, so [`crate::setup::Setup::validate`] applies this and [`Self::validate_steady`].
    pub fn validate(&self, vehicle: &Vehicle) -> Result<(), InputError> {
        self.validate_ranges()?;
        let w = Window::new(self, vehicle);
        let steps = w.time_steps();
        if steps > MAX_TIME_STEPS {
            return Err(InputError::new(
                "time_step_s",
                format!(
                    "this setup needs {steps} time steps (window, settling and fade-in at this speed and step); the limit is {MAX_TIME_STEPS}: lengthen time_step_s or shorten min_window_s"
                ),
            ));
        }
        let samples = w
            .time_samples_per_period
            .saturating_mul(vehicle.wheel_count() + 1);
        if samples > MAX_SIGNAL_SAMPLES {
            return Err(InputError::new(
                "time_step_s",
                format!(
                    "the time-domain road synthesis needs {samples} samples (a road period of {:.0} s at this step, for every wheel); the limit is {MAX_SIGNAL_SAMPLES}: lengthen time_step_s, use fewer road.harmonics or a wider band",
                    w.period_s
                ),
            ));
        }
        Ok(())
    }

    /// Validation for the steady evaluator (`evaluate`, what the optimiser calls): the ranges
    /// and the size of its maxima grid. The time step plays no part in it, so the time-step
    /// limit does not apply (a 0.1 ms step at 1 km/h is refused by `simulate` only).
    pub fn validate_steady(&self, vehicle: &Vehicle) -> Result<(), InputError> {
        self.validate_ranges()?;
        let w = Window::new(self, vehicle);
        let per_period = steady::samples_per_period(&self.road);
        let samples = per_period.saturating_mul(w.periods.saturating_add(vehicle.wheel_count()));
        if samples > MAX_SIGNAL_SAMPLES {
            return Err(InputError::new(
                "road.harmonics",
                format!(
                    "the steady-state maxima need {samples} samples ({per_period} per road period, for the window and every wheel); the limit is {MAX_SIGNAL_SAMPLES}: use fewer road.harmonics, a wider band or a shorter min_window_s"
                ),
            ));
        }
        Ok(())
    }

    pub(crate) fn validate_ranges(&self) -> Result<(), InputError> {
        self.road.validate()?;
        check_range(
            "speed_kmh",
            self.speed_kmh,
            SPEED_KMH.0,
            SPEED_KMH.1,
            "km/h",
        )?;
        if self.seed > MAX_SEED {
            return Err(InputError::new(
                "seed",
                format!(
                    "must be a whole number from 0 to {MAX_SEED}, got {}",
                    self.seed
                ),
            ));
        }
        check_range("time_step_s", self.time_step_s, 1e-5, 0.01, "s")?;
        check_range("min_window_s", self.min_window_s, 1.0, 600.0, "s")?;
        check_range("fade_m", self.fade_m, 0.0, 100.0, "m")?;
        check_range("settle_s", self.settle_s, 0.0, MAX_SETTLE_S, "s")?;
        Ok(())
    }

    pub fn speed_m_per_s(&self) -> f64 {
        self.speed_kmh / 3.6
    }
}

/// The measuring window and the sampling grids (SPEC §3.3).
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub speed_m_per_s: f64,
    /// Road period `P = 1/(v Δn)` (s): every harmonic completes a whole number of cycles in it.
    pub period_s: f64,
    /// Earliest window start `t0` (s).
    pub t0_s: f64,
    /// Whole periods in the window.
    pub periods: usize,
    /// Time-domain samples per period: `P/dt` rounded up to a 2-3-5-smooth FFT size.
    pub time_samples_per_period: usize,
}

impl Window {
    pub fn new(c: &Conditions, vehicle: &Vehicle) -> Window {
        let v = c.speed_m_per_s();
        let period_s = 1.0 / (v * c.road.dn_cycles_per_m());
        let tau_last = vehicle
            .delay_distances_m()
            .iter()
            .fold(0.0f64, |a, &d| a.max(d))
            / v;
        let t0_s = tau_last + c.fade_m / v + c.settle_s;
        let periods = ((c.min_window_s / period_s) - 1e-9).ceil().max(1.0) as usize;
        // At least STEPS_PER_SHORTEST_CYCLE steps per cycle of the highest road harmonic
        // (`P f_max = n_hi/Δn` cycles per period), so the road's first-order hold stays within
        // 1 % and every harmonic has its own FFT bin: a coarse step is refined, never
        // allowed to drop or alias harmonics.
        let cycles = (c.road.n_hi_cycles_per_m / c.road.dn_cycles_per_m()).min(1e9);
        let per = (period_s / c.time_step_s)
            .ceil()
            .max((cycles * STEPS_PER_SHORTEST_CYCLE).ceil())
            .min(1e9) as usize;
        Window {
            speed_m_per_s: v,
            period_s,
            t0_s,
            periods,
            time_samples_per_period: crate::fft::smooth_at_least(per.max(1)),
        }
    }

    pub fn duration_s(&self) -> f64 {
        self.period_s * self.periods as f64
    }

    /// Time step of the time-domain run (s).
    pub fn time_step_s(&self) -> f64 {
        self.period_s / self.time_samples_per_period as f64
    }

    /// Whether the step is finer than the set one by more than the rounding to a divisor of
    /// the road period: the band needed it (see [`STEPS_PER_SHORTEST_CYCLE`]).
    pub fn time_step_refined(&self, c: &Conditions) -> bool {
        let at_setting = crate::fft::smooth_at_least(
            ((self.period_s / c.time_step_s).ceil().min(1e9) as usize).max(1),
        );
        self.time_samples_per_period > at_setting
    }

    /// First sample of the window on a grid of spacing `P/m`.
    pub fn first_sample(&self, samples_per_period: usize) -> usize {
        let h = self.period_s / samples_per_period as f64;
        (self.t0_s / h - 1e-9).ceil().max(0.0) as usize
    }

    /// Steps of a time-domain run: from rest to the end of the window.
    pub fn time_steps(&self) -> usize {
        self.first_sample(self.time_samples_per_period)
            + self.periods * self.time_samples_per_period
    }
}

/// What both evaluators measure over the window. Everything an index needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// RMS vertical acceleration of the body above wheel 1 (m/s²).
    pub acc1_rms_m_per_s2: f64,
    /// ISO 2631-1 Wk-weighted RMS of the same acceleration, a_w (m/s²).
    #[serde(default)]
    pub aw1_m_per_s2: f64,
    /// Pradko–Lee absorbed power of the same acceleration (W).
    #[serde(default)]
    pub absorbed_power1_w: f64,
    /// Maximum |xt_i − z_i| per wheel over the window (m).
    pub disp_max_m: Vec<f64>,
    /// RMS relative velocity ẋt_1 − ż_1 (m/s).
    pub relvel1_rms_m_per_s: f64,
    /// RMS pitch angular acceleration (rad/s²).
    pub pitch_acc_rms_rad_per_s2: f64,
    /// RMS dynamic tyre load of wheel 1 (N).
    pub fd1_rms_n: f64,
    /// RMS vertical acceleration of the body centre (m/s²), the paper's Table 1 quantity.
    pub cg_acc_rms_m_per_s2: f64,
    /// Samples per wheel where |d_i| exceeded the travel limit, counted as separate excursions.
    pub limit_hits: Vec<usize>,
}

/// Counts excursions of |y| above a travel limit: entries into the region, not samples.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Excursions {
    limit: f64,
    above: bool,
    pub hits: usize,
}

impl Excursions {
    pub fn new(limit: Option<f64>) -> Self {
        Excursions {
            limit: limit.unwrap_or(f64::INFINITY),
            above: false,
            hits: 0,
        }
    }

    pub fn push(&mut self, y: f64) {
        let now = y.abs() > self.limit;
        if now && !self.above {
            self.hits += 1;
        }
        self.above = now;
    }
}

pub(crate) fn validate_travel_limit(limit: Option<f64>) -> Result<(), InputError> {
    match limit {
        Some(l) => check_positive("constraints.travel_limit_m", l, 2.0, "m"),
        None => Ok(()),
    }
}

use crate::indexes::{Constraints, Indexes};
use crate::model::{Mode, Model};
use crate::vehicle::Allocation;

/// [`Evaluator::linearise`]'s answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Linearisation {
    pub indexes: Indexes,
    pub peaks: Vec<steady::Peak>,
    /// Per perturbed allocation, the travel at each peak's wheel and time (m, signed).
    pub travel_m: Vec<Vec<f64>>,
    /// The perturbed allocations' indexes, when asked for; left out otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub perturbed_indexes: Vec<Indexes>,
}

/// A vehicle on a road at a speed, ready to rate allocations. Validation happens once, here;
/// each call then only checks the allocation.
#[derive(Debug, Clone)]
pub struct Evaluator {
    pub vehicle: Vehicle,
    pub conditions: Conditions,
    pub constraints: Constraints,
    /// Whether [`Indexes::ride`] is filled (always when the constraints limit a ride metric).
    pub ride_indexes: bool,
    plan: steady::SteadyPlan,
}

/// Everything the `simulate` command and the page's quick check show for one allocation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub indexes: Indexes,
    /// Static tyre load per wheel (N).
    pub static_load: Vec<f64>,
    pub modes: Vec<Mode>,
    pub method: Method,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Steady,
    Time,
}

impl Evaluator {
    pub fn new(
        vehicle: &Vehicle,
        conditions: &Conditions,
        constraints: &Constraints,
    ) -> Result<Evaluator, InputError> {
        vehicle.validate()?;
        conditions.validate_steady(vehicle)?;
        constraints.validate()?;
        Ok(Evaluator {
            vehicle: vehicle.clone(),
            conditions: conditions.clone(),
            constraints: constraints.clone(),
            ride_indexes: !constraints.ride_limits.is_empty(),
            plan: steady::SteadyPlan::new(conditions, vehicle)?,
        })
    }

    /// The same evaluator, reporting a_w and absorbed power in every [`Indexes`] when `on`
    /// (a study with extra indexes needs them; they cost nothing extra to compute).
    pub fn with_ride_indexes(mut self, on: bool) -> Evaluator {
        self.ride_indexes = on || !self.constraints.ride_limits.is_empty();
        self
    }

    pub fn window(&self) -> &Window {
        &self.plan.window
    }

    pub fn plan(&self) -> &steady::SteadyPlan {
        &self.plan
    }

    /// The model and its static wheel loads.
    fn model(&self, alloc: &Allocation) -> Result<(Model, Vec<f64>), InputError> {
        let model = Model::new(&self.vehicle, alloc)?;
        let loads = model.static_loads_n();
        // `is_nan` too: a singular stiffness matrix must not pass as a load.
        if loads.iter().any(|w| !w.is_finite()) {
            return Err(InputError::new(
                "allocation",
                "the static wheel loads of this allocation could not be computed",
            ));
        }
        Ok((model, loads))
    }

    /// The indexes of a summary, with lift-off handled. The model is linear about a state
    /// where every wheel presses on the road. An allocation under which the body would lift
    /// a wheel (a static load ≤ 0, e.g. very stiff springs at one end) is infeasible: each
    /// such wheel adds the tyre deflection that its missing load stands for,
    /// `−W_i/kt_i` (m, proportional to the missing load), to the violation. PI5 then divides
    /// by a load of at least 1 % of the mean, which keeps it finite (and large). A search
    /// goes on, ranking the candidate by its violation.
    fn indexes(&self, s: &Summary, loads: &[f64]) -> Indexes {
        let mean = loads.iter().sum::<f64>() / loads.len() as f64;
        let w1 = loads[0].max(LIFT_OFF_LOAD_FLOOR * mean);
        let mut ix = Indexes::from_summary(s, &self.vehicle, w1, &self.constraints);
        if self.ride_indexes {
            ix.ride = Some(crate::indexes::RideIndexes {
                aw_m_per_s2: s.aw1_m_per_s2,
                absorbed_power_w: s.absorbed_power1_w,
            });
        }
        for (w, wheel) in loads.iter().zip(&self.vehicle.wheels) {
            if *w < 0.0 {
                ix.violation -= w / wheel.tyre_stiffness_n_per_m;
            }
        }
        ix
    }

    /// The static loads for the steady evaluator, with [`Self::model`]'s checks; the steady
    /// plan's 3×3 Schur solve stands in for the full factorisation. They depend on the
    /// allocation only, so a duty cycle computes them once for all its conditions.
    pub fn steady_loads(&self, alloc: &Allocation) -> Result<Vec<f64>, InputError> {
        alloc.validate(&self.vehicle)?;
        let loads = self.plan.static_loads_n(&self.vehicle, alloc);
        if loads.iter().any(|&w| w <= 0.0 || w.is_nan()) {
            // The full model decides: a lift-off is rated (see `indexes`), a singular
            // stiffness refused.
            return self.model(alloc).map(|(_, loads)| loads);
        }
        Ok(loads)
    }

    /// Steady-state indexes: what the optimiser minimises.
    pub fn evaluate(&self, alloc: &Allocation) -> Result<Indexes, InputError> {
        let loads = self.steady_loads(alloc)?;
        Ok(self.evaluate_with_loads(alloc, &loads))
    }

    /// Steady-state indexes given the allocation's [`Self::steady_loads`] (computed once for
    /// several conditions of the same vehicle): bit for bit what [`Self::evaluate`] gives.
    pub fn evaluate_with_loads(&self, alloc: &Allocation, loads: &[f64]) -> Indexes {
        let s = self.plan.evaluate(alloc, self.constraints.travel_limit_m);
        self.indexes(&s, loads)
    }

    /// Rates a whole generation: the steady indexes of every allocation, in order, bit for
    /// bit what [`Evaluator::evaluate`] gives each one (same operations, one scratch space
    /// for the batch). This is the call a job runner makes for a job's particles.
    pub fn evaluate_batch(&self, allocs: &[Allocation]) -> Vec<Result<Indexes, InputError>> {
        let mut ws = steady::Workspace::default();
        allocs
            .iter()
            .map(|alloc| {
                let loads = self.steady_loads(alloc)?;
                let (s, _) = self
                    .plan
                    .evaluate_in(&mut ws, alloc, self.constraints.travel_limit_m);
                Ok(self.indexes(&s, &loads))
            })
            .collect()
    }

    /// [`Evaluator::evaluate`] as a search needs it: see [`Evaluator::evaluate_objective_batch`].
    pub fn evaluate_objective(&self, alloc: &Allocation) -> Result<Indexes, InputError> {
        let loads = self.steady_loads(alloc)?;
        let s = self.plan.evaluate_objective(
            alloc,
            self.constraints.front_wheel_rule,
            self.constraints.travel_limit_m,
        );
        Ok(self.indexes(&s, &loads))
    }

    /// What a search rates a generation with: [`Evaluator::evaluate_batch`]'s indexes PI1..PI5,
    /// ride metrics and violation, bit for bit, without the exact maximum of a wheel that
    /// cannot change the violation (see [`steady::SteadyPlan::evaluate_objective_in`]):
    /// `max_disp` then holds a proven upper bound on that wheel's travel, not the travel. A
    /// report rates its allocations again with [`Evaluator::evaluate`].
    pub fn evaluate_objective_batch(
        &self,
        allocs: &[Allocation],
    ) -> Vec<Result<Indexes, InputError>> {
        let mut ws = steady::Workspace::default();
        allocs
            .iter()
            .map(|alloc| {
                let loads = self.steady_loads(alloc)?;
                let s = self.plan.evaluate_objective_in(
                    &mut ws,
                    alloc,
                    self.constraints.front_wheel_rule,
                    self.constraints.travel_limit_m,
                );
                Ok(self.indexes(&s, &loads))
            })
            .collect()
    }

    /// What the travel polish linearises PI2 and the front-wheel rule with: `alloc`'s indexes
    /// as a search rates them ([`Evaluator::evaluate_objective_batch`], bit for bit), the
    /// tallest travel peaks of every wheel ([`steady::SteadyPlan::travel_peaks`]), and for
    /// each of the `perturbed` allocations the travel at those peaks' wheels and times, and
    /// with `rate_perturbed` their indexes as a search rates them.
    pub fn linearise(
        &self,
        alloc: &Allocation,
        perturbed: &[Allocation],
        rate_perturbed: bool,
    ) -> Result<Linearisation, InputError> {
        let indexes = self
            .evaluate_objective_batch(std::slice::from_ref(alloc))
            .pop()
            .ok_or_else(|| InputError::new("allocation", "no allocation to rate"))??;
        let peaks = self.plan.travel_peaks(&self.vehicle, alloc);
        let travel_m = perturbed
            .iter()
            .map(|a| {
                self.steady_loads(a)?;
                Ok(self.plan.travel_at(&self.vehicle, a, &peaks))
            })
            .collect::<Result<_, InputError>>()?;
        let perturbed_indexes = if rate_perturbed {
            self.evaluate_objective_batch(perturbed)
                .into_iter()
                .collect::<Result<_, _>>()?
        } else {
            Vec::new()
        };
        Ok(Linearisation {
            indexes,
            peaks,
            travel_m,
            perturbed_indexes,
        })
    }

    /// Time-domain run with histories decimated by `keep_every` (0 keeps none).
    pub fn simulate(
        &self,
        alloc: &Allocation,
        keep_every: usize,
    ) -> Result<(Indexes, time::TimeResult), InputError> {
        let (_, loads) = self.model(alloc)?;
        let r = time::simulate(
            &self.vehicle,
            alloc,
            &self.conditions,
            self.constraints.travel_limit_m,
            keep_every,
        )?;
        Ok((self.indexes(&r.summary, &loads), r))
    }

    pub fn report(&self, alloc: &Allocation, method: Method) -> Result<Report, InputError> {
        let (model, static_load) = self.model(alloc)?;
        let indexes = match method {
            Method::Steady => self.evaluate(alloc)?,
            Method::Time => self.simulate(alloc, 0)?.0,
        };
        Ok(Report {
            indexes,
            static_load,
            modes: model.modes(),
            method,
        })
    }
}
