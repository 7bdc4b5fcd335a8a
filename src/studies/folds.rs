//! Two-parameter continuation of folds: the fold points of the periodic response curve,
//! continued in the (f, phi0) plane, form two fold curves per resonance that meet at a
//! cusp, the smallest amplitude with hysteresis there.
//!
//! The curve solves the standard extended system in `u = (z, ln f, ln phi0)`: the orbit,
//! `G(z) = S P(S^-1 z) - z = 0`, and the fold, `det(DP - I) = 0`, five equations in six
//! unknowns, continued by pseudo-arclength. It starts at the folds of a branch at the
//! largest amplitude; from the upper fold of a resonance it runs down to the cusp and back
//! up along the lower fold, so one curve carries both folds of a resonance.

use nalgebra::{Matrix4, SMatrix, SVector};
use rayon::prelude::*;

use super::StudyProgress;
use super::continuation::{
    BranchPoint, ContinuationSpec, EventKind, Parameter, ScaledMap, arclength_weights,
    continue_branch, continue_branch_watched, needed_steps, next_step, unit_dot,
};
use super::table::{ColumnValues, Table};
use crate::backend::NoProgress;
use crate::error::{QcarError, Result};
use crate::integrate::tangent::ForcingParameter;
use crate::model::{Excitation, Matrix, State, VehicleParams, state_norm};

/// What to trace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FoldSpec {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// Frequencies, Hz: the range of the starting branch, and where curves stop.
    pub f_range: (f64, f64),
    /// Amplitudes, m: the starting branch runs at the largest; curves stop outside.
    pub phi0_range: (f64, f64),
    /// Most points per curve.
    pub max_points: usize,
}

impl FoldSpec {
    /// Checks the specification.
    pub fn validate(&self) -> Result<()> {
        self.vehicle.validate()?;
        for (name, (lo, hi)) in [("f", self.f_range), ("phi0", self.phi0_range)] {
            if !(lo.is_finite() && lo > 0.0) {
                return Err(QcarError::invalid(
                    format!("{name}_min"),
                    lo,
                    "finite and > 0",
                ));
            }
            if !(hi.is_finite() && hi > lo) {
                return Err(QcarError::invalid(
                    format!("{name}_max"),
                    hi,
                    format!("finite and > {name}_min = {lo}"),
                ));
            }
        }
        crate::model::linear::check_forcing_frequency(&self.vehicle, "f_max", self.f_range.1)?;
        crate::model::linear::check_orbit_amplitude(&self.vehicle, "phi0_max", self.phi0_range.1)?;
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

/// One fold curve, through its cusp where it has one.
#[derive(Debug, Clone, PartialEq)]
pub struct FoldCurve {
    /// The fold orbits along the curve.
    pub points: Vec<BranchPoint>,
    /// Its cusps (where the amplitude is least along the curve).
    pub cusps: Vec<BranchPoint>,
    /// Why it ends where it does.
    pub end: CurveEnd,
}

/// Why a fold curve ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurveEnd {
    /// On the edge of the frequency or amplitude range.
    LeftRange,
    /// After the most points allowed.
    MaxPoints,
    /// The corrector failed even at the smallest step: a degenerate point of the curve
    /// (where it meets another bifurcation), or a map that needs more steps per period.
    Stalled,
}

impl CurveEnd {
    /// What it means, for a summary line.
    pub fn describe(&self) -> &'static str {
        match self {
            CurveEnd::LeftRange => "ends on the edge of the range",
            CurveEnd::MaxPoints => "stopped at the most points allowed",
            CurveEnd::Stalled => {
                "stalled: the corrector failed at the smallest step (a degenerate point?)"
            }
        }
    }
}

/// The fold curves of a vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Folds {
    /// The branch at the largest amplitude the curves start from.
    pub start: super::continuation::Branch,
    /// The curves.
    pub curves: Vec<FoldCurve>,
    /// The folds of `start` whose curve could not be started, each with why.
    pub untraced: Vec<(BranchPoint, String)>,
}

impl Folds {
    /// The curves as a table, the curves CSV's: one row per point of each curve (`curve`
    /// numbers them, `point` counts along one), with its excitation, fixed point,
    /// amplitudes and steps per period.
    pub fn curves_table(&self) -> Table {
        use ColumnValues::{Float, Int};
        let rows: Vec<(usize, usize, &BranchPoint)> = self
            .curves
            .iter()
            .enumerate()
            .flat_map(|(c, curve)| curve.points.iter().enumerate().map(move |(k, p)| (c, k, p)))
            .collect();
        let float = |f: &dyn Fn(&BranchPoint) -> f64| Float(rows.iter().map(|r| f(r.2)).collect());
        let mut t = Table::new()
            .with("curve", Int(rows.iter().map(|r| r.0 as i64).collect()))
            .with("f_hz", float(&|p| p.excitation.f))
            .with("phi0_m", float(&|p| p.excitation.phi0))
            .with("point", Int(rows.iter().map(|r| r.1 as i64).collect()));
        for (c, name) in crate::studies::table::STATE_COLUMNS.iter().enumerate() {
            t = t.with(*name, float(&|p| p.fixed_point[c]));
        }
        for (k, name) in super::table::amplitude_columns().into_iter().enumerate() {
            t = t.with(name, float(&|p| p.amplitudes()[k]));
        }
        t.with(
            "steps_per_period",
            Int(rows.iter().map(|r| r.2.steps_per_period as i64).collect()),
        )
    }

    /// The cusps as a table, the cusps CSV's: where each curve's two folds meet, the
    /// smallest amplitude with hysteresis at that resonance.
    pub fn cusps_table(&self) -> Table {
        use ColumnValues::{Float, Int};
        let rows: Vec<(usize, &BranchPoint)> = self
            .curves
            .iter()
            .enumerate()
            .flat_map(|(c, curve)| curve.cusps.iter().map(move |p| (c, p)))
            .collect();
        let float = |f: &dyn Fn(&BranchPoint) -> f64| Float(rows.iter().map(|r| f(r.1)).collect());
        Table::new()
            .with("f_hz", float(&|p| p.excitation.f))
            .with("phi0_m", float(&|p| p.excitation.phi0))
            .with("curve", Int(rows.iter().map(|r| r.0 as i64).collect()))
            .with("amp_x1_m", float(&|p| p.amplitudes()[0]))
            .with("amp_x2_m", float(&|p| p.amplitudes()[1]))
    }
}

type Vec6 = SVector<f64, 6>;
type Mat6 = SMatrix<f64, 6, 6>;

/// The extended system at one point: `G`, `dG/dz`, `dG/d(ln f)`, `dG/d(ln phi0)`, the
/// fold test `det(DP - I)` and the monodromy.
struct Extended {
    g: State,
    dg: Matrix,
    gf: State,
    gp: State,
    psi: f64,
    monodromy: Matrix,
}

fn excitation(u: &Vec6) -> Excitation {
    Excitation {
        phi0: u[5].exp(),
        f: u[4].exp(),
    }
}

fn z_of(u: &Vec6) -> State {
    [u[0], u[1], u[2], u[3]]
}

/// The borders of the minimally augmented fold test: unit vectors near the left (`b`)
/// and right (`c`) null vectors of `DG`, taken at the last converged point of a curve.
#[derive(Clone, Copy, Debug)]
struct Borders {
    b: nalgebra::Vector4<f64>,
    c: nalgebra::Vector4<f64>,
}

impl Borders {
    /// The singular vectors of `dg`'s smallest singular value.
    fn of(dg: &Matrix) -> Self {
        let m = Matrix4::from_fn(|r, c| dg[r][c]);
        let svd = m.svd(true, true);
        let k = (0..4)
            .min_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]))
            .unwrap_or(3);
        let fallback = nalgebra::Vector4::new(1.0, 0.0, 0.0, 0.0);
        Borders {
            b: svd.u.map_or(fallback, |u| u.column(k).into_owned()),
            c: svd.v_t.map_or(fallback, |v| v.row(k).transpose()),
        }
    }
}

/// The fold test of the minimally augmented system: `g` of `[DG b; c^T 0] [v; g] = e5`,
/// with `DG = S DP S^-1 - I` of the scaled map. It vanishes exactly where `DG` is singular
/// (a multiplier at 1) and, unlike `det(DG)`, stays regular where a second multiplier
/// nears 1 (a Bogdanov-Takens point, where the fold curve meets a Neimark-Sacker curve):
/// there `det` has a double zero and the extended system turns singular.
fn fold_test(dg: &Matrix, borders: &Borders) -> f64 {
    let m = bordered_dg(dg, borders);
    let rhs = nalgebra::Vector5::new(0.0, 0.0, 0.0, 0.0, 1.0);
    m.lu().solve(&rhs).map_or(f64::NAN, |x| x[4])
}

/// `[DG b; c^T 0]`.
fn bordered_dg(dg: &Matrix, borders: &Borders) -> nalgebra::Matrix5<f64> {
    nalgebra::Matrix5::from_fn(|r, c| match (r, c) {
        (4, 4) => 0.0,
        (4, c) => borders.c[c],
        (r, 4) => borders.b[r],
        (r, c) => dg[r][c],
    })
}

/// The extended system at `u`, with the map's exact derivatives in `ln f` and `ln phi0`
/// (run beside its monodromy).
fn extended(map: &ScaledMap, borders: &Borders, u: &Vec6) -> Result<Extended> {
    let (e, [gf, gp]) = map.evaluate_with_derivatives(
        &z_of(u),
        &excitation(u),
        &[ForcingParameter::Frequency, ForcingParameter::Amplitude],
    )?;
    Ok(Extended {
        g: e.g,
        dg: e.dg,
        gf,
        gp,
        psi: fold_test(&e.dg, borders),
        monodromy: e.monodromy,
    })
}

/// The gradient of the fold test in `u`, where `DG` is `dg`. With `M [v; psi] = e5` and
/// `M^T w = e5` for the bordered matrix `M` of `DG`, `d psi = -w^T d(DG) v`: only `DG`'s
/// derivative along `v` is needed. For the state that is one second derivative of the map, symmetric in its
/// two directions (`d/de DG(z + e v)` applied to each unit vector), so the whole gradient
/// takes three central differences of `DG` (six tangent runs, in parallel) instead of a
/// difference of the test per coordinate; and it is the derivative of `psi` itself, which
/// per-coordinate differences at the orbit's size (steps of 1e-3 at 100 m) are not.
fn fold_gradient(map: &ScaledMap, borders: &Borders, u: &Vec6, dg: &Matrix) -> Result<Vec6> {
    let m = bordered_dg(dg, borders);
    let mut e5 = nalgebra::Vector5::zeros();
    e5[4] = 1.0;
    let singular = || QcarError::Integration("the fold test's matrix is singular".into());
    let lu = m.lu();
    let vg = lu.solve(&e5).ok_or_else(singular)?;
    let w = m.transpose().lu().solve(&e5).ok_or_else(singular)?;
    let v = nalgebra::Vector4::new(vg[0], vg[1], vg[2], vg[3]);
    let w = nalgebra::Vector4::new(w[0], w[1], w[2], w[3]);
    let size = state_norm(&z_of(u)).max(1e-2);
    let v_norm = v.norm().max(1e-300);
    // Steps: along v a relative 1e-6 of the orbit's size; 1e-6 in ln f and ln phi0.
    let hz = GRADIENT_STEP * size / v_norm;
    let shifts: [Vec6; 3] = [
        Vec6::from_fn(|i, _| if i < 4 { v[i] * hz } else { 0.0 }),
        Vec6::from_fn(|i, _| if i == 4 { GRADIENT_STEP } else { 0.0 }),
        Vec6::from_fn(|i, _| if i == 5 { GRADIENT_STEP } else { 0.0 }),
    ];
    let runs: Vec<Result<Matrix>> = (0..6)
        .into_par_iter()
        .map(|j| {
            let shift = &shifts[j / 2];
            let v = if j % 2 == 0 { u + shift } else { u - shift };
            Ok(map.evaluate_at(&z_of(&v), &excitation(&v))?.dg)
        })
        .collect();
    let mut runs = runs.into_iter();
    let mut derivative = |h: f64| -> Result<Matrix4<f64>> {
        let mut next = || {
            runs.next()
                .unwrap_or_else(|| Err(QcarError::Internal("fold gradient runs".into())))
        };
        let (plus, minus) = (next()?, next()?);
        Ok(Matrix4::from_fn(|r, c| {
            (plus[r][c] - minus[r][c]) / (2.0 * h)
        }))
    };
    let along_v = derivative(1.0)?;
    let along_f = derivative(GRADIENT_STEP)?;
    let along_p = derivative(GRADIENT_STEP)?;
    // d psi/dz_k = -w^T D2G(v, e_k); along_v holds D2G(v hz, .) * 2 hz / 2, i.e. hz times
    // the directional second derivative, hence the division by hz.
    let wz = -(w.transpose() * along_v) / hz;
    Ok(Vec6::from_fn(|i, _| match i {
        4 => -(w.transpose() * along_f * v)[0],
        5 => -(w.transpose() * along_p * v)[0],
        i => wz[i],
    }))
}

/// Relative step of the fold test's gradient.
const GRADIENT_STEP: f64 = 1e-6;

/// The 5 x 6 Jacobian of the extended system with the bordering row `t`.
fn bordered(x: &Extended, grad: &Vec6, t: &Vec6) -> Mat6 {
    Mat6::from_fn(|r, c| match (r, c) {
        (5, c) => t[c],
        (4, c) => grad[c],
        (r, 4) => x.gf[r],
        (r, 5) => x.gp[r],
        (r, c) => x.dg[r][c],
    })
}

fn curve_tangent(x: &Extended, grad: &Vec6, previous: &Vec6) -> Result<Vec6> {
    let mut rhs = Vec6::zeros();
    rhs[5] = 1.0;
    let t = bordered(x, grad, previous)
        .lu()
        .solve(&rhs)
        .ok_or_else(|| QcarError::Integration("the fold curve's tangent is not unique".into()))?;
    let t = t / t.norm();
    Ok(if t.dot(previous) < 0.0 { -t } else { t })
}

struct CurvePoint {
    u: Vec6,
    /// The exact tangent: from the fold test's gradient at the point.
    t: Vec6,
    monodromy: Matrix,
    /// The borders for the next step: `DG`'s null vectors at the point.
    borders: Borders,
    /// The fold test's gradient at the point with those borders.
    grad: Vec6,
    iterations: usize,
}

/// The sixth equation beside the extended system.
#[derive(Clone, Copy)]
enum Closing<'a> {
    /// Pseudo-arclength: `t . (u - predicted) = 0`.
    Arclength(&'a Vec6),
    /// A coordinate pinned: `u[k] = value` (a curve's end on the edge of the range).
    Pinned(usize, f64),
}

/// Newton on the extended system and its closing equation. The fold test's row is a chord:
/// `start_grad` (the gradient at the last point, with the same borders) or the gradient at
/// the prediction, refreshed once where Newton is slow. `t` orients the tangent. The
/// converged point's tangent comes from the exact gradient there: a chord gradient tilts
/// it by the step, and near sharp turns of the curve that tilt is as large as the turn.
fn correct(
    map: &ScaledMap,
    borders: &Borders,
    predicted: &Vec6,
    t: &Vec6,
    closing: Closing,
    start_grad: Option<&Vec6>,
) -> Result<CurvePoint> {
    let mut u = *predicted;
    let first = extended(map, borders, &u)?;
    let mut grad = match start_grad {
        Some(g) => *g,
        None => fold_gradient(map, borders, &u, &first.dg)?,
    };
    let row = match closing {
        Closing::Arclength(t) => *t,
        Closing::Pinned(k, _) => Vec6::from_fn(|i, _| if i == k { 1.0 } else { 0.0 }),
    };
    let mut x = first;
    let (mut last_step, mut previous_step) = (f64::INFINITY, f64::INFINITY);
    let mut previous_psi = f64::NAN;
    for iteration in 0..12 {
        let size = state_norm(&z_of(&u)).max(1e-3);
        let g_norm = state_norm(&x.g);
        // The fold test's scale varies along a curve: its zero is converged when the last
        // update moved the point by less than 1e-9. At very large amplitude the test's
        // rounding floor (some 1e-11 at 190 m) stops Newton short of that: the updates
        // stop shrinking while the test flips sign about its zero, and the point is then
        // converged to that floor (to the last update, at most 1e-6 of the point).
        let scale = u.norm().max(1.0);
        let at_floor = iteration >= 2
            && last_step <= 1e-6 * scale
            && (last_step > 0.3 * previous_step || x.psi.signum() != previous_psi.signum());
        // (An absolute bound on the test would depend on its scale, which the borders set:
        // its Newton step, `psi / |grad psi|`, is the distance that counts.)
        let settled =
            x.psi.abs() <= 1e-10 * scale * grad.norm() || last_step <= 1e-9 * scale || at_floor;
        previous_psi = x.psi;
        if iteration > 0 && g_norm <= 1e-11 * size && settled {
            let borders = Borders::of(&x.dg);
            let grad = fold_gradient(map, &borders, &u, &x.dg)?;
            return Ok(CurvePoint {
                u,
                t: curve_tangent(&x, &grad, t)?,
                monodromy: x.monodromy,
                borders,
                grad,
                iterations: iteration,
            });
        }
        let mut rhs = Vec6::zeros();
        for c in 0..4 {
            rhs[c] = -x.g[c];
        }
        rhs[4] = -x.psi;
        rhs[5] = match closing {
            Closing::Arclength(t) => -t.dot(&(u - predicted)),
            Closing::Pinned(k, value) => value - u[k],
        };
        let du = bordered(&x, &grad, &row)
            .lu()
            .solve(&rhs)
            .ok_or_else(|| QcarError::Integration("the fold curve's matrix is singular".into()))?;
        u += du;
        previous_step = last_step;
        last_step = du.norm();
        if !u.iter().all(|v| v.is_finite()) {
            break;
        }
        x = extended(map, borders, &u)?;
        // A slow chord: the gradient from the prediction is too far off; refresh it once.
        if iteration == 2 {
            grad = fold_gradient(map, borders, &u, &x.dg)?;
        }
    }
    Err(QcarError::Integration(
        "the fold curve's corrector did not converge".into(),
    ))
}

/// Traces the fold curve through the fold `start` of `branch`'s map with `n` steps, first
/// towards smaller amplitudes.
fn trace(
    spec: &FoldSpec,
    one: &ContinuationSpec,
    start: &BranchPoint,
    mut n: u32,
    progress: &dyn StudyProgress,
) -> Result<FoldCurve> {
    let map_with = |n: u32| {
        ScaledMap::with(
            &spec.vehicle,
            Parameter::Frequency { phi0: 1.0 },
            n,
            start.period,
        )
    };
    let mut map = map_with(n);
    let exc = start.excitation;
    let z = map.to_scaled_at(&start.fixed_point, &exc);
    let mut u = Vec6::from_fn(|i, _| match i {
        4 => exc.f.ln(),
        5 => exc.phi0.ln(),
        i => z[i],
    });
    // The first tangent: downwards in phi0.
    let mut t = Vec6::zeros();
    t[5] = -1.0;
    let borders = Borders::of(&map.evaluate_at(&z_of(&u), &excitation(&u))?.dg);
    let x = extended(&map, &borders, &u)?;
    let grad = fold_gradient(&map, &borders, &u, &x.dg)?;
    t = curve_tangent(&x, &grad, &t)?;
    if t[5] > 0.0 {
        t = -t;
    }
    let mut here = correct(
        &map,
        &borders,
        &u,
        &t,
        Closing::Pinned(5, u[5]),
        Some(&grad),
    )?;
    u = here.u;
    let mut points = vec![map.point_at(&z_of(&u), &excitation(&u), &here.monodromy)];
    let mut cusps = Vec::new();
    let (f_lo, f_hi) = (spec.f_range.0.ln(), spec.f_range.1.ln());
    let (p_lo, p_hi) = (spec.phi0_range.0.ln(), spec.phi0_range.1.ln());
    let inside = |u: &Vec6| {
        u[4] >= f_lo - 1e-12 && u[4] <= f_hi + 1e-12 && u[5] >= p_lo - 1e-12 && u[5] <= p_hi + 1e-12
    };
    let mut ds = 0.02;
    let mut end = CurveEnd::MaxPoints;
    while points.len() < spec.max_points {
        progress.check_stop()?;
        // The arclength weighs the scaled state by its own size: where the orbits grow to
        // a hundred times phi0, their change would otherwise swamp that of (f, phi0) and
        // keep the steps tiny in the parameters.
        let w = arclength_weights(&here.u);
        let weighted = |v: &Vec6| v.component_mul(&w).norm();
        let dir = here.t / weighted(&here.t);
        let row = dir.component_mul(&w).component_mul(&w);
        let next = match correct(
            &map,
            &here.borders,
            &(here.u + dir * ds),
            &here.t,
            Closing::Arclength(&row),
            None,
        ) {
            Ok(c)
                if weighted(&(c.u - here.u)) <= 3.0 * ds && unit_dot(&c.t, &here.t, &w) > 0.95 =>
            {
                c
            }
            _ => {
                ds *= 0.5;
                if ds < 1e-7 {
                    end = CurveEnd::Stalled;
                    break;
                }
                continue;
            }
        };
        // A cusp: the amplitude turns from falling to rising along the curve.
        if here.t[5] < 0.0
            && next.t[5] >= 0.0
            && let Ok(c) = locate_cusp(&map, (&here, &next), (&dir, &row), ds)
        {
            cusps.push(map.point_at(&z_of(&c.u), &excitation(&c.u), &c.monodromy));
        }
        if !inside(&next.u) {
            // End exactly on the edge the curve crossed, between `here` and `next`.
            let bounds = [(4, f_lo, f_hi), (5, p_lo, p_hi)];
            let edge = bounds.iter().find_map(|&(k, lo, hi)| {
                if next.u[k] < lo {
                    Some((k, lo))
                } else if next.u[k] > hi {
                    Some((k, hi))
                } else {
                    None
                }
            });
            if let Some((k, value)) = edge {
                let w = (value - here.u[k]) / (next.u[k] - here.u[k]);
                let guess = here.u + (next.u - here.u) * w;
                if let Ok(last) = correct(
                    &map,
                    &here.borders,
                    &guess,
                    &here.t,
                    Closing::Pinned(k, value),
                    Some(&here.grad),
                ) {
                    points.push(map.point_at(
                        &z_of(&last.u),
                        &excitation(&last.u),
                        &last.monodromy,
                    ));
                    progress.advance(1);
                }
            }
            end = CurveEnd::LeftRange;
            break;
        }
        let point = map.point_at(&z_of(&next.u), &excitation(&next.u), &next.monodromy);
        // Where the orbits stiffen, more steps per period (fewer where they relax): the
        // point again with them.
        let needed = needed_steps(one, &point)?;
        let wanted = (needed as f64 * 1.25).ceil() as u32;
        if needed > n || wanted < n / 2 {
            n = wanted;
            map = map_with(n);
            here = correct(
                &map,
                &next.borders,
                &next.u,
                &next.t,
                Closing::Arclength(&next.t),
                None,
            )?;
            points.push(map.point_at(&z_of(&here.u), &excitation(&here.u), &here.monodromy));
            progress.advance(1);
            continue;
        }
        // Four or five iterations are the norm where the fold test converges at its
        // rounding floor, at very large amplitude: the step still grows there, slowly.
        ds = next_step(ds, unit_dot(&next.t, &here.t, &w), next.iterations, 3, 0.3);
        here = next;
        points.push(point);
        progress.advance(1);
    }
    Ok(FoldCurve { points, cusps, end })
}

/// The cusp between `here` and the point `ds` further: where the amplitude component of
/// the curve's tangent vanishes, by the Illinois variant of regula falsi on the step.
fn locate_cusp(
    map: &ScaledMap,
    (here, next): (&CurvePoint, &CurvePoint),
    (dir, row): (&Vec6, &Vec6),
    ds: f64,
) -> Result<CurvePoint> {
    let at = |s: f64| {
        correct(
            map,
            &here.borders,
            &(here.u + dir * s),
            &here.t,
            Closing::Arclength(row),
            Some(&here.grad),
        )
    };
    let (mut a, mut fa) = (0.0, here.t[5]);
    let (mut b, mut fb) = (ds, next.t[5]);
    if fa.signum() == fb.signum() {
        return Err(QcarError::Integration("no cusp in the step".into()));
    }
    let mut right = at(ds)?;
    let mut side = 0;
    for _ in 0..60 {
        let s = (a * fb - b * fa) / (fb - fa);
        let s = if s.is_finite() && s > a && s < b {
            s
        } else {
            0.5 * (a + b)
        };
        let c = at(s)?;
        let fc = c.t[5];
        if fc.signum() == fa.signum() {
            (a, fa) = (s, fc);
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            (b, fb) = (s, fc);
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
        right = c;
        if fc.abs() <= 1e-13 || (b - a) <= 1e-12 * ds.max(1.0) {
            break;
        }
    }
    Ok(right)
}

/// The fold curves through the folds of the branch at the largest amplitude.
pub fn fold_curves(spec: &FoldSpec) -> Result<Folds> {
    fold_curves_watched(spec, &NoProgress)
}

/// [`fold_curves`], in phases on `progress`: the branch's points (`branch points`), then
/// each curve's (`fold curve 2 of 4: points`), each an open-ended count.
pub fn fold_curves_watched(spec: &FoldSpec, progress: &dyn StudyProgress) -> Result<Folds> {
    spec.validate()?;
    progress.phase("branch points", 0);
    let branch = continue_branch_watched(
        &ContinuationSpec {
            vehicle: spec.vehicle,
            parameter: Parameter::Frequency {
                phi0: spec.phi0_range.1,
            },
            range: spec.f_range,
            max_points: 20_000,
            ..ContinuationSpec::default()
        },
        progress,
    )?;
    // Each fold with the branch's steps per period there: its refinement's finer counts
    // would make the curve's first points needlessly dear (the curve's own step rule
    // takes over from the second point).
    let folds: Vec<(&BranchPoint, u32)> = branch
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Fold && branch.spec.in_range(e.value()))
        .map(|e| {
            let n = e
                .refinement
                .first()
                .map_or(e.point.steps_per_period, |r| r.0);
            (&e.point, n)
        })
        .collect();
    let mut curves: Vec<FoldCurve> = Vec::new();
    let mut untraced = Vec::new();
    let one = ContinuationSpec {
        vehicle: spec.vehicle,
        parameter: Parameter::Frequency {
            phi0: spec.phi0_range.1,
        },
        range: spec.f_range,
        max_points: spec.max_points,
        follow_beyond: 1.0,
        ..ContinuationSpec::default()
    };
    let count = folds.len();
    for (i, (fold, branch_n)) in folds.into_iter().enumerate() {
        // A fold a traced curve already reached is its other end.
        let covered = curves.iter().any(|c| {
            c.points.iter().any(|p| {
                (p.excitation.f / fold.excitation.f - 1.0).abs() < 1e-5
                    && (p.excitation.phi0 / fold.excitation.phi0 - 1.0).abs() < 1e-5
            })
        });
        if covered {
            continue;
        }
        // The branch's count first; where the fold's orbit, refined at a finer count, does
        // not correct at it (a kinked vector field, with lift-off), the fold's own count.
        let needed = needed_steps(&one, fold)?;
        progress.phase(
            &format!("fold curve from fold {} of {count}: points", i + 1),
            0,
        );
        let traced = match trace(spec, &one, fold, needed.max(branch_n), progress) {
            Err(e @ QcarError::Interrupted { .. }) => return Err(e),
            Err(_) if fold.steps_per_period > branch_n => trace(
                spec,
                &one,
                fold,
                needed.max(fold.steps_per_period),
                progress,
            ),
            other => other,
        };
        match traced {
            Ok(curve) => curves.push(curve),
            Err(e @ QcarError::Interrupted { .. }) => return Err(e),
            Err(e) => untraced.push((fold.clone(), e.to_string())),
        }
    }
    Ok(Folds {
        start: branch,
        curves,
        untraced,
    })
}

/// How far down [`amplitude_with_folds`] steps the amplitude at each probe.
pub const PROBE_FACTOR: f64 = 0.7;

/// Where to look when the branch at the largest amplitude has no fold in the frequency
/// range: the largest amplitude below `spec.phi0_range.1`, probed down by factors of
/// [`PROBE_FACTOR`] to `spec.phi0_range.0`, at which the branch from rest has a fold in
/// the range, as the amplitude and the number of folds there. `None` when no probe has
/// one (the folds, if any, lie outside the frequency range or below `phi0_min`).
pub fn amplitude_with_folds(spec: &FoldSpec) -> Result<Option<(f64, usize)>> {
    spec.validate()?;
    let (lowest, highest) = spec.phi0_range;
    let mut phi0 = highest * PROBE_FACTOR;
    while phi0 >= lowest {
        let branch = continue_branch(&ContinuationSpec {
            vehicle: spec.vehicle,
            parameter: Parameter::Frequency { phi0 },
            range: spec.f_range,
            max_points: 20_000,
            ..ContinuationSpec::default()
        })?;
        let folds = branch
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Fold && branch.spec.in_range(e.value()))
            .count();
        if folds > 0 {
            return Ok(Some((phi0, folds)));
        }
        phi0 *= PROBE_FACTOR;
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gradient from `DG`'s derivative along the null vector against central
    /// differences of the fold test itself, coordinate by coordinate, at an orbit of the
    /// upper body branch at 1 m (1.5 Hz, where per-coordinate differences are still good:
    /// the orbits are 40 times smaller than at 2 m). Seen: 2.6e-9 of the gradient's norm.
    #[test]
    fn the_fold_gradient_is_the_derivative_of_the_fold_test() {
        let vehicle = VehicleParams::default();
        let map = ScaledMap::with(&vehicle, Parameter::Frequency { phi0: 1.0 }, 1200, 1);
        let exc = Excitation { f: 1.5, phi0: 1.0 };
        let orbit = crate::studies::orbit::find_orbit(&crate::studies::orbit::OrbitSpec {
            vehicle,
            excitation: exc,
            period: 1,
            y0: None,
            steps_per_period: Some(1200),
        })
        .unwrap();
        let z = map.to_scaled_at(&orbit.fixed_point, &exc);
        let u = Vec6::from_fn(|i, _| match i {
            4 => exc.f.ln(),
            5 => exc.phi0.ln(),
            i => z[i],
        });
        let dg = map.evaluate_at(&z, &exc).unwrap().dg;
        let borders = Borders::of(&dg);
        let grad = fold_gradient(&map, &borders, &u, &dg).unwrap();
        let psi_at = |v: &Vec6| {
            fold_test(
                &map.evaluate_at(&z_of(v), &excitation(v)).unwrap().dg,
                &borders,
            )
        };
        for k in 0..6 {
            let h = 1e-5 * u[k].abs().max(1e-1);
            let mut plus = u;
            let mut minus = u;
            plus[k] += h;
            minus[k] -= h;
            let fd = (psi_at(&plus) - psi_at(&minus)) / (2.0 * h);
            let err = (fd - grad[k]).abs() / grad.norm();
            assert!(
                err <= 1e-7,
                "component {k}: {} against {fd} ({err:e})",
                grad[k]
            );
        }
    }
}
