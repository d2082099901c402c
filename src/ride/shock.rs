//! Obstacle shock: a half-round obstacle crossed by every wheel in turn, the driver's peak
//! vertical acceleration after the legacy 30 Hz 4-pole low-pass, and the speed at which that
//! peak reaches a limit (2.5 g by default).
//!
//! **Input.** The obstacle is a half-round of radius r = height, across one track or both;
//! every wheel meets it at its own delay (`lz_1 − lz_i` behind wheel 1). The linear model has
//! point contact, so the input is the path of the centre of a rigid road wheel of radius R
//! rolling over the half-round: `sqrt((R + r)² − x²) − R` within `|x| ≤ sqrt(r² + 2Rr)` of
//! the obstacle's centre, zero outside. Its slope is finite where the wheel first touches
//! (a point follower, R = 0, would meet an infinite slope at the obstacle's foot and hit the
//! tyre with an impulse at any speed). No track bridging is modelled, so this is the severe
//! end of the legacy estimate.
//!
//! **Method.** The model is linear and the input is a finite transient, so the response over
//! a record long enough for the motion to die away is the Fourier series of the transient's
//! periodic extension: each line `ω_n = 2πn/T` of the input goes through the model's
//! frequency response (the steady evaluator's per-harmonic kernel), and one FFT gives the
//! time history. The input's lines are those of the piecewise-linear interpolant of the
//! wheel path sampled on the output grid (the DFT times the hold kernel `sinc²(ω dt/2)`),
//! the same input a first-order-hold time-stepping run sees; every other wheel's lines are
//! wheel 1's delayed by its distance. The record lasts until every wheel has crossed, then at least
//! eight time constants of the least-damped mode (and 3 s), so the tail that wraps round is
//! below 0.04 % of its start. The 30 Hz low-pass is applied as its analog 4-pole Butterworth
//! response on the same lines.
//!
//! **Validity.** The model is linear about static equilibrium: where the dynamic tyre force
//! exceeds the static load, the tyre load goes below zero and the real wheel would leave the
//! ground. The result says so per wheel; the linear answer stops being valid there.

use super::filter::Cascade;
use super::{check_model, ride_limit};
use crate::error::{check_range, InputError};
use crate::fft::Synthesis;
use crate::model::G_M_PER_S2;
use crate::response::steady::response_at;
use crate::vehicle::{Allocation, Vehicle};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Metres per inch.
pub const M_PER_IN: f64 = 0.0254;
/// The standard obstacle set of the legacy ride tools (in).
pub const STANDARD_HEIGHTS_IN: [f64; 5] = [4.0, 6.0, 8.0, 10.0, 12.0];
/// Legacy low-pass on the driver acceleration: 4-pole Butterworth at 30 Hz.
pub const LOWPASS_HZ: f64 = 30.0;
/// Largest driver peak a shock-limited speed search accepts (g; the limit must be above 0).
pub const MAX_LIMIT_G: f64 = 100.0;
/// Obstacle heights a shock set-up accepts (in).
pub const HEIGHT_IN: (f64, f64) = (0.5, 24.0);
/// Speeds over the obstacle a shock set-up accepts (km/h).
pub const SPEED_KMH: (f64, f64) = (0.1, 150.0);
/// Road wheel radii a shock set-up accepts (m; 0 = a point follower).
pub const WHEEL_RADIUS_M: (f64, f64) = (0.0, 1.0);
pub const LOWPASS_POLES: usize = 4;
/// Most samples in one record (about 130 s at the default step; a slower crossing gets a
/// coarser step instead). Bounds time and memory: the tyre-force lines of every wheel are
/// held at once, half a record each.
pub const MAX_RECORD_SAMPLES: usize = 1 << 18;
/// Longest settling time allowed after the last wheel has crossed (s).
const MAX_SETTLE_S: f64 = 120.0;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShockSetup {
    /// Obstacle height = radius of the half-round (in).
    pub height_in: f64,
    pub speed_kmh: f64,
    /// Obstacle under the left track only (wheels with ly > 0); both tracks otherwise.
    pub one_track: bool,
    /// Output sample step (s).
    pub sample_step_s: f64,
    /// Distance from wheel 1 to the point where it first touches the obstacle, at t = 0 (m).
    pub lead_m: f64,
    /// Radius of the road wheel rolling over the obstacle (m); 0 is a point follower.
    pub wheel_radius_m: f64,
}

impl Default for ShockSetup {
    fn default() -> Self {
        ShockSetup {
            height_in: 8.0,
            speed_kmh: 20.0,
            one_track: false,
            sample_step_s: 5e-4,
            lead_m: 1.0,
            wheel_radius_m: DEFAULT_WHEEL_RADIUS_M,
        }
    }
}

impl ShockSetup {
    pub fn validate(&self) -> Result<(), InputError> {
        check_range("height_in", self.height_in, HEIGHT_IN.0, HEIGHT_IN.1, "in")?;
        // Down to a crawl: the quasi-static limit is a legitimate (and checkable) case.
        check_range(
            "speed_kmh",
            self.speed_kmh,
            SPEED_KMH.0,
            SPEED_KMH.1,
            "km/h",
        )?;
        check_range("sample_step_s", self.sample_step_s, 1e-4, 2e-3, "s")?;
        check_range("lead_m", self.lead_m, 0.1, 20.0, "m")?;
        check_range(
            "wheel_radius_m",
            self.wheel_radius_m,
            WHEEL_RADIUS_M.0,
            WHEEL_RADIUS_M.1,
            "m",
        )?;
        Ok(())
    }

    /// Radius (= height) of the half-round (m).
    pub fn radius_m(&self) -> f64 {
        self.height_in * M_PER_IN
    }

    /// Distance over which the wheel touches the obstacle (m): `2 sqrt(r² + 2Rr)`.
    pub fn contact_length_m(&self) -> f64 {
        let (r, big_r) = (self.radius_m(), self.wheel_radius_m);
        2.0 * f64::sqrt(r * r + 2.0 * big_r * r)
    }

    /// Rise of the wheel centre (m) when the wheel has travelled `x_m` past its first touch.
    pub fn wheel_path_m(&self, x_m: f64) -> f64 {
        let (r, big_r) = (self.radius_m(), self.wheel_radius_m);
        let half = 0.5 * self.contact_length_m();
        let d = x_m - half;
        if d.abs() >= half {
            return 0.0;
        }
        let rho = big_r + r;
        (f64::sqrt(rho * rho - d * d) - big_r).max(0.0)
    }
}

/// Road-wheel radius the obstacle run assumes by default (m): a 660 mm road wheel, typical
/// of a vehicle of this class. The paper gives none; this is a trackride choice.
pub const DEFAULT_WHEEL_RADIUS_M: f64 = 0.33;

/// Decimated histories of one crossing, for plotting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ShockHistory {
    pub t_s: Vec<f64>,
    /// Obstacle height under wheel 1 (m).
    pub road1_m: Vec<f64>,
    /// Driver vertical acceleration, unfiltered (g).
    pub acc_g: Vec<f64>,
    /// Driver vertical acceleration after the 30 Hz low-pass (g).
    pub acc_filtered_g: Vec<f64>,
    /// Tyre load of wheel 1, static plus dynamic (N).
    pub load1_n: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShockResult {
    pub height_in: f64,
    pub speed_kmh: f64,
    pub one_track: bool,
    /// Largest |driver acceleration| after the 30 Hz low-pass (g).
    pub peak_g: f64,
    /// Time of that peak from the start of the record (s).
    pub peak_time_s: f64,
    /// Largest upward and downward filtered acceleration (g, both ≥ 0).
    pub peak_up_g: f64,
    pub peak_down_g: f64,
    /// Largest |driver acceleration| without the low-pass (g).
    pub peak_unfiltered_g: f64,
    /// Static tyre load of every wheel (N).
    pub static_load_n: Vec<f64>,
    /// Least tyre load of every wheel during the crossing (N); below zero the wheel leaves
    /// the ground in reality and the linear model is no longer valid.
    pub min_load_n: Vec<f64>,
    /// Wheels (1-based) whose tyre load goes below zero.
    pub lift_off_wheels: Vec<usize>,
    /// Record length (s) and sample step (s).
    pub record_s: f64,
    pub sample_step_s: f64,
    pub history: ShockHistory,
}

/// Settling time after the crossing (s): eight time constants `1/(ζω_n)` of the least-damped
/// mode, at least 3 s, at most [`MAX_SETTLE_S`].
fn settle_s(model: &crate::model::Model) -> f64 {
    let tau = model
        .modes()
        .iter()
        .map(|m| {
            let decay = m.damping_ratio * 2.0 * PI * m.freq_hz;
            if decay > 0.0 {
                1.0 / decay
            } else {
                f64::INFINITY
            }
        })
        .fold(0.0f64, f64::max);
    (8.0 * tau).clamp(3.0, MAX_SETTLE_S)
}

/// The driver's response to one crossing of the obstacle.
pub fn obstacle_response(
    vehicle: &Vehicle,
    alloc: &Allocation,
    setup: &ShockSetup,
) -> Result<ShockResult, InputError> {
    setup.validate()?;
    let (model, static_load) = check_model(vehicle, alloc)?;
    let settle = settle_s(&model);
    Ok(run(vehicle, alloc, setup, &static_load, settle))
}

fn run(
    vehicle: &Vehicle,
    alloc: &Allocation,
    setup: &ShockSetup,
    static_load: &[f64],
    settle: f64,
) -> ShockResult {
    let nw = vehicle.wheel_count();
    let v = setup.speed_kmh / 3.6;
    let dt = setup.sample_step_s;
    let delays = vehicle.delay_distances_m();
    let reach: Vec<f64> = delays.iter().map(|d| d + setup.lead_m).collect();
    let last = reach.iter().fold(0.0f64, |a, &b| a.max(b));
    let crossing_s = (last + setup.contact_length_m()) / v;
    let wanted = ((crossing_s + settle) / dt).ceil() as usize;
    let n = wanted.next_power_of_two().clamp(1024, MAX_RECORD_SAMPLES);
    let dt = if wanted > MAX_RECORD_SAMPLES {
        (crossing_s + settle) / n as f64
    } else {
        dt
    };
    let record = n as f64 * dt;
    let active: Vec<bool> = vehicle
        .wheels
        .iter()
        .map(|w| !setup.one_track || w.ly_m > 0.0)
        .collect();
    let lowpass = Cascade::butterworth_low_pass(LOWPASS_POLES, LOWPASS_HZ);
    let w1 = &vehicle.wheels[0];
    // Lines 0..n/2 of the one-sided series; the signal is c_0 + 2 Re Σ_{n≥1} c_n e^{iω_n t}.
    let half = n / 2;
    let mut acc = vec![Complex64::default(); n];
    let mut acc_f = vec![Complex64::default(); n];
    // Tyre-force lines per wheel, only the n/2 that are filled; each is synthesised on its own.
    let mut fd = vec![vec![Complex64::default(); half]; nw];
    let mut road1 = vec![Complex64::default(); n];
    let mut q = vec![Complex64::default(); nw];
    let fft = Synthesis::new(n);
    // Wheel 1's path on the grid, arriving at the obstacle after `lead_m`; its DFT
    // `Σ x_j e^{−2πi jn/N}` is the conjugate of the synthesis of the real samples.
    let mut path: Vec<Complex64> = (0..n)
        .map(|j| Complex64::new(setup.wheel_path_m(v * j as f64 * dt - setup.lead_m), 0.0))
        .collect();
    fft.run(&mut path);
    for line in 0..half {
        let omega = 2.0 * PI * line as f64 / record;
        // Hold kernel of linear interpolation between samples, sinc²(ω dt / 2).
        let x = 0.5 * omega * dt;
        let hold = if x == 0.0 {
            1.0
        } else {
            (libm::sin(x) / x) * (libm::sin(x) / x)
        };
        let p = path[line].conj() * (hold / n as f64);
        for i in 0..nw {
            q[i] = if active[i] {
                let tau = delays[i] / v;
                p * Complex64::new(libm::cos(omega * tau), -libm::sin(omega * tau))
            } else {
                Complex64::default()
            };
        }
        let (u, xt) = response_at(vehicle, alloc, omega, &q);
        let z1 = u[0] + u[1] * w1.lz_m + u[2] * w1.ly_m;
        let scale = if line == 0 { 1.0 } else { 2.0 };
        let a = z1 * -(omega * omega) * scale;
        acc[line] = a;
        acc_f[line] = a * lowpass.response(omega);
        road1[line] = q[0] * scale;
        for i in 0..nw {
            let wh = &vehicle.wheels[i];
            let t = Complex64::new(wh.tyre_stiffness_n_per_m, omega * wh.tyre_damping_ns_per_m);
            fd[i][line] = t * (xt[i] - q[i]) * scale;
        }
    }
    for s in [&mut acc, &mut acc_f, &mut road1] {
        fft.run(s);
    }
    let to_g = 1.0 / G_M_PER_S2;
    let (mut peak, mut peak_at, mut up, mut down, mut raw) =
        (0.0f64, 0usize, 0.0f64, 0.0f64, 0.0f64);
    for j in 0..n {
        let a = acc_f[j].re;
        if a.abs() > peak {
            peak = a.abs();
            peak_at = j;
        }
        up = up.max(a);
        down = down.max(-a);
        raw = raw.max(acc[j].re.abs());
    }
    let mut load1 = vec![Complex64::default(); n];
    let mut buf = vec![Complex64::default(); n];
    let min_load_n: Vec<f64> = (0..nw)
        .map(|i| {
            buf[..half].copy_from_slice(&fd[i]);
            buf[half..].fill(Complex64::default());
            fft.run(&mut buf);
            if i == 0 {
                load1.copy_from_slice(&buf);
            }
            buf.iter()
                .map(|f| static_load[i] - f.re)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let lift_off_wheels = min_load_n
        .iter()
        .enumerate()
        .filter(|(_, &l)| l < 0.0)
        .map(|(i, _)| i + 1)
        .collect();
    // Histories from the start to one second after the last wheel has crossed.
    let shown = (((crossing_s + 1.0) / dt).ceil() as usize).min(n);
    let every = shown.div_ceil(2000).max(1);
    let mut history = ShockHistory::default();
    for j in (0..shown).step_by(every) {
        history.t_s.push(j as f64 * dt);
        history.road1_m.push(road1[j].re);
        history.acc_g.push(acc[j].re * to_g);
        history.acc_filtered_g.push(acc_f[j].re * to_g);
        history.load1_n.push(static_load[0] - load1[j].re);
    }
    ShockResult {
        height_in: setup.height_in,
        speed_kmh: setup.speed_kmh,
        one_track: setup.one_track,
        peak_g: peak * to_g,
        peak_time_s: peak_at as f64 * dt,
        peak_up_g: up * to_g,
        peak_down_g: down * to_g,
        peak_unfiltered_g: raw * to_g,
        static_load_n: static_load.to_vec(),
        min_load_n,
        lift_off_wheels,
        record_s: record,
        sample_step_s: dt,
        history,
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShockLimitResult {
    pub limit_g: f64,
    pub outcome: ride_limit::Outcome,
    /// Lowest speed known to reach the limit (km/h).
    pub speed_kmh: Option<f64>,
    /// Highest speed known to stay below it (km/h).
    pub below_kmh: Option<f64>,
    /// The crossing at `speed_kmh` (at 100 km/h when not reached), with its lift-off flags.
    pub at_speed: ShockResult,
    /// Lowest speed (to 0.1 km/h) at which some tyre load goes below zero, when that happens
    /// within the speeds the solve visited (up to `speed_kmh`, or 100 km/h when the limit is
    /// not reached; below 5 km/h the search goes down to [`LIFT_OFF_FLOOR_KMH`], and that
    /// value means "at or below"): from there on the linear model is not valid. `None`:
    /// every tyre stays loaded over those speeds.
    pub lift_off_kmh: Option<f64>,
    pub evaluations: usize,
}

impl ShockLimitResult {
    pub fn describe(&self) -> String {
        match (self.outcome, self.speed_kmh) {
            (ride_limit::Outcome::Reached, Some(v)) => format!("{v:.1} km/h"),
            (ride_limit::Outcome::AtMinimumSpeed, _) => {
                format!("reached at or below {} km/h", ride_limit::MIN_SPEED_KMH)
            }
            _ => format!("not reached below {} km/h", ride_limit::MAX_SPEED_KMH),
        }
    }
}

/// The speed at which the filtered peak reaches `limit_g`, bracketed over 5–100 km/h
/// (2.5 km/h scan, first crossing) and bisected to 0.1 km/h, as [`ride_limit`] does.
pub fn shock_limited_speed(
    vehicle: &Vehicle,
    alloc: &Allocation,
    setup: &ShockSetup,
    limit_g: f64,
) -> Result<ShockLimitResult, InputError> {
    setup.validate()?;
    crate::error::check_positive("limit_g", limit_g, MAX_LIMIT_G, "g")?;
    let (model, static_load) = check_model(vehicle, alloc)?;
    let settle = settle_s(&model);
    let mut evaluations = 0;
    let mut at = |v_kmh: f64| {
        evaluations += 1;
        let s = ShockSetup {
            speed_kmh: v_kmh,
            ..setup.clone()
        };
        run(vehicle, alloc, &s, &static_load, settle)
    };
    let (lo_v, hi_v) = (ride_limit::MIN_SPEED_KMH, ride_limit::MAX_SPEED_KMH);
    // Scan upwards for the first speed that reaches the limit, noting on the way the first
    // that lifts a wheel off; then bisect both brackets.
    let mut lift = LiftOff::default();
    let first = at(lo_v);
    lift.note(&first);
    let (outcome, result, below) = if first.peak_g >= limit_g {
        (ride_limit::Outcome::AtMinimumSpeed, first, None)
    } else {
        let mut lo = lo_v;
        let mut hi = None;
        let steps = ((hi_v - lo_v) / 2.5).round() as usize;
        for s in 1..=steps {
            let v = lo_v + s as f64 * 2.5;
            let r = at(v);
            lift.note(&r);
            if r.peak_g >= limit_g {
                hi = Some(r);
                break;
            }
            lo = v;
        }
        match hi {
            None => {
                let r = at(hi_v);
                lift.note(&r);
                (ride_limit::Outcome::NotReached, r, Some(hi_v))
            }
            Some(mut hi_r) => {
                while hi_r.speed_kmh - lo > ride_limit::TOLERANCE_KMH {
                    let mid = 0.5 * (lo + hi_r.speed_kmh);
                    let r = at(mid);
                    if r.peak_g >= limit_g {
                        hi_r = r;
                    } else {
                        lo = mid;
                    }
                }
                (ride_limit::Outcome::Reached, hi_r, Some(lo))
            }
        }
    };
    // Lifted already at the bottom of the range: look below it, down to a slow walk.
    if lift.last_loaded_kmh.is_none() && lift.first_lifted_kmh.is_some() {
        let r = at(LIFT_OFF_FLOOR_KMH);
        if r.lift_off_wheels.is_empty() {
            lift.last_loaded_kmh = Some(LIFT_OFF_FLOOR_KMH);
        } else {
            lift.first_lifted_kmh = Some(LIFT_OFF_FLOOR_KMH);
        }
    }
    let lift_off_kmh = match (lift.last_loaded_kmh, lift.first_lifted_kmh) {
        (_, None) => None,
        (None, Some(v)) => Some(v),
        (Some(mut lo), Some(mut hi)) => {
            while hi - lo > ride_limit::TOLERANCE_KMH {
                let mid = 0.5 * (lo + hi);
                if at(mid).lift_off_wheels.is_empty() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            Some(hi)
        }
    };
    Ok(ShockLimitResult {
        limit_g,
        outcome,
        speed_kmh: match outcome {
            ride_limit::Outcome::NotReached => None,
            _ => Some(result.speed_kmh),
        },
        below_kmh: below,
        at_speed: result,
        lift_off_kmh,
        evaluations,
    })
}

/// Slowest speed the lift-off search tries (km/h): when a tyre load goes below zero even
/// there, the lift-off speed is reported as this value ("at or below").
pub const LIFT_OFF_FLOOR_KMH: f64 = 1.0;

/// The lift-off bracket found by a scan upwards in speed.
#[derive(Default)]
struct LiftOff {
    last_loaded_kmh: Option<f64>,
    first_lifted_kmh: Option<f64>,
}

impl LiftOff {
    fn note(&mut self, r: &ShockResult) {
        if self.first_lifted_kmh.is_some() {
            return;
        }
        if r.lift_off_wheels.is_empty() {
            self.last_loaded_kmh = Some(r.speed_kmh);
        } else {
            self.first_lifted_kmh = Some(r.speed_kmh);
        }
    }
}
