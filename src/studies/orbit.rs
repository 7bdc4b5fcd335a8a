//! Periodic orbits and their stability: Newton's method on `P^K(y) - y = 0` with the
//! exact Jacobian of the discrete stroboscopic map (`integrate::tangent`), and the
//! Floquet multipliers of the converged orbit, with the Liouville check
//! `det DP = exp(trace(J) K T)`.

use nalgebra::{Complex, Matrix4, Vector4};

use crate::analysis::Extrema;
use crate::error::{QcarError, Result};
use crate::integrate::tangent::{IDENTITY, monodromy};
use crate::integrate::with_avx2;
use crate::integrate::{
    DEFAULT_MIN_STEPS_PER_PERIOD, ForcingTable, MAX_STEPS_PER_PERIOD, MemberStatus, Observer,
    Rk4Member, STEPS_PER_FAST_PERIOD,
};
use crate::model::{
    Coefficients, Excitation, Matrix, N_OBSERVABLES, State, VehicleParams, linear, state_norm,
};

use super::table::{ColumnValues, STATE_COLUMNS, Table, amplitude_columns};

pub use crate::analysis::floquet::multipliers;

/// What orbit to look for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The forcing.
    pub excitation: Excitation,
    /// The period `K`, in forcing periods.
    pub period: usize,
    /// Where Newton starts; `None`: the state settled by integrating from rest.
    pub y0: Option<State>,
    /// Steps per forcing period; `None`: from the tangent stiffness of the settled orbit
    /// ([`tangent_steps`]).
    pub steps_per_period: Option<u32>,
}

/// The largest `|z|` of classical RK4's stability region in the left half-plane (on the
/// ray at about 100 degrees; 2.83 on the imaginary axis, 2.79 on the real one): a linear
/// mode with `|lambda| h` beyond it grows whatever the orbit, so fewer steps per period
/// than `|lambda| T / 2.96` surely run away.
pub const RK4_STABILITY_LIMIT: f64 = 2.96;

/// The fewest steps per forcing period at `f` (Hz) with which RK4 can be stable on the
/// vehicle's linear modes: `ceil(max |lambda| / (2.96 f))`. A necessary bound only: the
/// cubic springs stiffen with the deflection, and an accurate orbit needs many more
/// ([`tangent_steps`]).
pub fn min_stable_steps(vehicle: &VehicleParams, f: f64) -> Result<u32> {
    let fastest = linear::modes(vehicle)?
        .iter()
        .map(|m| m.eigenvalue.norm())
        .fold(0.0, f64::max);
    let n = (fastest / (RK4_STABILITY_LIMIT * f)).ceil();
    Ok(if n.is_finite() {
        n.clamp(1.0, u32::MAX as f64) as u32
    } else {
        u32::MAX
    })
}

/// Checks steps per period a user gave against [`min_stable_steps`] at the slowest
/// forcing `f` (Hz) they serve.
pub fn check_steps_per_period(vehicle: &VehicleParams, n: Option<u32>, f: f64) -> Result<()> {
    let Some(n) = n else {
        return Ok(());
    };
    let least = min_stable_steps(vehicle, f)?;
    if n < least {
        let fastest = linear::fastest_mode_hz(vehicle)?;
        return Err(QcarError::invalid(
            "steps_per_period",
            n,
            format!(
                ">= {least} for forcing at {} Hz: with fewer, RK4 is unstable on the vehicle's fastest linear mode ({fastest:.3} Hz) and the orbit runs away; the stiffening springs need more still (leave it out to follow them)",
                crate::error::number(f)
            ),
        ));
    }
    Ok(())
}

impl OrbitSpec {
    /// Checks the specification.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        self.excitation.validate()?;
        crate::model::linear::check_forcing_frequency(&self.vehicle, "f", self.excitation.f)?;
        check_steps_per_period(&self.vehicle, self.steps_per_period, self.excitation.f)?;
        crate::model::linear::check_orbit_amplitude(&self.vehicle, "phi0", self.excitation.phi0)?;
        if !(1..=64).contains(&self.period) {
            return Err(QcarError::invalid("period", self.period, ">= 1 and <= 64"));
        }
        if let Some(y) = self.y0
            && !y.iter().all(|v| v.is_finite())
        {
            return Err(QcarError::invalid(
                "y0",
                format!("{y:?}"),
                "four finite numbers x1,v1,x2,v2 (m, m/s)",
            ));
        }
        if let Some(y) = &self.y0 {
            crate::model::linear::check_orbit_start(&self.vehicle, "y0", y)?;
        }
        Ok(())
    }
}

/// The smallest tolerance of a neutral multiplier, `| max |mu| - 1 |`.
pub const NEUTRAL_FLOOR: f64 = 1e-9;

/// Where an orbit's largest multiplier lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stability {
    /// Inside the unit circle: nearby motion returns to the orbit.
    Stable,
    /// Outside it.
    Unstable,
    /// On it, within the integration's error: neither decays nor grows.
    Neutral,
}

/// A periodic orbit found by Newton's method, and its stability.
#[derive(Debug, Clone, PartialEq)]
pub struct Orbit {
    /// The forcing.
    pub excitation: Excitation,
    /// Its period, in forcing periods.
    pub period: usize,
    /// RK4 steps per forcing period of the map it is a fixed point of.
    pub steps_per_period: u32,
    /// The fixed point of `P^K`: the state at phase 0, m and m/s.
    pub fixed_point: State,
    /// The monodromy `D(P^K)` at the fixed point.
    pub monodromy: Matrix,
    /// Its eigenvalues, the Floquet multipliers, largest modulus first.
    pub multipliers: [Complex<f64>; 4],
    /// `det DP`.
    pub det_monodromy: f64,
    /// What Liouville's formula says it must be: `exp(-(bs/M + (bs + bt)/m) K T)`; with
    /// unilateral contact the tyre damping counts only while in contact
    /// (`Coefficients::mean_jacobian_trace`).
    pub liouville: f64,
    /// Fraction of the orbit's samples with `F_t > W` (airborne with unilateral contact).
    pub contact_lost_fraction: f64,
    /// `max F_t / W - 1` over the orbit (see [`OrbitSamples::lift_off_margin`]).
    pub lift_off_margin: f64,
    /// `|P^K(y) - y|` at the fixed point, relative to `|y|` (m and m/s together).
    pub residual: f64,
    /// Newton iterations taken.
    pub iterations: usize,
    /// Minima of x1, x2, travel, tyre force, body acceleration over the orbit.
    pub min: [f64; N_OBSERVABLES],
    /// Maxima of the same.
    pub max: [f64; N_OBSERVABLES],
}

impl Orbit {
    /// The largest multiplier modulus.
    pub fn max_abs_multiplier(&self) -> f64 {
        self.multipliers[0].norm()
    }

    /// Asymptotically stable: every multiplier inside the unit circle.
    pub fn is_stable(&self) -> bool {
        self.max_abs_multiplier() < 1.0
    }

    /// How far from 1 `max |mu|` must lie for its side of the unit circle to be known:
    /// the relative error of `det DP` against Liouville's formula (the integration's own
    /// error in the multipliers' moduli, measured), at least [`NEUTRAL_FLOOR`].
    pub fn neutral_tolerance(&self) -> f64 {
        let measured = (self.det_monodromy / self.liouville - 1.0).abs();
        if measured.is_finite() {
            measured.max(NEUTRAL_FLOOR)
        } else {
            NEUTRAL_FLOOR
        }
    }

    /// Stable, unstable, or neutral where `max |mu|` lies within
    /// [`Orbit::neutral_tolerance`] of 1 (an undamped vehicle conserves volume in phase
    /// space: its multipliers cannot all lie inside the circle, and RK4's own damping
    /// would otherwise call it stable).
    pub fn stability(&self) -> Stability {
        let mu = self.max_abs_multiplier();
        if (mu - 1.0).abs() <= self.neutral_tolerance() {
            Stability::Neutral
        } else if mu < 1.0 {
            Stability::Stable
        } else {
            Stability::Unstable
        }
    }

    /// `(max - min)/2` of each observable over the orbit.
    pub fn amplitudes(&self) -> [f64; N_OBSERVABLES] {
        std::array::from_fn(|c| 0.5 * (self.max[c] - self.min[c]))
    }

    /// The orbit as a one-row table, `qcar orbit --out`'s: the forcing, the fixed point,
    /// the amplitudes, whether it is stable, the four multipliers (real and imaginary
    /// parts), `det DP`, the Newton residual and the contact figures.
    pub fn table(&self) -> Table {
        let one = |v: f64| ColumnValues::Float(vec![v]);
        let mut t = Table::new()
            .with("f_hz", one(self.excitation.f))
            .with("phi0_m", one(self.excitation.phi0))
            .with("period", ColumnValues::Int(vec![self.period as i64]));
        for (name, v) in STATE_COLUMNS.iter().zip(self.fixed_point) {
            t = t.with(*name, one(v));
        }
        for (name, v) in amplitude_columns().into_iter().zip(self.amplitudes()) {
            t = t.with(name, one(v));
        }
        t = t.with("stable", ColumnValues::Bool(vec![self.is_stable()]));
        for (k, m) in self.multipliers.iter().enumerate() {
            t = t
                .with(format!("mu{}_re", k + 1), one(m.re))
                .with(format!("mu{}_im", k + 1), one(m.im));
        }
        t.with("det_monodromy", one(self.det_monodromy))
            .with("residual", one(self.residual))
            .with("contact_lost_fraction", one(self.contact_lost_fraction))
            .with("lift_off_margin", one(self.lift_off_margin))
    }
}

fn det(m: &Matrix) -> f64 {
    Matrix4::from_fn(|r, c| m[r][c]).determinant()
}

/// Steps per forcing period for an orbit whose suspension and tyre deflections reach `d`
/// and `e` (m): `max(400, ceil(60 f_fast / f))` with `f_fast` the fastest mode of the
/// tangent stiffnesses there, which at large amplitude is well above the linear one.
pub fn tangent_steps(vehicle: &VehicleParams, f: f64, d: f64, e: f64) -> Result<u32> {
    tangent_steps_at(vehicle, f, (d, e), FULL_RESOLUTION)
}

/// How finely an orbit is resolved in time: RK4 steps per period of the fastest tangent
/// mode, and the fewest steps per forcing period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resolution {
    /// Steps per period of the fastest tangent mode.
    pub per_fast_period: f64,
    /// Fewest steps per forcing period.
    pub min_per_period: u32,
}

/// The studies' resolution, [`tangent_steps`]'s: 60 steps per fastest period, at least 400
/// per forcing period (for extremes sampled to 3e-5 before their refinement).
pub const FULL_RESOLUTION: Resolution = Resolution {
    per_fast_period: STEPS_PER_FAST_PERIOD,
    min_per_period: DEFAULT_MIN_STEPS_PER_PERIOD,
};

/// [`tangent_steps`] at resolution `resolution`, for deflections `(d, e)` (m).
pub fn tangent_steps_at(
    vehicle: &VehicleParams,
    f: f64,
    (d, e): (f64, f64),
    resolution: Resolution,
) -> Result<u32> {
    let f_fast = linear::fastest_tangent_mode_hz(vehicle, d, e)?;
    let n = (resolution.per_fast_period * f_fast / f).ceil();
    if !(n.is_finite() && n <= MAX_STEPS_PER_PERIOD as f64) {
        return Err(QcarError::invalid(
            "f",
            f,
            format!("a frequency whose period takes at most {MAX_STEPS_PER_PERIOD} RK4 steps"),
        ));
    }
    Ok((n as u32).max(resolution.min_per_period))
}

/// What [`orbit_extremes`] measures along an orbit.
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitSamples {
    /// Extremes of the observables.
    pub extrema: Extrema,
    /// Fraction of the samples with the tyre force over the wheel load (`F_t > W`, see
    /// `Forces::contact_lost`).
    pub contact_lost_fraction: f64,
    /// `max F_t / W - 1` over the orbit, with `F_t` the tyre force before any clamp and
    /// its peak read off the parabola through the largest sample and its neighbours
    /// (so that it varies smoothly along a branch, not in steps of a sample): negative
    /// while the tyre stays on the road throughout, zero where the orbit grazes the
    /// lift-off switch, positive where the wheel leaves the road (or, with smooth contact,
    /// a real tyre would).
    pub lift_off_margin: f64,
}

/// The peak of a periodic series, from the parabola through its largest sample and that
/// sample's two neighbours (cyclically): within O(h^3) of the true peak, against O(h^2)
/// for the largest sample itself. Fed one sample at a time, it keeps no series: the
/// largest sample (the last of equal ones, as `total_cmp` orders them), where it lies, its
/// left neighbour, and its right one once seen.
#[derive(Debug, Clone, Copy, Default)]
struct PeriodicPeak {
    samples: usize,
    first: f64,
    last: f64,
    best: f64,
    best_at: usize,
    left: f64,
    right: Option<f64>,
}

impl PeriodicPeak {
    #[inline(always)]
    fn push(&mut self, x: f64) {
        if self.samples == 0 {
            (self.first, self.best, self.best_at) = (x, x, 0);
        } else if x.total_cmp(&self.best).is_ge() {
            (self.best, self.best_at, self.left, self.right) = (x, self.samples, self.last, None);
        } else if self.right.is_none() {
            self.right = Some(x);
        }
        self.last = x;
        self.samples += 1;
    }

    /// The parabola's vertex (NaN without samples).
    fn value(&self) -> f64 {
        if self.samples == 0 {
            return f64::NAN;
        }
        // Cyclically: a largest first sample has the last to its left, a largest last one
        // the first to its right.
        let l = if self.best_at == 0 {
            self.last
        } else {
            self.left
        };
        let (c, r) = (self.best, self.right.unwrap_or(self.first));
        let curvature = l - 2.0 * c + r;
        if self.samples < 3 || curvature >= 0.0 || !curvature.is_finite() {
            return c;
        }
        c - (r - l) * (r - l) / (8.0 * curvature)
    }
}

with_avx2! {
    /// The extremes of the observables over `periods` periods from `y` (the step's starting
    /// states, as the ensemble engines sample them), the fraction of those samples with
    /// the tyre force over the wheel load, and the margin to lift-off ([`OrbitSamples`]).
    pub fn orbit_extremes(
        member: &Rk4Member<'_>,
        coeffs: &Coefficients,
        y: &State,
        periods: u64,
    ) -> OrbitSamples {
        struct Sampler<'a> {
            coeffs: &'a Coefficients,
            extrema: Extrema,
            lost: u64,
            free_tyre_force: PeriodicPeak,
            last: u64,
        }
        impl Sampler<'_> {
            #[inline(always)]
            fn push(&mut self, y: &State, phi: f64, phid: f64) {
                let f = self.coeffs.forces(y, phi, phid);
                self.extrema
                    .push(&[y[0], y[2], f.travel, f.tyre_force, f.body_acc]);
                self.lost += u64::from(f.contact_lost);
                self.free_tyre_force
                    .push(self.coeffs.free_tyre_force(y, phi, phid));
            }
        }
        impl Observer for Sampler<'_> {
            fn step(&mut self, n: u64, y: &State, phi: f64, phid: f64) {
                // The state after step n starts step n + 1 (the last end state is the start).
                if n + 1 < self.last {
                    self.push(y, phi, phid);
                }
            }
        }
        let n = member.steps_per_period() as u64;
        let mut s = Sampler {
            coeffs,
            extrema: Extrema::new(),
            lost: 0,
            free_tyre_force: PeriodicPeak::default(),
            last: periods * n,
        };
        // The first sample is the start state itself.
        let (phi, phid) = member.ground(0);
        s.push(y, phi, phid);
        let mut z = *y;
        member.run(&mut z, periods, &mut s);
        OrbitSamples {
            extrema: s.extrema,
            contact_lost_fraction: s.lost as f64 / (periods * n) as f64,
            lift_off_margin: s.free_tyre_force.value() / coeffs.wheel_load - 1.0,
        }
    }
}

/// Newton's method on `G(y) = P^K(y) - y` from `y`, with `G'(y) = D(P^K) - I`: the state,
/// the monodromy at it, the relative residual and the iterations. Steps that would raise
/// the residual are halved.
pub fn newton(
    member: &Rk4Member<'_>,
    y: &State,
    period: u64,
    tolerance: f64,
    max_iterations: usize,
) -> Result<(State, Matrix, f64, usize)> {
    let mut y = *y;
    let residual_of = |y: &State| -> Result<(State, Matrix, f64)> {
        let (p, m, status) = monodromy(member, y, period);
        if status != MemberStatus::Ok {
            return Err(QcarError::Integration(format!(
                "the orbit search ran away from {y:?}"
            )));
        }
        let g: State = std::array::from_fn(|c| p[c] - y[c]);
        Ok((g, m, state_norm(&g) / state_norm(y).max(1e-300)))
    };
    let (mut g, mut m, mut r) = residual_of(&y)?;
    for iteration in 0..max_iterations {
        if r <= tolerance {
            return Ok((y, m, r, iteration));
        }
        let delta = newton_step(&m, &g).ok_or_else(|| {
            QcarError::Integration("Newton's matrix DP - I is singular (a fold?)".into())
        })?;
        let mut step = 1.0;
        loop {
            let trial: State = std::array::from_fn(|c| y[c] + step * delta[c]);
            let last_try = step <= 1.0 / 64.0;
            match residual_of(&trial) {
                Ok((tg, tm, tr)) if tr < r || last_try => {
                    (y, g, m, r) = (trial, tg, tm, tr);
                    break;
                }
                Err(e) if last_try => return Err(e),
                _ => step *= 0.5,
            }
        }
    }
    if r <= tolerance {
        return Ok((y, m, r, max_iterations));
    }
    Err(QcarError::Integration(format!(
        "Newton's method did not converge in {max_iterations} iterations (residual {r:.1e})"
    )))
}

/// Newton's step for `G(y) = P^K(y) - y` with residual `g` and monodromy `m`:
/// `(m - I)^-1 (-g)`; `None` where `m - I` is singular (a fold).
pub fn newton_step(m: &Matrix, g: &State) -> Option<State> {
    let jac = Matrix4::from_fn(|a, b| m[a][b] - IDENTITY[a][b]);
    let rhs = Vector4::from_fn(|a, _| -g[a]);
    let delta = jac.lu().solve(&rhs)?;
    Some(std::array::from_fn(|c| delta[c]))
}

/// Relative residual at which Newton stops.
pub const NEWTON_TOLERANCE: f64 = 1e-12;

/// Finds the period-`K` orbit of `spec` and its multipliers.
pub fn find_orbit(spec: &OrbitSpec) -> Result<Orbit> {
    spec.validate()?;
    let exc = spec.excitation;
    let v = spec.vehicle;
    let coeffs = Coefficients::from(&v);
    let k = spec.period as u64;
    // A first step count from the linear modes (or as asked), then the orbit's own.
    let linear_n = tangent_steps(&v, exc.f, 0.0, 0.0)?;
    let first_n = spec.steps_per_period.unwrap_or(linear_n);
    // A run-away names what the user chose: the start, or the steps.
    let blame = |e: QcarError| match e {
        QcarError::Integration(what) => {
            QcarError::Integration(match (spec.y0, spec.steps_per_period) {
                (Some(y), _) => format!(
                    "{what}, started from y0 = {},{},{},{}: start nearer an orbit, or leave it out to start from rest",
                    y[0], y[1], y[2], y[3]
                ),
                (None, Some(n)) => format!(
                    "{what}, with steps_per_period = {n}: the stiffened springs need more (leave it out to follow them)"
                ),
                (None, None) => what,
            })
        }
        e => e,
    };
    let start = match spec.y0 {
        Some(y) => y,
        None => settle(&v, &exc, first_n, k, [0.0; 4]).map_err(blame)?,
    };
    let solve = |n: u32, start: State| -> Result<(State, Matrix, f64, usize)> {
        let table = ForcingTable::new(n);
        let member = Rk4Member::new(&v, &exc, &table);
        // Newton from the start; from a given state that is not near an orbit, after
        // integrating from it until it settles.
        match newton(&member, &start, k, NEWTON_TOLERANCE, 40) {
            Ok(found) => Ok(found),
            Err(_) if spec.y0.is_some() => {
                let settled = settle(&v, &exc, n, k, start).map_err(blame)?;
                newton(&member, &settled, k, NEWTON_TOLERANCE, 40)
            }
            Err(e) => Err(e),
        }
    };
    let mut n = first_n;
    let mut found = solve(n, start)?;
    if spec.steps_per_period.is_none() {
        // The orbit's deflections stiffen the springs: resolve its fastest tangent mode.
        let table = ForcingTable::new(n);
        let member = Rk4Member::new(&v, &exc, &table);
        let x = orbit_extremes(&member, &coeffs, &found.0, k).extrema;
        let d = x.max[2].abs().max(x.min[2].abs());
        let e = linear::tyre_deflection_for_force(&v, x.max[3].abs().max(x.min[3].abs()));
        let needed = tangent_steps(&v, exc.f, d, e)?;
        if needed > n {
            n = needed;
            found = solve(n, found.0)?;
        }
    }
    let (y, m, residual, iterations) = found;
    let table = ForcingTable::new(n);
    let member = Rk4Member::new(&v, &exc, &table);
    let samples = orbit_extremes(&member, &coeffs, &y, k);
    let (x, contact_lost_fraction) = (samples.extrema, samples.contact_lost_fraction);
    Ok(Orbit {
        excitation: exc,
        period: spec.period,
        steps_per_period: n,
        fixed_point: y,
        monodromy: m,
        multipliers: multipliers(&m),
        det_monodromy: det(&m),
        liouville: (coeffs.mean_jacobian_trace(contact_lost_fraction) * k as f64 * exc.period())
            .exp(),
        contact_lost_fraction,
        lift_off_margin: samples.lift_off_margin,
        residual,
        iterations,
        min: x.min,
        max: x.max,
    })
}

/// Integrates from `y0` until the state repeats every `k` periods to 1e-6 (at most 20000
/// periods), the start of Newton's method.
fn settle(v: &VehicleParams, exc: &Excitation, n: u32, k: u64, y0: State) -> Result<State> {
    let table = ForcingTable::new(n);
    let member = Rk4Member::new(v, exc, &table);
    let mut y = y0;
    let mut previous = y;
    for _ in 0..(20000 / k.max(1)) {
        if member.run(&mut y, k, &mut ()) != MemberStatus::Ok {
            return Err(QcarError::Integration(format!(
                "the member runs away at f = {} Hz, phi0 = {} m before it settles",
                exc.f, exc.phi0
            )));
        }
        let moved: f64 = y
            .iter()
            .zip(&previous)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        if moved <= 1e-6 * state_norm(&y).max(1e-300) {
            return Ok(y);
        }
        previous = y;
    }
    // Not settled (quasi-periodic or chaotic, or a slow transient): Newton decides.
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tangent_step_leaves_the_state_as_the_plain_step() {
        let table = ForcingTable::new(400);
        let v = VehicleParams::default();
        let member = Rk4Member::new(&v, &Excitation { phi0: 1.0, f: 0.8 }, &table);
        let mut y = [0.3, -2.0, 0.1, 4.0];
        let mut t = IDENTITY;
        for i in 0..400 {
            let plain = member.step(&y, i);
            let (next, nt) = member.step_with_tangent(&y, &t, i);
            assert_eq!(plain, next);
            (y, t) = (next, nt);
        }
    }
}

#[cfg(test)]
mod peak_tests {
    use super::PeriodicPeak;

    /// The streamed peak is the parabola through the largest sample and its cyclic
    /// neighbours, wherever the largest lies (first, last, inside, tied).
    #[test]
    fn the_streamed_peak_is_the_cyclic_parabola_of_the_series() {
        let by_slice = |x: &[f64]| {
            let i = (0..x.len()).max_by(|&a, &b| x[a].total_cmp(&x[b])).unwrap();
            let n = x.len();
            let (l, c, r) = (x[(i + n - 1) % n], x[i], x[(i + 1) % n]);
            let k = l - 2.0 * c + r;
            if n < 3 || k >= 0.0 {
                c
            } else {
                c - (r - l) * (r - l) / (8.0 * k)
            }
        };
        for series in [
            vec![3.0, 1.0, 0.0, 2.0],
            vec![1.0, 0.0, 2.0, 3.0],
            vec![0.0, 2.0, 3.0, 1.0],
            vec![1.0, 3.0, 0.0, 3.0, 2.0],
            (0..97).map(|k| (0.3 + k as f64 * 0.0648).sin()).collect(),
            vec![5.0, 1.0],
        ] {
            let mut p = PeriodicPeak::default();
            for &x in &series {
                p.push(x);
            }
            assert_eq!(
                p.value().to_bits(),
                by_slice(&series).to_bits(),
                "{series:?}"
            );
        }
        assert!(PeriodicPeak::default().value().is_nan());
    }
}
