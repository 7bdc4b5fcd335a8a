//! Events on a branch: the test functions, their zeros, and their refinement with the
//! steps per period doubled.

use nalgebra::Matrix4;

use super::map::ScaledMap;
use super::palc::{Converged, Vec5, correct};
use super::{BranchPoint, ContinuationSpec, Event, EventKind};
use crate::error::{QcarError, Result};
use crate::integrate::MAX_STEPS_PER_PERIOD;
use crate::model::{Matrix, State};
use crate::studies::orbit::multipliers;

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

/// The index, after the three of [`test_functions`], of the lift-off margin's test
/// (`BranchPoint::lift_off_margin`): read off the orbit, not its monodromy, and only with
/// unilateral contact.
pub(super) const CONTACT: usize = 3;

/// Test function `k` at a corrected point: one of [`test_functions`], or for
/// [`CONTACT`] the orbit's lift-off margin.
fn test_value(map: &ScaledMap, c: &Converged, k: usize) -> f64 {
    if k == CONTACT {
        map.point(&z_of(&c.u), c.u[4], &c.monodromy).lift_off_margin
    } else {
        test_functions(&c.monodromy).0[k]
    }
}

/// Relative move of an event's parameter between two step counts below which its
/// refinement stops: the event is then reported at the finer count, whose own error is far
/// smaller (RK4's error falls 16-fold with each doubling).
pub const EVENT_TOLERANCE: f64 = 1e-7;

/// Doublings of the steps per period an event's refinement tries at most: it stops at 16
/// times the branch's steps (or at the integrators' limit) and reports the move there.
pub const MAX_DOUBLINGS: usize = 4;

/// The rounding floor of a located event, relative: its regula falsi stops at 1e-11 in the
/// log of the parameter, and the test functions' own rounding allows no better.
pub const EVENT_FLOOR: f64 = 1e-10;

/// The branch's points on the line `base + dir s`, each corrected in the hyperplane
/// through it orthogonal to `row`: one point of `map`'s branch per `s`.
struct Line<'a> {
    map: &'a ScaledMap,
    base: &'a Vec5,
    dir: &'a Vec5,
    row: &'a Vec5,
    k: usize,
}

impl Line<'_> {
    /// The corrected point at `s` and its test function `k`.
    fn at(&self, s: f64) -> Result<(Converged, f64)> {
        let c = correct(self.map, &(self.base + self.dir * s), self.row)?;
        let value = test_value(self.map, &c, self.k);
        Ok((c, value))
    }

    /// The zero of the test function between `a` and `b` (their values `fa`, `fb` of
    /// opposite signs), by the Illinois variant of regula falsi, to 1e-11 in the
    /// parameter (relative, lambda being a logarithm) or an exact zero: the point there
    /// and its `s`.
    fn zero(
        &self,
        (mut a, mut fa): (f64, f64),
        (mut b, mut fb): (f64, f64),
    ) -> Result<(Converged, f64)> {
        let mut best: Option<(Converged, f64)> = None;
        let mut side = 0;
        for _ in 0..60 {
            let s = (a * fb - b * fa) / (fb - fa);
            let s = if s.is_finite() && s > a.min(b) && s < a.max(b) {
                s
            } else {
                0.5 * (a + b)
            };
            let (c, fs) = self.at(s)?;
            let moved = best
                .as_ref()
                .map_or(f64::INFINITY, |(b, _)| (c.u[4] - b.u[4]).abs());
            best = Some((c, s));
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
            if moved <= 1e-11 || fs == 0.0 || (b - a).abs() <= 1e-14 {
                break;
            }
        }
        best.ok_or_else(|| QcarError::Internal("regula falsi took no step".into()))
    }
}

/// Locates the zero of test function `k` between `here` and the point `ds` further on,
/// by regula falsi on the step (each trial a corrected point of the branch), to 1e-11 in
/// the log of the parameter; then refines it with the steps per period doubled until it
/// moves by less than [`EVENT_TOLERANCE`] ([`refine`]).
pub(super) fn locate(
    map: &ScaledMap,
    spec: &ContinuationSpec,
    (here, dir, row): (&Converged, &Vec5, &Vec5),
    ds: f64,
    k: usize,
    kind: EventKind,
    after_point: usize,
) -> Result<Event> {
    let line = Line {
        map,
        base: &here.u,
        dir,
        row,
        k,
    };
    let fa = test_value(map, here, k);
    let (_, fb) = line.at(ds)?;
    let (best, s) = line.zero((0.0, fa), (ds, fb))?;
    let (point, refinement) = refine(spec, &line, (best, s), ds);
    Ok(Event {
        kind,
        point,
        after_point,
        refinement,
    })
}

/// The event found at `s` on `line` again with twice the steps per period, and again,
/// until its parameter moves by less than [`EVENT_TOLERANCE`] (relative) or after
/// [`MAX_DOUBLINGS`]: at each count the same line's points are corrected onto that
/// count's branch and the test function's zero is bracketed near the last one and found
/// by regula falsi (bracketing, so that it converges wherever the test function is
/// continuous; a Newton step on the test function with its gradient by differences
/// diverged at the Neimark-Sacker point of the case study at phi0 = 2 m). Returns the
/// orbit at the finest count that converged and the parameter at each count.
fn refine(
    spec: &ContinuationSpec,
    line: &Line<'_>,
    (found, s): (Converged, f64),
    ds: f64,
) -> (BranchPoint, Vec<(u32, f64)>) {
    let value = |c: &Converged| c.u[4].exp();
    let mut n = line.map.table.steps_per_period();
    let mut levels = vec![(n, value(&found))];
    let mut finest = line
        .map
        .point(&z_of(&found.u), found.u[4], &found.monodromy);
    let (mut s, mut last_shift) = (s, 0.05 * ds);
    for _ in 0..MAX_DOUBLINGS {
        let Some(next_n) = n.checked_mul(2).filter(|&m| m <= MAX_STEPS_PER_PERIOD) else {
            break;
        };
        let mut fine = ScaledMap::new(spec, next_n, line.map.period as usize);
        fine.derivatives = line.map.derivatives;
        let on_fine = Line {
            map: &fine,
            ..*line
        };
        let Some((c, s_fine)) = bracketed_zero(&on_fine, s, last_shift.max(1e-6 * ds)) else {
            break;
        };
        let p = value(&c);
        let moved = (p / levels[levels.len() - 1].1 - 1.0).abs();
        finest = fine.point(&z_of(&c.u), c.u[4], &c.monodromy);
        levels.push((next_n, p));
        if moved <= EVENT_TOLERANCE {
            break;
        }
        last_shift = 8.0 * (s_fine - s).abs();
        (s, n) = (s_fine, next_n);
    }
    (finest, levels)
}

/// The zero of `line`'s test function near `s`: bracketed within `s +- width`, the width
/// quadrupled up to five times until the ends differ in sign; `None` where no bracket was
/// found or the corrector failed.
fn bracketed_zero(line: &Line<'_>, s: f64, width: f64) -> Option<(Converged, f64)> {
    let mut width = width;
    for _ in 0..6 {
        let (a, b) = (s - width, s + width);
        if let (Ok((_, fa)), Ok((_, fb))) = (line.at(a), line.at(b))
            && fa.signum() != fb.signum()
        {
            return line.zero((a, fa), (b, fb)).ok();
        }
        width *= 4.0;
    }
    None
}

fn z_of(u: &Vec5) -> State {
    [u[0], u[1], u[2], u[3]]
}
