//! What the swarm minimises (paper §3.2, SPEC §7): a single index, or the fused distance
//! `U = sqrt(Σ w_j D_j²)` with `D_j = (e_j − e0_j)/e0_j`; and how a position vector maps onto
//! the per-wheel allocation (symmetric, free or uniform, inside Table 4's bounds).

use crate::error::{check_positive, InputError};
use crate::indexes::{ExtraIndex, Indexes};
use crate::pso::Bounds;
use crate::vehicle::{Allocation, Side, Vehicle, BASELINE_CS_NS_PER_M, BASELINE_KS_N_PER_M};
use serde::{Deserialize, Serialize};

/// The paper's Table 2: five experts' weights for PI1..PI5.
pub const PAPER_EXPERTS: [[f64; 5]; 5] = [
    [0.30, 0.21, 0.12, 0.32, 0.05],
    [0.25, 0.15, 0.15, 0.35, 0.10],
    [0.35, 0.10, 0.20, 0.30, 0.05],
    [0.30, 0.10, 0.15, 0.40, 0.05],
    [0.35, 0.15, 0.15, 0.30, 0.05],
];

pub const EQUAL_WEIGHTS: [f64; 5] = [0.2; 5];

/// Most experts a table may hold.
pub const MAX_EXPERTS: usize = 100;

/// A weight vector after validation: normalised to sum 1, and whether that changed it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightVector {
    pub w: [f64; 5],
    /// True when the input did not sum to 1 (within 1e-9) and was scaled.
    pub normalised: bool,
    /// Weights of the setup's extra indexes, in their order, normalised with `w`; absent
    /// without extra indexes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra: Vec<f64>,
}

/// Validates and normalises the five weights together with the extra indexes' weights:
/// all 5 + m sum to 1 afterwards. Without extras, exactly [`normalise`].
pub fn normalise_with_extra(
    field: &str,
    w: &[f64; 5],
    extra: &[f64],
) -> Result<WeightVector, InputError> {
    if extra.is_empty() {
        return normalise(field, w);
    }
    for (k, &x) in extra.iter().enumerate() {
        if !x.is_finite() || x < 0.0 {
            return Err(InputError::new(
                format!("extra.expert_weights[{}]", k + 1),
                format!("a weight must be a finite number ≥ 0, got {x}"),
            ));
        }
    }
    let five: f64 = w.iter().sum();
    let all = five + extra.iter().sum::<f64>();
    if !(all > 0.0 && all.is_finite()) {
        // All zero, or overflowing: let the five's rules speak (they name the field).
        let v = normalise(field, w)?;
        return Ok(WeightVector {
            extra: vec![0.0; extra.len()],
            ..v
        });
    }
    for (j, &x) in w.iter().enumerate() {
        if !x.is_finite() || x < 0.0 {
            return Err(InputError::new(
                format!("{field}[{}]", j + 1),
                format!("a weight must be a finite number ≥ 0, got {x}"),
            ));
        }
    }
    let normalised = (all - 1.0).abs() > 1e-9;
    let scale = |x: f64| if normalised { x / all } else { x };
    Ok(WeightVector {
        w: w.map(scale),
        normalised,
        extra: extra.iter().map(|&x| scale(x)).collect(),
    })
}

/// Validates weights (finite, ≥ 0, not all zero) and scales them to sum 1.
pub fn normalise(field: &str, w: &[f64; 5]) -> Result<WeightVector, InputError> {
    for (j, &x) in w.iter().enumerate() {
        if !x.is_finite() || x < 0.0 {
            return Err(InputError::new(
                format!("{field}[{}]", j + 1),
                format!("a weight must be a finite number ≥ 0, got {x}"),
            ));
        }
    }
    let sum: f64 = w.iter().sum();
    if sum <= 0.0 {
        return Err(InputError::new(
            field,
            "the weights are all zero: at least one must be positive",
        ));
    }
    // Finite weights can still overflow their sum (five of 1e308), and dividing by an
    // infinite sum would make every weight 0: scale by the largest one first.
    if !sum.is_finite() {
        let max = w.iter().fold(0.0f64, |m, &x| m.max(x));
        let scaled = w.map(|x| x / max);
        let sum: f64 = scaled.iter().sum();
        return Ok(WeightVector {
            w: scaled.map(|x| x / sum),
            normalised: true,
            extra: Vec::new(),
        });
    }
    let normalised = (sum - 1.0).abs() > 1e-9;
    Ok(WeightVector {
        w: if normalised { w.map(|x| x / sum) } else { *w },
        normalised,
        extra: Vec::new(),
    })
}

/// Weight sets of a study: the expert table (its mean is the "expert" weights) and an
/// optional custom vector that replaces the expert mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Weights {
    pub expert_table: Vec<[f64; 5]>,
    pub custom: Option<[f64; 5]>,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            expert_table: PAPER_EXPERTS.to_vec(),
            custom: None,
        }
    }
}

impl Weights {
    /// Column means of the expert table (the paper's "mean" row).
    pub fn expert_mean(&self) -> Result<[f64; 5], InputError> {
        let n = self.expert_table.len();
        if n == 0 || n > MAX_EXPERTS {
            return Err(InputError::new(
                "weights.expert_table",
                format!("needs 1 to {MAX_EXPERTS} experts, got {n}"),
            ));
        }
        let mut mean = [0.0; 5];
        for (e, row) in self.expert_table.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                if !x.is_finite() || x < 0.0 {
                    return Err(InputError::new(
                        format!("weights.expert_table[{}][{}]", e + 1, j + 1),
                        format!("a weight must be a finite number ≥ 0, got {x}"),
                    ));
                }
                mean[j] += x / n as f64;
            }
        }
        Ok(mean)
    }

    /// The second fused run's weights: the custom vector if set, else the expert mean.
    pub fn expert(&self) -> Result<WeightVector, InputError> {
        match &self.custom {
            Some(c) => normalise("weights.custom", c),
            None => normalise("weights.expert_table", &self.expert_mean()?),
        }
    }

    pub fn validate(&self) -> Result<(), InputError> {
        self.expert_mean()?;
        self.expert().map(|_| ())
    }
}

/// One extra index's term in U: which metric, its weight and its single-index optimum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ExtraTerm {
    pub index: ExtraIndex,
    pub weight: f64,
    pub e0: f64,
}

/// What one swarm minimises.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Goal {
    /// Index j (0-based) alone: gives e0_j.
    Single { index: usize },
    /// An extra index alone: gives its e0.
    Extra { index: ExtraIndex },
    /// `U` against the single-index optima.
    Fused {
        weights: [f64; 5],
        e0: [f64; 5],
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        extra: Vec<ExtraTerm>,
    },
}

impl Goal {
    pub fn value(&self, ix: &Indexes) -> f64 {
        match self {
            Goal::Single { index } => ix.pi[*index],
            Goal::Extra { index } => ix.extra(*index),
            Goal::Fused { weights, e0, extra } => fused_with_extra(weights, e0, extra, ix),
        }
    }

    /// A fused goal as the Euclidean norm it is: `U = |(t, q · (PI2 − e0_2))|`, with `t` the
    /// terms `√w_k · D_k` of every index but PI2 (PI1, PI3, PI4, PI5, then the extras, in
    /// that order) and `q = √w_2 / e0_2` per metre. Gives `(t, q, e0_2)`; `None` for any
    /// other goal.
    pub fn fused_terms(&self, ix: &Indexes) -> Option<(Vec<f64>, f64, f64)> {
        let Goal::Fused { weights, e0, extra } = self else {
            return None;
        };
        let term = |w: f64, value: f64, e0: f64| w.sqrt() * (value - e0) / e0;
        let terms = [0, 2, 3, 4]
            .iter()
            .map(|&j| term(weights[j], ix.pi[j], e0[j]))
            .chain(
                extra
                    .iter()
                    .map(|t| term(t.weight, ix.extra(t.index), t.e0)),
            )
            .collect();
        Some((terms, weights[1].sqrt() / e0[1], e0[1]))
    }
}

/// U with the extra indexes' terms: `sqrt(Σ_j w_j D_j² + Σ_k w_k D_k²)`. Without extras,
/// bit for bit [`fused`].
pub fn fused_with_extra(
    weights: &[f64; 5],
    e0: &[f64; 5],
    extra: &[ExtraTerm],
    ix: &Indexes,
) -> f64 {
    if extra.is_empty() {
        return fused(weights, e0, &ix.pi);
    }
    let mut s: f64 = (0..5)
        .map(|j| {
            let d = (ix.pi[j] - e0[j]) / e0[j];
            weights[j] * d * d
        })
        .sum();
    for t in extra {
        let d = (ix.extra(t.index) - t.e0) / t.e0;
        s += t.weight * d * d;
    }
    f64::sqrt(s)
}

/// `U = sqrt(Σ w_j ((e_j − e0_j)/e0_j)²)` (paper Eq. 20).
pub fn fused(weights: &[f64; 5], e0: &[f64; 5], pi: &[f64; 5]) -> f64 {
    let s: f64 = (0..5)
        .map(|j| {
            let d = (pi[j] - e0[j]) / e0[j];
            weights[j] * d * d
        })
        .sum();
    f64::sqrt(s)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Left = right on each axle: one ks and one cs per axle.
    Symmetric,
    /// Every wheel its own ks and cs.
    Free,
    /// One ks and one cs for the whole vehicle.
    Uniform,
}

impl Mode {
    pub fn parse(s: &str) -> Option<Mode> {
        match s {
            "symmetric" => Some(Mode::Symmetric),
            "free" => Some(Mode::Free),
            "uniform" => Some(Mode::Uniform),
            _ => None,
        }
    }
}

/// The design space: allocation mode, Table 4 bounds, and the baseline allocation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Design {
    pub mode: Mode,
    /// Suspension stiffness range (N/m); Table 4 is a 1–2 Hz body bounce.
    pub ks_bounds_n_per_m: [f64; 2],
    /// Suspension damping range (N s/m).
    pub cs_bounds_ns_per_m: [f64; 2],
    /// Baseline stiffness on every wheel (N/m); SPEC §6 calibrates it, the paper omits it.
    pub baseline_ks_n_per_m: f64,
    /// Baseline damping on every wheel (N s/m); SPEC §6.
    pub baseline_cs_ns_per_m: f64,
}

impl Default for Design {
    fn default() -> Self {
        Design {
            mode: Mode::Symmetric,
            ks_bounds_n_per_m: [8.16e4, 3.39e5],
            cs_bounds_ns_per_m: [4.08e3, 1.65e5],
            baseline_ks_n_per_m: BASELINE_KS_N_PER_M,
            baseline_cs_ns_per_m: BASELINE_CS_NS_PER_M,
        }
    }
}

impl Design {
    pub fn validate(&self, vehicle: &Vehicle) -> Result<(), InputError> {
        for (name, b, hi, unit) in [
            (
                "design.ks_bounds_n_per_m",
                self.ks_bounds_n_per_m,
                1e8,
                "N/m",
            ),
            (
                "design.cs_bounds_ns_per_m",
                self.cs_bounds_ns_per_m,
                1e7,
                "N s/m",
            ),
        ] {
            check_positive(&format!("{name}[1]"), b[0], hi, unit)?;
            check_positive(&format!("{name}[2]"), b[1], hi, unit)?;
            if b[0] >= b[1] {
                return Err(InputError::new(
                    name,
                    format!(
                        "the minimum ({}) must be below the maximum ({})",
                        b[0], b[1]
                    ),
                ));
            }
        }
        check_positive(
            "design.baseline_ks_n_per_m",
            self.baseline_ks_n_per_m,
            1e8,
            "N/m",
        )?;
        check_positive(
            "design.baseline_cs_ns_per_m",
            self.baseline_cs_ns_per_m,
            1e7,
            "N s/m",
        )?;
        if self.mode == Mode::Symmetric {
            let left = vehicle
                .wheels
                .iter()
                .filter(|w| w.side() == Side::Left)
                .count();
            if 2 * left != vehicle.wheel_count() {
                return Err(InputError::new(
                    "design.mode",
                    "symmetric allocation needs as many wheels on the left as on the right; use free",
                ));
            }
        }
        Ok(())
    }

    /// Groups of wheels that share one ks and one cs. Symmetric pairs the i-th wheel from
    /// the front on the left with the i-th from the front on the right.
    pub fn groups(&self, vehicle: &Vehicle) -> Vec<Vec<usize>> {
        let n = vehicle.wheel_count();
        match self.mode {
            Mode::Free => (0..n).map(|i| vec![i]).collect(),
            Mode::Uniform => vec![(0..n).collect()],
            Mode::Symmetric => {
                let side = |s: Side| {
                    let mut v: Vec<usize> =
                        (0..n).filter(|&i| vehicle.wheels[i].side() == s).collect();
                    v.sort_by(|&a, &b| vehicle.wheels[b].lz_m.total_cmp(&vehicle.wheels[a].lz_m));
                    v
                };
                side(Side::Left)
                    .into_iter()
                    .zip(side(Side::Right))
                    .map(|(l, r)| vec![l, r])
                    .collect()
            }
        }
    }

    /// Position bounds: all the ks first, then all the cs, one per group.
    pub fn bounds(&self, vehicle: &Vehicle) -> Bounds {
        let g = self.groups(vehicle).len();
        let mut lo = vec![self.ks_bounds_n_per_m[0]; g];
        lo.extend(vec![self.cs_bounds_ns_per_m[0]; g]);
        let mut hi = vec![self.ks_bounds_n_per_m[1]; g];
        hi.extend(vec![self.cs_bounds_ns_per_m[1]; g]);
        Bounds { lo, hi }
    }

    pub fn allocation(&self, vehicle: &Vehicle, x: &[f64]) -> Allocation {
        let groups = self.groups(vehicle);
        let g = groups.len();
        let mut a = Allocation::uniform(vehicle.wheel_count(), 0.0, 0.0);
        for (k, wheels) in groups.iter().enumerate() {
            for &i in wheels {
                a.ks_n_per_m[i] = x[k];
                a.cs_ns_per_m[i] = x[g + k];
            }
        }
        a
    }

    pub fn baseline(&self, vehicle: &Vehicle) -> Allocation {
        Allocation::uniform(
            vehicle.wheel_count(),
            self.baseline_ks_n_per_m,
            self.baseline_cs_ns_per_m,
        )
    }

    /// The position of an allocation (the first wheel of each group speaks for the group).
    pub fn position(&self, vehicle: &Vehicle, a: &Allocation) -> Vec<f64> {
        let groups = self.groups(vehicle);
        let mut x: Vec<f64> = groups.iter().map(|g| a.ks_n_per_m[g[0]]).collect();
        x.extend(groups.iter().map(|g| a.cs_ns_per_m[g[0]]));
        x
    }
}
