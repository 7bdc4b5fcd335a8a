//! SI parameters of the quarter car and of its ground excitation, with validation.

use serde::{Deserialize, Serialize};

use crate::error::{QcarError, Result};

/// Physical parameters of the 2-DOF quarter car, SI units (see `docs/model.md`).
///
/// `Default` is the paper's case study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Body (quarter-vehicle) mass `M`, kg.
    pub m_body: f64,
    /// Wheel (unsprung) mass `m`, kg.
    pub m_wheel: f64,
    /// Suspension linear stiffness `ks`, N/m.
    pub k_s: f64,
    /// Suspension linear damping `bs`, N s/m.
    pub b_s: f64,
    /// Suspension cubic stiffness `es`, N/m^3 (negative: softening).
    pub e_s: f64,
    /// Tyre linear stiffness `kt`, N/m.
    pub k_t: f64,
    /// Tyre linear damping `bt`, N s/m.
    pub b_t: f64,
    /// Tyre cubic stiffness `et`, N/m^3 (negative: softening).
    pub e_t: f64,
    /// Gravitational acceleration `g`, m/s^2: with the masses it sets the static wheel
    /// load `W = (M + m) g`, the largest dynamic tyre force a tyre that can only push
    /// transmits (docs/model.md, "Wheel lift-off").
    pub g: f64,
    /// How the tyre meets the road.
    pub contact: Contact,
}

/// The tyre's contact model (docs/model.md, "Wheel lift-off").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Contact {
    /// The seed paper's model: the tyre force acts in both directions, so the tyre may
    /// pull the wheel down when the dynamic tyre force exceeds the static wheel load.
    #[default]
    Smooth,
    /// A tyre that can only push: the dynamic tyre force used is `min(F_t, W)`; while
    /// `F_t > W` the wheel is airborne.
    Unilateral,
}

impl Contact {
    /// Every contact model, in the order of their labels.
    pub const ALL: [Contact; 2] = [Contact::Smooth, Contact::Unilateral];

    /// The label users type and CSVs record (`smooth`, `unilateral`).
    pub fn label(self) -> &'static str {
        match self {
            Contact::Smooth => "smooth",
            Contact::Unilateral => "unilateral",
        }
    }

    /// The contact model of a label; `None` for anything else.
    pub fn from_label(label: &str) -> Option<Contact> {
        Contact::ALL.into_iter().find(|c| c.label() == label)
    }
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            m_body: 400.0,
            m_wheel: 10.0,
            k_s: 5000.0,
            b_s: 200.0,
            e_s: 100.0,
            k_t: 50000.0,
            b_t: 10.0,
            e_t: 1000.0,
            g: STANDARD_GRAVITY,
            contact: Contact::Smooth,
        }
    }
}

/// Standard gravity, m/s^2 (docs/model.md's `g`).
pub const STANDARD_GRAVITY: f64 = 9.81;

/// Names of the vehicle parameters, in the order of [`VehicleParams::values`].
pub const VEHICLE_PARAM_NAMES: [&str; 9] = [
    "m_body", "m_wheel", "k_s", "b_s", "e_s", "k_t", "b_t", "e_t", "g",
];

/// Units of the vehicle parameters, in the same order.
pub const VEHICLE_PARAM_UNITS: [&str; 9] = [
    "kg", "kg", "N/m", "N s/m", "N/m^3", "N/m", "N s/m", "N/m^3", "m/s^2",
];

/// The same units as CSV column suffixes (`k_t` is written `k_t_n_m`).
const VEHICLE_PARAM_COLUMN_UNITS: [&str; 9] = [
    "kg", "kg", "n_m", "n_s_m", "n_m3", "n_m", "n_s_m", "n_m3", "m_s2",
];

/// The CSV column of a vehicle parameter, with its unit (`e_s` -> `e_s_n_m3`); `None`
/// for an unknown name.
pub fn param_column(name: &str) -> Option<String> {
    let i = VEHICLE_PARAM_NAMES.iter().position(|n| *n == name)?;
    Some(format!("{name}_{}", VEHICLE_PARAM_COLUMN_UNITS[i]))
}

/// The unit of a vehicle parameter (`N/m`); `None` for an unknown name.
pub fn param_unit(name: &str) -> Option<&'static str> {
    let i = VEHICLE_PARAM_NAMES.iter().position(|n| *n == name)?;
    Some(VEHICLE_PARAM_UNITS[i])
}

impl VehicleParams {
    /// Values in the order of [`VEHICLE_PARAM_NAMES`].
    pub fn values(&self) -> [f64; 9] {
        [
            self.m_body,
            self.m_wheel,
            self.k_s,
            self.b_s,
            self.e_s,
            self.k_t,
            self.b_t,
            self.e_t,
            self.g,
        ]
    }

    /// The static wheel load `W = (M + m) g`, N: the dynamic tyre force at which a tyre
    /// that can only push leaves the road.
    pub fn wheel_load(&self) -> f64 {
        (self.m_body + self.m_wheel) * self.g
    }

    /// Mutable access to a parameter by name; `None` for an unknown name.
    pub fn field_mut(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "m_body" => &mut self.m_body,
            "m_wheel" => &mut self.m_wheel,
            "k_s" => &mut self.k_s,
            "b_s" => &mut self.b_s,
            "e_s" => &mut self.e_s,
            "k_t" => &mut self.k_t,
            "b_t" => &mut self.b_t,
            "e_t" => &mut self.e_t,
            "g" => &mut self.g,
            _ => return None,
        })
    }

    /// Checks every parameter: masses, linear stiffnesses and `g` > 0, dampings >= 0,
    /// everything finite (cubic coefficients may be negative).
    pub fn validate(&self) -> Result<()> {
        for (name, value, unit) in [
            ("m_body", self.m_body, "kg"),
            ("m_wheel", self.m_wheel, "kg"),
            ("k_s", self.k_s, "N/m"),
            ("k_t", self.k_t, "N/m"),
            ("g", self.g, "m/s^2"),
        ] {
            positive(name, value, unit)?;
        }
        if !self.wheel_load().is_finite() {
            return Err(QcarError::invalid(
                "g",
                crate::error::number(self.g),
                format!(
                    "a value that keeps the wheel load (m_body + m_wheel) g finite (m/s^2; {} N here)",
                    self.wheel_load()
                ),
            ));
        }
        for (name, value, unit) in [("b_s", self.b_s, "N s/m"), ("b_t", self.b_t, "N s/m")] {
            non_negative(name, value, unit)?;
        }
        for (name, value, unit) in [("e_s", self.e_s, "N/m^3"), ("e_t", self.e_t, "N/m^3")] {
            if !value.is_finite() {
                return Err(QcarError::invalid(
                    name,
                    value,
                    format!("a finite number ({unit}; negative means softening)"),
                ));
            }
        }
        // Every coefficient of the equations of motion must be a finite number: a
        // subnormal mass (1e-320 kg) passes `> 0` but makes `k_s / m_body` infinite, and
        // the modes, the step count and the runs then never end.
        for (num_name, num, den_name, den) in [
            ("k_s", self.k_s, "m_body", self.m_body),
            ("b_s", self.b_s, "m_body", self.m_body),
            ("e_s", self.e_s, "m_body", self.m_body),
            ("k_s", self.k_s, "m_wheel", self.m_wheel),
            ("k_t", self.k_t, "m_wheel", self.m_wheel),
            ("b_s", self.b_s, "m_wheel", self.m_wheel),
            ("b_t", self.b_t, "m_wheel", self.m_wheel),
            ("e_s", self.e_s, "m_wheel", self.m_wheel),
            ("e_t", self.e_t, "m_wheel", self.m_wheel),
        ] {
            let ratio = num / den;
            if !ratio.is_finite() {
                return Err(QcarError::invalid(
                    den_name,
                    crate::error::number(den),
                    format!(
                        "a mass that keeps {num_name}/{den_name} finite ({num_name} = {}; the ratio is {ratio} here)",
                        crate::error::number(num)
                    ),
                ));
            }
        }
        // Rates far apart make the modal problem ill-conditioned (eigenvalues of a matrix
        // whose entries span 1e30 lose the small ones: `modes` printed NaN and negative
        // damping at m_body = 1e-30 kg) and the step count explode with them.
        // (rate, its name, the parameters it is made of)
        let stiffness_rates = [
            (
                (self.k_s / self.m_body).sqrt(),
                "sqrt(k_s/m_body)",
                ["k_s", "m_body"],
            ),
            (
                (self.k_s / self.m_wheel).sqrt(),
                "sqrt(k_s/m_wheel)",
                ["k_s", "m_wheel"],
            ),
            (
                (self.k_t / self.m_wheel).sqrt(),
                "sqrt(k_t/m_wheel)",
                ["k_t", "m_wheel"],
            ),
        ];
        let damping_rates = [
            (self.b_s / self.m_body, "b_s/m_body", ["b_s", "m_body"]),
            (self.b_s / self.m_wheel, "b_s/m_wheel", ["b_s", "m_wheel"]),
            (self.b_t / self.m_wheel, "b_t/m_wheel", ["b_t", "m_wheel"]),
        ];
        let slowest = stiffness_rates
            .iter()
            .fold(&stiffness_rates[0], |a, b| if b.0 < a.0 { b } else { a });
        let fastest = stiffness_rates
            .iter()
            .chain(damping_rates.iter())
            .fold(&stiffness_rates[0], |a, b| if b.0 > a.0 { b } else { a });
        // Every rate is finite here (the ratios were checked above).
        if fastest.0 > MAX_RATE_SPREAD * slowest.0 {
            // Name the parameter of the two rates furthest from the case study's value:
            // the one the user most likely mistyped.
            let value_of = |p: &VehicleParams, name: &str| {
                VEHICLE_PARAM_NAMES
                    .iter()
                    .position(|n| *n == name)
                    .map_or(1.0, |i| p.values()[i])
            };
            let defaults = VehicleParams::default();
            let blamed = fastest
                .2
                .iter()
                .chain(slowest.2.iter())
                .copied()
                .fold(("", -1.0), |a, name| {
                    let d = (value_of(self, name) / value_of(&defaults, name))
                        .ln()
                        .abs();
                    if d > a.1 { (name, d) } else { a }
                })
                .0;
            let value = value_of(self, blamed);
            return Err(QcarError::invalid(
                blamed,
                crate::error::number(value),
                format!(
                    "a value that keeps the model's rates sqrt(k/m) and b/m within a factor \
                     {MAX_RATE_SPREAD:e} of its slowest stiffness rate (here {} = {:.3e} 1/s \
                     against {} = {:.3e} 1/s; the modes and the step count lose their meaning \
                     beyond it)",
                    fastest.1, fastest.0, slowest.1, slowest.0
                ),
            ));
        }
        let scale = self.length_scale();
        if !(scale.is_finite() && scale > 0.0 && self.runaway_limit().is_finite()) {
            return Err(QcarError::invalid(
                if self.e_s != 0.0 { "e_s" } else { "e_t" },
                crate::error::number(if self.e_s != 0.0 { self.e_s } else { self.e_t }),
                format!(
                    "a cubic coefficient whose length scale sqrt(k/|e|) is finite and > 0 ({scale} m here)"
                ),
            ));
        }
        Ok(())
    }

    /// Length scale `L = sqrt(ks/|es|)`, m, used by the dimensionless form and by the
    /// runaway test. Falls back to `sqrt(kt/|et|)` when `es = 0`, and to 1 m when both
    /// cubic coefficients vanish (a linear model has no intrinsic length).
    pub fn length_scale(&self) -> f64 {
        if self.e_s != 0.0 {
            (self.k_s / self.e_s.abs()).sqrt()
        } else if self.e_t != 0.0 {
            (self.k_t / self.e_t.abs()).sqrt()
        } else {
            1.0
        }
    }

    /// Displacement beyond which a member counts as diverged: `1e6 L`, m.
    pub fn runaway_limit(&self) -> f64 {
        RUNAWAY_FACTOR * self.length_scale()
    }
}

/// The largest ratio of the model's fastest rate (sqrt(k/m) or b/m, 1/s) to its slowest
/// stiffness rate that [`VehicleParams::validate`] accepts: the case study's is 13.
pub const MAX_RATE_SPREAD: f64 = 1e5;

/// A member diverges when |x1| or |x2| exceeds `RUNAWAY_FACTOR * L` (or any state is not finite).
pub const RUNAWAY_FACTOR: f64 = 1e6;

/// Harmonic ground input `phi(t) = phi0 sin(2 pi f t)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Excitation {
    /// Ground amplitude `phi0`, m.
    pub phi0: f64,
    /// Forcing frequency `f`, Hz.
    pub f: f64,
}

impl Excitation {
    /// The paper's case study at 1 Hz.
    pub fn case_study() -> Self {
        Excitation { phi0: 0.05, f: 1.0 }
    }

    /// Angular frequency `w = 2 pi f`, rad/s.
    pub fn omega(&self) -> f64 {
        std::f64::consts::TAU * self.f
    }

    /// The ground velocity's amplitude `phi0 w`, m/s (the ground moves as `phi0 sin(w t)`,
    /// at `phi0 w cos(w t)`): computed here once, so every integrator has the same bits.
    pub fn velocity_amplitude(&self) -> f64 {
        self.phi0 * self.omega()
    }

    /// Forcing period `T = 1/f`, s.
    pub fn period(&self) -> f64 {
        1.0 / self.f
    }

    /// Checks `f > 0` (finite) and `phi0 >= 0` (finite).
    #[inline]
    pub fn validate(&self) -> Result<()> {
        positive("f", self.f, "Hz")?;
        non_negative("phi0", self.phi0, "m")?;
        // A frequency of 1e-320 Hz passes `> 0` but has an infinite period (and 1e308 Hz an
        // infinite angular frequency): the time grid would not exist.
        if !(self.period().is_finite() && self.omega().is_finite()) {
            return Err(QcarError::invalid(
                "f",
                crate::error::number(self.f),
                format!(
                    "a frequency with a finite period 1/f and angular frequency 2 pi f (between {:e} and {:e} Hz)",
                    1.0 / f64::MAX,
                    f64::MAX / (2.0 * std::f64::consts::PI)
                ),
            ));
        }
        if !self.velocity_amplitude().is_finite() {
            return Err(QcarError::invalid(
                "phi0",
                crate::error::number(self.phi0),
                "an amplitude whose ground velocity 2 pi f phi0 is finite (m)",
            ));
        }
        Ok(())
    }
}

#[inline]
fn positive(name: &str, value: f64, unit: &str) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(out_of_range(name, value, "> 0", unit))
    }
}

#[inline]
fn non_negative(name: &str, value: f64, unit: &str) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(out_of_range(name, value, ">= 0", unit))
    }
}

/// The error of a parameter outside `finite and {bound} ({unit})`, out of line: big
/// ensembles check every member, and the checks should stay a few instructions.
#[cold]
#[inline(never)]
fn out_of_range(name: &str, value: f64, bound: &str, unit: &str) -> QcarError {
    QcarError::invalid(
        name,
        crate::error::number(value),
        format!("finite and {bound} ({unit})"),
    )
}

/// Checks that every component of an initial state is finite.
pub fn validate_state(name: &str, y: &super::State) -> Result<()> {
    if y.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(QcarError::invalid(
            name,
            format!("{},{},{},{}", y[0], y[1], y[2], y[3]),
            "four finite numbers x1,v1,x2,v2 (m, m/s)",
        ))
    }
}

/// Checks that a tolerance is finite and in `(0, 1)`.
pub fn validate_tolerance(name: &str, tol: f64) -> Result<()> {
    if tol.is_finite() && tol > 0.0 && tol < 1.0 {
        Ok(())
    } else {
        Err(QcarError::invalid(name, tol, "> 0 and < 1"))
    }
}

/// Checks an integer count against a lower bound (`periods >= 1`).
pub fn validate_count(name: &str, value: u64, min: u64) -> Result<()> {
    if value >= min {
        Ok(())
    } else {
        Err(QcarError::invalid(name, value, format!(">= {min}")))
    }
}
