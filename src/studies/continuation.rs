//! Pseudo-arclength continuation of periodic orbits, in log f at a fixed amplitude or in
//! log phi0 at a fixed frequency: an adaptive predictor-corrector on the fixed points of
//! the stroboscopic map `P^K`, which passes through folds, with the stability of every
//! point from its Floquet multipliers and the bifurcations on the way located exactly:
//! folds (a real multiplier through +1), period doublings (-1) and Neimark-Sacker points
//! (a complex pair through the unit circle), each refined to 1e-8 in the parameter and
//! checked again with twice the steps per period.
//!
//! The unknowns are scaled, `z = y / (phi0, phi0 w, phi0, phi0 w)`, so that displacements
//! and velocities weigh alike in the arclength whatever the frequency and amplitude; the
//! parameter is `lambda = ln f` or `ln phi0`, and the corrector's `dG/dlambda` is the
//! discrete map's exact derivative (`integrate::tangent::monodromy_with_parameters`).

use nalgebra::{Complex, Matrix4, SMatrix, SVector};

use super::orbit::{
    FULL_RESOLUTION, OrbitSpec, Resolution, find_orbit, multipliers, newton, orbit_extremes,
    tangent_steps_at,
};
use crate::error::{QcarError, Result};
use crate::integrate::tangent::{
    ForcingParameter, monodromy, monodromy_with_parameters, parameter_derivatives,
};
use crate::integrate::{ForcingTable, MemberStatus, Rk4Member};
use crate::model::linear::check_forcing_frequency;
use crate::model::{
    Coefficients, Excitation, Matrix, N_OBSERVABLES, State, VehicleParams, state_norm,
};

/// What varies along a branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parameter {
    /// The frequency (Hz), at the fixed amplitude `phi0` (m).
    Frequency {
        /// Ground amplitude, m.
        phi0: f64,
    },
    /// The amplitude (m), at the fixed frequency `f` (Hz).
    Amplitude {
        /// Forcing frequency, Hz.
        f: f64,
    },
}

impl Parameter {
    /// The forcing at parameter value `p` (Hz or m).
    pub fn excitation(&self, p: f64) -> Excitation {
        match *self {
            Parameter::Frequency { phi0 } => Excitation { phi0, f: p },
            Parameter::Amplitude { f } => Excitation { phi0: p, f },
        }
    }

    /// The value of the parameter in a forcing.
    pub fn value(&self, e: &Excitation) -> f64 {
        match self {
            Parameter::Frequency { .. } => e.f,
            Parameter::Amplitude { .. } => e.phi0,
        }
    }

    /// The forcing parameter it varies, for the map's derivatives.
    pub fn forcing_parameter(&self) -> ForcingParameter {
        match self {
            Parameter::Frequency { .. } => ForcingParameter::Frequency,
            Parameter::Amplitude { .. } => ForcingParameter::Amplitude,
        }
    }

    /// `f` or `phi0`, for errors and tables.
    pub fn name(&self) -> &'static str {
        match self {
            Parameter::Frequency { .. } => "f",
            Parameter::Amplitude { .. } => "phi0",
        }
    }
}

/// What to continue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuationSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// What varies.
    pub parameter: Parameter,
    /// The range of the parameter (Hz or m); the branch starts at the first end, on the
    /// orbit settled from rest, and ends when it leaves the range.
    pub range: (f64, f64),
    /// Period of the orbits, in forcing periods.
    pub period: usize,
    /// Where Newton's method looks for the first orbit (at the start of the range); `None`:
    /// the state settled from rest.
    pub start: Option<State>,
    /// Steps per forcing period; `None`: from the tangent stiffness of the orbits, raised
    /// where the branch stiffens.
    pub steps_per_period: Option<u32>,
    /// Most points on the branch.
    pub max_points: usize,
    /// Switch onto the period-doubled branch at the first period doubling.
    pub switch_at_period_doubling: bool,
}

impl ContinuationSpec {
    /// Checks the specification.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        let name = self.parameter.name();
        let (a, b) = self.range;
        for (end, v) in [("min", a), ("max", b)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(QcarError::invalid(
                    format!("{name}_{end}"),
                    v,
                    "finite and > 0",
                ));
            }
        }
        if a == b {
            return Err(QcarError::invalid(
                format!("{name}_max"),
                b,
                format!("!= {name}_min = {a}"),
            ));
        }
        // The slowest forcing's period must fit the RK4 step rule's bound (a subnormal
        // frequency asked for 2^32 steps a period, and their memory).
        let f_fast = crate::model::linear::fastest_mode_hz(&self.vehicle)?;
        let frequencies: Vec<(String, f64)> = match self.parameter {
            Parameter::Frequency { .. } => vec![("f_min".into(), a), ("f_max".into(), b)],
            Parameter::Amplitude { f } => vec![("f".into(), f)],
        };
        for (field, f) in frequencies {
            let n = crate::integrate::STEPS_PER_FAST_PERIOD * f_fast / f;
            if n.is_nan() || n > crate::integrate::MAX_STEPS_PER_PERIOD as f64 {
                return Err(QcarError::invalid(
                    field,
                    crate::error::number(f),
                    crate::integrate::slowest_forcing_text(f_fast),
                ));
            }
        }
        match self.parameter {
            Parameter::Frequency { phi0 } => {
                super::positive_amplitude("phi0", phi0)?;
                crate::model::linear::check_orbit_amplitude(&self.vehicle, "phi0", phi0)?;
                for (end, v) in [("min", a), ("max", b)] {
                    check_forcing_frequency(&self.vehicle, &format!("f_{end}"), v)?;
                }
            }
            Parameter::Amplitude { f } => {
                Excitation { phi0: 1.0, f }.validate()?;
                check_forcing_frequency(&self.vehicle, "f", f)?;
                for (end, v) in [("min", a), ("max", b)] {
                    super::positive_amplitude(&format!("phi0_{end}"), v)?;
                    crate::model::linear::check_orbit_amplitude(
                        &self.vehicle,
                        &format!("phi0_{end}"),
                        v,
                    )?;
                }
            }
        }
        if let Some(y) = &self.start {
            crate::model::linear::check_orbit_start(&self.vehicle, "y0", y)?;
        }
        if !(1..=32).contains(&self.period) {
            return Err(QcarError::invalid("period", self.period, ">= 1 and <= 32"));
        }
        if !(2..=100_000).contains(&self.max_points) {
            return Err(QcarError::invalid(
                "max_points",
                self.max_points,
                ">= 2 and <= 100000",
            ));
        }
        Ok(())
    }
}

/// One orbit of a branch.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchPoint {
    /// The forcing.
    pub excitation: Excitation,
    /// Period of the orbit, forcing periods.
    pub period: usize,
    /// Fixed point of `P^K`, m and m/s.
    pub fixed_point: State,
    /// Minima of the observables over the orbit.
    pub min: [f64; N_OBSERVABLES],
    /// Maxima.
    pub max: [f64; N_OBSERVABLES],
    /// Fraction of the orbit with `F_t > W` (airborne with unilateral contact).
    pub contact_lost_fraction: f64,
    /// Floquet multipliers, largest modulus first.
    pub multipliers: [Complex<f64>; 4],
    /// Steps per forcing period of the map.
    pub steps_per_period: u32,
}

impl BranchPoint {
    /// Largest multiplier modulus.
    pub fn max_abs_multiplier(&self) -> f64 {
        self.multipliers[0].norm()
    }

    /// Every multiplier inside the unit circle.
    pub fn is_stable(&self) -> bool {
        self.max_abs_multiplier() < 1.0
    }

    /// `(max - min)/2` of each observable.
    pub fn amplitudes(&self) -> [f64; N_OBSERVABLES] {
        std::array::from_fn(|c| 0.5 * (self.max[c] - self.min[c]))
    }
}

/// A bifurcation on a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventKind {
    /// A real multiplier through +1 where the branch turns back in the parameter: a
    /// saddle-node, an end of a hysteresis window.
    Fold,
    /// A real multiplier through +1 where the branch goes on: a branch point. The model is
    /// symmetric under `y -> -y` with a half-period shift, so its symmetric orbits lose
    /// stability to pairs of asymmetric ones here (a symmetry-breaking pitchfork).
    BranchPoint,
    /// A real multiplier through -1: a flip, the birth of a period-2K orbit.
    PeriodDoubling,
    /// A complex pair through the unit circle: a torus.
    NeimarkSacker,
}

impl EventKind {
    /// `fold`, `branch_point`, `period_doubling` or `neimark_sacker`.
    pub fn label(&self) -> &'static str {
        match self {
            EventKind::Fold => "fold",
            EventKind::BranchPoint => "branch_point",
            EventKind::PeriodDoubling => "period_doubling",
            EventKind::NeimarkSacker => "neimark_sacker",
        }
    }
}

/// A located bifurcation.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// What it is.
    pub kind: EventKind,
    /// The orbit there.
    pub point: BranchPoint,
    /// The branch points it lies between.
    pub after_point: usize,
    /// The same event with twice the steps per period: its parameter value, or `None` when
    /// the check did not converge.
    pub parameter_at_double_steps: Option<f64>,
}

impl Event {
    /// The relative change of the event's parameter when the steps per period double.
    pub fn relative_change_at_double_steps(&self, parameter: &Parameter) -> Option<f64> {
        let p = parameter.value(&self.point.excitation);
        self.parameter_at_double_steps.map(|q| (q - p).abs() / p)
    }
}

/// A continued branch and the bifurcations on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    /// What was continued.
    pub spec: ContinuationSpec,
    /// Its orbits, in the order of the continuation.
    pub points: Vec<BranchPoint>,
    /// Its bifurcations, in order.
    pub events: Vec<Event>,
    /// The period-doubled branch, when switched onto.
    pub doubled: Option<Box<Branch>>,
}

type Vec5 = SVector<f64, 5>;
type Mat5 = SMatrix<f64, 5, 5>;

/// The stroboscopic map `P^K` of the branch in scaled unknowns: `G(z, lambda) =
/// S P(S^-1 z) - z` with `S` the scales at `lambda`.
pub(super) struct ScaledMap {
    vehicle: VehicleParams,
    coeffs: Coefficients,
    parameter: Parameter,
    pub(super) period: u64,
    pub(super) table: ForcingTable,
    /// How the parameter derivatives are run.
    pub(super) derivatives: Derivatives,
}

/// How [`ScaledMap::evaluate_with_derivatives`] runs: both give the same values, bit for
/// bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Derivatives {
    /// The monodromy in one run, the state with the parameter derivatives in another,
    /// side by side: on idle cores it takes the monodromy's time (for a lone branch).
    Beside,
    /// One run carries the state, the monodromy and the derivatives: the least work, for
    /// callers that keep every core busy with other branches (a map's rows).
    Fused,
}

/// `G`, its Jacobian in `z` and the orbit's monodromy at one point.
pub(super) struct Evaluation {
    pub(super) g: State,
    pub(super) dg: Matrix,
    pub(super) monodromy: Matrix,
}

impl ScaledMap {
    /// The map of `vehicle`'s period-`period` orbits with `n` steps per period, whose
    /// one-parameter forms vary `parameter`.
    pub(super) fn with(
        vehicle: &VehicleParams,
        parameter: Parameter,
        n: u32,
        period: usize,
    ) -> Self {
        ScaledMap {
            vehicle: *vehicle,
            coeffs: Coefficients::from(vehicle),
            parameter,
            period: period as u64,
            table: ForcingTable::new(n),
            derivatives: Derivatives::Beside,
        }
    }

    fn new(spec: &ContinuationSpec, n: u32, period: usize) -> Self {
        Self::with(&spec.vehicle, spec.parameter, n, period)
    }

    fn excitation(&self, lambda: f64) -> Excitation {
        self.parameter.excitation(lambda.exp())
    }

    /// The scales `(phi0, phi0 w, phi0, phi0 w)` of a forcing.
    fn scales_at(e: &Excitation) -> State {
        let w = e.omega();
        [e.phi0, e.phi0 * w, e.phi0, e.phi0 * w]
    }

    pub(super) fn to_state_at(&self, z: &State, e: &Excitation) -> State {
        let s = Self::scales_at(e);
        std::array::from_fn(|c| z[c] * s[c])
    }

    pub(super) fn to_scaled_at(&self, y: &State, e: &Excitation) -> State {
        let s = Self::scales_at(e);
        std::array::from_fn(|c| y[c] / s[c])
    }

    fn to_scaled(&self, y: &State, lambda: f64) -> State {
        self.to_scaled_at(y, &self.excitation(lambda))
    }

    fn ran_away(e: &Excitation) -> QcarError {
        QcarError::Integration(format!(
            "the orbit ran away at f = {} Hz, phi0 = {} m",
            e.f, e.phi0
        ))
    }

    /// `G`, `dG/dz` and the monodromy at a forcing.
    pub(super) fn evaluate_at(&self, z: &State, e: &Excitation) -> Result<Evaluation> {
        let y = self.to_state_at(z, e);
        let member = Rk4Member::new(&self.vehicle, e, &self.table);
        let (p, m, status) = monodromy(&member, &y, self.period);
        if status != MemberStatus::Ok {
            return Err(Self::ran_away(e));
        }
        Ok(Self::scaled(z, e, &p, m))
    }

    /// The evaluation at `z` from the end state `p` and monodromy `m` of its run.
    fn scaled(z: &State, e: &Excitation, p: &State, m: Matrix) -> Evaluation {
        let s = Self::scales_at(e);
        let zp: State = std::array::from_fn(|c| p[c] / s[c]);
        let g = std::array::from_fn(|c| zp[c] - z[c]);
        let dg = std::array::from_fn(|r| {
            std::array::from_fn(|c| m[r][c] * s[c] / s[r] - if r == c { 1.0 } else { 0.0 })
        });
        Evaluation {
            g,
            dg,
            monodromy: m,
        }
    }

    fn evaluate(&self, z: &State, lambda: f64) -> Result<Evaluation> {
        self.evaluate_at(z, &self.excitation(lambda))
    }

    /// `G`, `dG/dz`, the monodromy and `dG/dq` for each logarithmic forcing parameter `q`
    /// of `parameters`, at a forcing: the derivatives of the discrete map itself (carried
    /// through the RK4 stages, in the monodromy's run or beside it, see [`Derivatives`]),
    /// with the scales' own dependence on `q`.
    pub(super) fn evaluate_with_derivatives<const P: usize>(
        &self,
        z: &State,
        e: &Excitation,
        parameters: &[ForcingParameter; P],
    ) -> Result<(Evaluation, [State; P])> {
        // d ln S / d q of the scales (phi0, phi0 w, phi0, phi0 w).
        let scale_rates = |q: ForcingParameter| match q {
            ForcingParameter::Frequency => [0.0, 1.0, 0.0, 1.0],
            ForcingParameter::Amplitude => [1.0; 4],
        };
        let y = self.to_state_at(z, e);
        let starts = std::array::from_fn(|k| {
            let r = scale_rates(parameters[k]);
            std::array::from_fn(|c| r[c] * y[c])
        });
        let member = Rk4Member::new(&self.vehicle, e, &self.table);
        let (p, m, dp, status) = match self.derivatives {
            Derivatives::Fused => {
                monodromy_with_parameters(&member, &y, self.period, starts, parameters)
            }
            Derivatives::Beside => {
                let ((p, m, status), (_, dp, _)) = rayon::join(
                    || monodromy(&member, &y, self.period),
                    || parameter_derivatives(&member, &y, self.period, starts, parameters),
                );
                (p, m, dp, status)
            }
        };
        if status != MemberStatus::Ok {
            return Err(Self::ran_away(e));
        }
        // G = S^-1 P(S z) - z: dG/dq = S^-1 (dP/dq - (d ln S/dq) P).
        let s = Self::scales_at(e);
        let dq = std::array::from_fn(|k| {
            let r = scale_rates(parameters[k]);
            std::array::from_fn(|c| (dp[k][c] - r[c] * p[c]) / s[c])
        });
        Ok((Self::scaled(z, e, &p, m), dq))
    }

    /// `G`, `dG/dz`, the monodromy and `dG/dlambda` at `lambda`.
    fn evaluate_with_parameter_derivative(
        &self,
        z: &State,
        lambda: f64,
    ) -> Result<(Evaluation, State)> {
        let (e, [gl]) = self.evaluate_with_derivatives(
            z,
            &self.excitation(lambda),
            &[self.parameter.forcing_parameter()],
        )?;
        Ok((e, gl))
    }

    /// A branch point from a converged `z` at a forcing.
    pub(super) fn point_at(&self, z: &State, e: &Excitation, monodromy: &Matrix) -> BranchPoint {
        let y = self.to_state_at(z, e);
        let member = Rk4Member::new(&self.vehicle, e, &self.table);
        let (x, contact_lost_fraction) = orbit_extremes(&member, &self.coeffs, &y, self.period);
        BranchPoint {
            excitation: *e,
            period: self.period as usize,
            fixed_point: y,
            min: x.min,
            max: x.max,
            contact_lost_fraction,
            multipliers: multipliers(monodromy),
            steps_per_period: self.table.steps_per_period(),
        }
    }

    fn point(&self, z: &State, lambda: f64, monodromy: &Matrix) -> BranchPoint {
        self.point_at(z, &self.excitation(lambda), monodromy)
    }
}

/// The augmented Jacobian `[[dG/dz, dG/dlambda], [t^T]]`.
fn augmented(dg: &Matrix, gl: &State, t: &Vec5) -> Mat5 {
    Mat5::from_fn(|r, c| match (r, c) {
        (4, c) => t[c],
        (r, 4) => gl[r],
        (r, c) => dg[r][c],
    })
}

/// The unit tangent of the branch at a point, oriented along `previous`.
fn tangent(dg: &Matrix, gl: &State, previous: &Vec5) -> Result<Vec5> {
    let a = augmented(dg, gl, previous);
    let mut rhs = Vec5::zeros();
    rhs[4] = 1.0;
    let t = a
        .lu()
        .solve(&rhs)
        .ok_or_else(|| QcarError::Integration("the branch's tangent is not unique".into()))?;
    let t = t / t.norm();
    Ok(if t.dot(previous) < 0.0 { -t } else { t })
}

/// A converged point of the branch.
#[derive(Clone)]
struct Converged {
    u: Vec5,
    t: Vec5,
    monodromy: Matrix,
    iterations: usize,
}

/// Relative size of `G` at which the corrector stops.
const CORRECTOR_TOLERANCE: f64 = 1e-11;

/// Newton's method on `G(z, lambda) = 0`, `t . (u - predicted) = 0` from `predicted`.
fn correct(map: &ScaledMap, predicted: &Vec5, t: &Vec5) -> Result<Converged> {
    let mut u = *predicted;
    for iteration in 0..10 {
        let z: State = [u[0], u[1], u[2], u[3]];
        let (e, gl) = map.evaluate_with_parameter_derivative(&z, u[4])?;
        let size = state_norm(&z).max(1e-3);
        if state_norm(&e.g) <= CORRECTOR_TOLERANCE * size {
            let t_new = tangent(&e.dg, &gl, t)?;
            return Ok(Converged {
                u,
                t: t_new,
                monodromy: e.monodromy,
                iterations: iteration,
            });
        }
        let a = augmented(&e.dg, &gl, t);
        let mut rhs = Vec5::zeros();
        for c in 0..4 {
            rhs[c] = -e.g[c];
        }
        rhs[4] = -t.dot(&(u - predicted));
        let du = a
            .lu()
            .solve(&rhs)
            .ok_or_else(|| QcarError::Integration("the corrector's matrix is singular".into()))?;
        u += du;
        if !u.iter().all(|v| v.is_finite()) {
            break;
        }
    }
    Err(QcarError::Integration(
        "the corrector did not converge".into(),
    ))
}

/// Test functions whose sign changes mark the events: `det(DP - I)`, `det(DP + I)` and
/// the product of `|mu|^2 - 1` over complex pairs (with their number, so that a pair
/// that turns real is not taken for a crossing).
pub(super) fn test_functions(m: &Matrix) -> ([f64; 3], usize) {
    let a = Matrix4::from_fn(|r, c| m[r][c]);
    let fold = (a - Matrix4::identity()).determinant();
    let flip = (a + Matrix4::identity()).determinant();
    let mu = multipliers(m);
    let mut ns = 1.0;
    let mut pairs = 0;
    for w in mu.iter().filter(|w| w.im > 1e-9 * w.norm().max(1e-300)) {
        ns *= w.norm_sqr() - 1.0;
        pairs += 1;
    }
    ([fold, flip, ns], pairs)
}

/// Steps of the continuation, in the scaled arclength.
const DS_INITIAL: f64 = 0.05;
const DS_MIN: f64 = 1e-6;
const DS_MAX: f64 = 0.4;

/// The tangent's turn per step the step control aims at, rad (so that a branch is drawn
/// smoothly and its bends are taken without rejected steps).
const TURN_PER_STEP: f64 = 0.05;

/// The next arclength step after one of `ds` whose tangent turned by `acos(cos_turn)` and
/// whose corrector took `iterations`: the step follows the turn (a target of
/// [`TURN_PER_STEP`], changing by at most a factor of 2), grows only where Newton took
/// `quick` iterations or fewer, and shrinks where it took more than `quick + 2`.
pub(super) fn next_step(ds: f64, cos_turn: f64, iterations: usize, quick: usize, max: f64) -> f64 {
    let angle = cos_turn.clamp(-1.0, 1.0).acos();
    let by_angle = (TURN_PER_STEP / angle.max(1e-12)).clamp(0.5, 2.0);
    let by_iterations = if iterations <= quick {
        2.0
    } else if iterations <= quick + 2 {
        1.3
    } else {
        0.6
    };
    (ds * by_angle.min(by_iterations)).min(max)
}

/// The arclength weights at `u` (scaled state, then parameters): `1 / max(1, |z|)` for
/// the four state components, so that their relative change counts and not their
/// absolute one, and 1 for the logarithmic parameters.
pub(super) fn arclength_weights<const D: usize>(u: &SVector<f64, D>) -> SVector<f64, D> {
    let z = (0..4).map(|i| u[i] * u[i]).sum::<f64>().sqrt();
    let wz = 1.0 / z.max(1.0);
    SVector::from_fn(|i, _| if i < 4 { wz } else { 1.0 })
}

/// The cosine of the angle between two tangents in the norm weighted by `w`.
pub(super) fn unit_dot<const D: usize>(
    a: &SVector<f64, D>,
    b: &SVector<f64, D>,
    w: &SVector<f64, D>,
) -> f64 {
    let (a, b) = (a.component_mul(w), b.component_mul(w));
    a.dot(&b) / (a.norm() * b.norm()).max(1e-300)
}

/// Continues the branch of `spec`.
pub fn continue_branch(spec: &ContinuationSpec) -> Result<Branch> {
    continue_start(spec, ALONE)
}

/// The points of the branch of `spec` as starting states for integrations that settle
/// them (a map's seeds): at [`SEED_RESOLUTION`] where `spec` gives no steps per period
/// (cheaper, the orbits a little less exact: within 1e-4 of the studies' resolution's
/// away from folds, tested), without events and without switching at a period doubling,
/// in the least work rather than the least time on idle cores.
pub fn continue_seeds(spec: &ContinuationSpec) -> Result<Branch> {
    continue_start(spec, SEEDS)
}

/// How a continuation runs: whether it locates its events, how its map's parameter
/// derivatives are run, and how finely its orbits are resolved (where the steps per
/// period are not given).
#[derive(Clone, Copy)]
struct Mode {
    locate_events: bool,
    derivatives: Derivatives,
    resolution: Resolution,
}

/// A branch continued on its own, with its events.
const ALONE: Mode = Mode {
    locate_events: true,
    derivatives: Derivatives::Beside,
    resolution: FULL_RESOLUTION,
};

/// The time resolution of seeds: half the studies' steps per fastest tangent period and
/// at least 100 per forcing period instead of 400. On the case study's branch at 1 m the
/// orbits lie within 5e-5 of the full resolution's, except within a few 1e-4 of a fold
/// (which the resolution shifts a little).
pub const SEED_RESOLUTION: Resolution = Resolution {
    per_fast_period: 30.0,
    min_per_period: 100,
};

/// Seeds: one of many branches continued at once, its points only.
const SEEDS: Mode = Mode {
    locate_events: false,
    derivatives: Derivatives::Fused,
    resolution: SEED_RESOLUTION,
};

fn continue_start(spec: &ContinuationSpec, mode: Mode) -> Result<Branch> {
    spec.validate()?;
    let (p_start, p_end) = spec.range;
    let start = find_orbit(&OrbitSpec {
        vehicle: spec.vehicle,
        excitation: spec.parameter.excitation(p_start),
        period: spec.period,
        y0: spec.start,
        steps_per_period: spec.steps_per_period,
    })?;
    continue_from(
        spec,
        (spec.period, mode),
        start.fixed_point,
        (p_start, p_end),
        start.steps_per_period,
    )
}

/// Steps per period a point needs (its tangent stiffness), for the branch's map.
pub(super) fn needed_steps(spec: &ContinuationSpec, point: &BranchPoint) -> Result<u32> {
    needed_steps_at(spec, point, FULL_RESOLUTION)
}

/// [`needed_steps`] at resolution `resolution`.
fn needed_steps_at(
    spec: &ContinuationSpec,
    point: &BranchPoint,
    resolution: Resolution,
) -> Result<u32> {
    let d = point.max[2].abs().max(point.min[2].abs());
    let e = crate::model::linear::tyre_deflection_for_force(
        &spec.vehicle,
        point.max[3].abs().max(point.min[3].abs()),
    );
    tangent_steps_at(&spec.vehicle, point.excitation.f, (d, e), resolution)
}

fn continue_from(
    spec: &ContinuationSpec,
    (period, mode): (usize, Mode),
    y0: State,
    (p_start, p_end): (f64, f64),
    first_n: u32,
) -> Result<Branch> {
    let (l_start, l_end) = (p_start.ln(), p_end.ln());
    let up = l_end > l_start;
    let inside = |l: f64| if up { l <= l_end } else { l >= l_end };
    // On a frequency branch the steps the lowest frequency needs serve the whole branch.
    let mut n = match (spec.steps_per_period, spec.parameter) {
        (Some(n), _) => n,
        (None, Parameter::Frequency { .. }) => {
            let low = p_start.min(p_end);
            first_n.max((first_n as f64 * p_start / low).ceil() as u32)
        }
        (None, Parameter::Amplitude { .. }) => first_n,
    };
    let mut map = ScaledMap::new(spec, n, period);
    map.derivatives = mode.derivatives;
    let z0 = map.to_scaled(&y0, l_start);
    let mut t = Vec5::zeros();
    t[4] = if up { 1.0 } else { -1.0 };
    let u = Vec5::from_fn(|i, _| if i < 4 { z0[i] } else { l_start });
    // The start: correct at fixed lambda (the tangent (0, 0, 0, 0, +-1) pins it).
    let mut here = correct(&map, &u, &t)?;
    let mut points = vec![map.point(
        &[here.u[0], here.u[1], here.u[2], here.u[3]],
        here.u[4],
        &here.monodromy,
    )];
    let mut events = Vec::new();
    let mut ds = DS_INITIAL;
    let (mut tests, mut pairs) = test_functions(&here.monodromy);
    while points.len() < spec.max_points {
        crate::error::check_interrupt()?;
        // The arclength weighs the scaled state by its own size: where the orbits grow to
        // a hundred times phi0, their change would otherwise swamp that of the parameter
        // and keep the steps tiny in it (at 2 m, 4000 points on the upper branch).
        let w = arclength_weights(&here.u);
        let weighted = |v: &Vec5| v.component_mul(&w).norm();
        let dir = here.t / weighted(&here.t);
        let row = dir.component_mul(&w).component_mul(&w);
        let next = match correct(&map, &(here.u + dir * ds), &row) {
            // Not too far, and not around a sharp bend (the tangent turns by < 18 deg).
            Ok(c)
                if weighted(&(c.u - here.u)) <= 3.0 * ds && unit_dot(&c.t, &here.t, &w) > 0.95 =>
            {
                c
            }
            _ => {
                ds *= 0.5;
                if ds < DS_MIN {
                    break;
                }
                continue;
            }
        };
        let (next_tests, next_pairs) = test_functions(&next.monodromy);
        let leaving = !inside(next.u[4]);
        // Events between here and next, located on the branch.
        for (k, kind) in [
            (0, EventKind::Fold),
            (1, EventKind::PeriodDoubling),
            (2, EventKind::NeimarkSacker),
        ] {
            let crossed = tests[k].signum() != next_tests[k].signum();
            if !mode.locate_events
                || !crossed
                || (kind == EventKind::NeimarkSacker && pairs != next_pairs)
            {
                continue;
            }
            // A multiplier through +1 is a fold only where the branch turns back.
            let kind = if kind == EventKind::Fold && here.t[4].signum() == next.t[4].signum() {
                EventKind::BranchPoint
            } else {
                kind
            };
            if let Ok(event) = locate(
                &map,
                spec,
                (&here, &dir, &row),
                ds,
                k,
                kind,
                points.len() - 1,
            ) && inside(lambda_of(spec, &event.point))
            {
                events.push(event);
            }
        }
        if leaving {
            // The last point exactly at the end of the range.
            let along = (l_end - here.u[4]) / here.t[4];
            let mut pin = Vec5::zeros();
            pin[4] = 1.0;
            let mut guess = here.u + here.t * along;
            guess[4] = l_end;
            if along.is_finite()
                && let Ok(end) = correct(&map, &guess, &pin)
            {
                points.push(map.point(
                    &[end.u[0], end.u[1], end.u[2], end.u[3]],
                    end.u[4],
                    &end.monodromy,
                ));
            }
            break;
        }
        let point = map.point(
            &[next.u[0], next.u[1], next.u[2], next.u[3]],
            next.u[4],
            &next.monodromy,
        );
        // Where the branch stiffens, more steps per period (and fewer where it relaxes
        // again): the point again with them.
        if spec.steps_per_period.is_none() {
            let needed = needed_steps_at(spec, &point, mode.resolution)?;
            let wanted = (needed as f64 * 1.25).ceil() as u32;
            if needed > n || wanted < n / 2 {
                n = wanted;
                map = ScaledMap::new(spec, n, period);
                map.derivatives = mode.derivatives;
                here = correct(&map, &next.u, &next.t)?;
                (tests, pairs) = test_functions(&here.monodromy);
                points.push(map.point(
                    &[here.u[0], here.u[1], here.u[2], here.u[3]],
                    here.u[4],
                    &here.monodromy,
                ));
                continue;
            }
        }
        ds = next_step(
            ds,
            unit_dot(&next.t, &here.t, &w),
            next.iterations,
            2,
            DS_MAX,
        );
        here = next;
        (tests, pairs) = (next_tests, next_pairs);
        points.push(point);
    }
    let mut branch = Branch {
        spec: *spec,
        points,
        events,
        doubled: None,
    };
    if spec.switch_at_period_doubling
        && mode.locate_events
        && let Some(pd) = branch
            .events
            .iter()
            .find(|e| e.kind == EventKind::PeriodDoubling)
    {
        branch.doubled = switch_branch(spec, pd, p_end, n).ok().map(Box::new);
    }
    Ok(branch)
}

/// The branch parameter `lambda` of a point.
fn lambda_of(spec: &ContinuationSpec, p: &BranchPoint) -> f64 {
    spec.parameter.value(&p.excitation).ln()
}

/// Locates the zero of test function `k` between `here` and the point `ds` further on,
/// by regula falsi on the step (each trial a corrected point of the branch), to 1e-10 in
/// the parameter; then checks it with twice the steps per period.
fn locate(
    map: &ScaledMap,
    spec: &ContinuationSpec,
    (here, dir, row): (&Converged, &Vec5, &Vec5),
    ds: f64,
    k: usize,
    kind: EventKind,
    after_point: usize,
) -> Result<Event> {
    let at = |s: f64| -> Result<(Converged, f64)> {
        let c = correct(map, &(here.u + dir * s), row)?;
        let value = test_functions(&c.monodromy).0[k];
        Ok((c, value))
    };
    let (mut a, mut fa) = (0.0, test_functions(&here.monodromy).0[k]);
    let (mut b, mut fb) = (ds, at(ds)?.1);
    let mut best = here.clone();
    let mut side = 0;
    for _ in 0..60 {
        // Illinois: regula falsi that halves a stale end's value.
        let s = (a * fb - b * fa) / (fb - fa);
        let s = if s.is_finite() && s > a.min(b) && s < a.max(b) {
            s
        } else {
            0.5 * (a + b)
        };
        let (c, fs) = at(s)?;
        let moved = (c.u[4] - best.u[4]).abs();
        best = c;
        if fs.signum() == fa.signum() {
            (a, fa) = (s, fs);
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            (b, fb) = (s, fs);
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
        // The parameter to 1e-11 (relative, lambda being a logarithm), or an exact zero.
        if moved <= 1e-11 || fs == 0.0 || (b - a).abs() <= 1e-14 {
            break;
        }
    }
    let point = map.point(
        &[best.u[0], best.u[1], best.u[2], best.u[3]],
        best.u[4],
        &best.monodromy,
    );
    let doubled = check_with_double_steps(map, spec, &best, k).ok();
    Ok(Event {
        kind,
        point,
        after_point,
        parameter_at_double_steps: doubled,
    })
}

/// The event again with twice the steps per period: Newton on `G = 0` and the test
/// function `= 0` together in `(z, lambda)`, from the event found (the test function's
/// gradient by differences); returns the parameter value.
fn check_with_double_steps(
    map: &ScaledMap,
    spec: &ContinuationSpec,
    event: &Converged,
    k: usize,
) -> Result<f64> {
    let fine = ScaledMap::new(spec, 2 * map.table.steps_per_period(), map.period as usize);
    let mut u = event.u;
    let psi = |u: &Vec5| -> Result<f64> {
        let e = fine.evaluate(&[u[0], u[1], u[2], u[3]], u[4])?;
        Ok(test_functions(&e.monodromy).0[k])
    };
    for _ in 0..12 {
        let z: State = [u[0], u[1], u[2], u[3]];
        let (e, gl) = fine.evaluate_with_parameter_derivative(&z, u[4])?;
        let value = test_functions(&e.monodromy).0[k];
        let mut grad = Vec5::zeros();
        for c in 0..5 {
            let h = 1e-6 * u[c].abs().max(1e-3);
            let mut up = u;
            up[c] += h;
            grad[c] = (psi(&up)? - value) / h;
        }
        let a = Mat5::from_fn(|r, c| match (r, c) {
            (4, c) => grad[c],
            (r, 4) => gl[r],
            (r, c) => e.dg[r][c],
        });
        let mut rhs = Vec5::zeros();
        for c in 0..4 {
            rhs[c] = -e.g[c];
        }
        rhs[4] = -value;
        let du = a
            .lu()
            .solve(&rhs)
            .ok_or_else(|| QcarError::Integration("singular event system".into()))?;
        u += du;
        if du[4].abs() <= 1e-12 && du.norm() <= 1e-10 * u.norm() {
            return Ok(u[4].exp());
        }
    }
    Err(QcarError::Integration(
        "the event did not converge with twice the steps".into(),
    ))
}

/// From a period doubling onto the period-2K branch: Newton on `P^2K` from the event's
/// orbit pushed along the eigenvector of the multiplier near -1, on the side where the
/// new orbit exists, then its continuation to the end of the range.
fn switch_branch(spec: &ContinuationSpec, pd: &Event, p_end: f64, n: u32) -> Result<Branch> {
    let k = pd.point.period;
    let exc = pd.point.excitation;
    let table = ForcingTable::new(n);
    let member = Rk4Member::new(&spec.vehicle, &exc, &table);
    let (_, m, _) = monodromy(&member, &pd.point.fixed_point, k as u64);
    let a = Matrix4::from_fn(|r, c| m[r][c]);
    // The eigenvector of the multiplier nearest -1: the null vector of DP + I.
    let svd = (a + Matrix4::identity()).svd(true, true);
    let v_t = svd
        .v_t
        .ok_or_else(|| QcarError::Internal("no SVD of DP + I".into()))?;
    let (i_min, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .ok_or_else(|| QcarError::Internal("no singular values".into()))?;
    let v: State = std::array::from_fn(|c| v_t[(i_min, c)]);
    let y = pd.point.fixed_point;
    let size = state_norm(&y).max(1e-6);
    let p0 = spec.parameter.value(&exc);
    for (dp, eps) in [(1e-3, 1e-2), (-1e-3, 1e-2), (1e-2, 3e-2), (-1e-2, 3e-2)] {
        let p = p0 * (1.0 + dp);
        let trial_exc = spec.parameter.excitation(p);
        let trial_member = Rk4Member::new(&spec.vehicle, &trial_exc, &table);
        let start: State = std::array::from_fn(|c| y[c] + eps * size * v[c]);
        if let Ok((y2, _, _, _)) = newton(&trial_member, &start, 2 * k as u64, 1e-11, 40) {
            // A new orbit, not the period-K one taken twice.
            let mut once = y2;
            trial_member.run(&mut once, k as u64, &mut ());
            let apart: f64 = state_norm(&std::array::from_fn(|c| once[c] - y2[c])) / size;
            if apart > 1e-4 {
                let doubled = ContinuationSpec {
                    switch_at_period_doubling: false,
                    period: 2 * k,
                    start: Some(y2),
                    ..*spec
                };
                return continue_from(&doubled, (2 * k, ALONE), y2, (p, p_end), n);
            }
        }
    }
    Err(QcarError::Integration(
        "no period-doubled orbit found next to the period doubling".into(),
    ))
}
