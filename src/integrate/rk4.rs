//! The f64 reference integrator: classical RK4 with an integer number `N` of steps per
//! forcing period, time measured from `t = 0` with `phi = phi0 sin(w t)`.
//!
//! This is the oracle every other engine is checked against, so it stays the plain
//! textbook algorithm: [`Coefficients`] forces, no fused multiply-adds. The ensemble
//! kernels take the same stages in the same order on the same grid with factored forces
//! (`KernelConstants`), so they agree with it to rounding.

use super::forcing::ForcingParameter;
use super::forcing::ForcingTable;
use super::{MemberStatus, Observer};
use crate::model::{
    Coefficients, Excitation, Forces, Matrix, State, VehicleParams, ground_sensitivity_of,
    is_runaway, jacobian_of,
};

/// What RK4 on the phase grid needs of one member's forcing: its amplitudes and step
/// sizes. Every engine takes them from here, so the frequency-to-constants conversion is
/// written once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemberConstants {
    /// Ground amplitude `phi0`, m.
    pub phi0: f64,
    /// Amplitude of the ground velocity `phi0 w`, m/s.
    pub phid_amp: f64,
    /// Step `h = T/N`, s.
    pub h: f64,
    /// `h/2`, s.
    pub hh: f64,
    /// `h/6`, s.
    pub h6: f64,
}

impl MemberConstants {
    /// The constants of a member forced by `exc` with `steps_per_period` steps.
    pub fn new(exc: &Excitation, steps_per_period: u32) -> Self {
        let h = exc.period() / steps_per_period as f64;
        MemberConstants {
            phi0: exc.phi0,
            phid_amp: exc.velocity_amplitude(),
            h,
            hh: 0.5 * h,
            h6: h / 6.0,
        }
    }
}

/// One member ready to step: model constants, step sizes and its forcing table.
#[derive(Debug, Clone)]
pub struct Rk4Member<'a> {
    coeffs: Coefficients,
    table: &'a ForcingTable,
    member: MemberConstants,
    /// Runaway limit on |x1|, |x2|, m.
    limit: f64,
}

impl<'a> Rk4Member<'a> {
    /// A member of vehicle `params` forced by `exc`, stepping on `table`'s grid.
    pub fn new(params: &VehicleParams, exc: &Excitation, table: &'a ForcingTable) -> Self {
        Self::from_parts(
            Coefficients::from(params),
            params.runaway_limit(),
            MemberConstants::new(exc, table.steps_per_period()),
            table,
        )
    }

    /// A member from constants already derived (by an ensemble's plan): model
    /// coefficients, runaway limit `limit` (m), forcing and step sizes, table.
    pub fn from_parts(
        coeffs: Coefficients,
        limit: f64,
        member: MemberConstants,
        table: &'a ForcingTable,
    ) -> Self {
        Rk4Member {
            coeffs,
            table,
            member,
            limit,
        }
    }

    /// Steps per forcing period.
    pub fn steps_per_period(&self) -> u32 {
        self.table.steps_per_period()
    }

    /// Step size, s.
    pub fn step_size(&self) -> f64 {
        self.member.h
    }

    /// Ground displacement (m) and velocity (m/s) at half-step `j` of the period.
    #[inline(always)]
    pub fn ground(&self, j: usize) -> (f64, f64) {
        let (s, c) = self.table.at(j);
        (self.member.phi0 * s, self.member.phid_amp * c)
    }

    /// One classical RK4 step from the start of step `i` of the period (`0 <= i < N`).
    #[inline(always)]
    pub fn step(&self, y: &State, i: u32) -> State {
        let c = &self.coeffs;
        let m = &self.member;
        rk4_step(y, i, m.h, m.hh, m.h6, |y, j| {
            let (phi, phid) = self.ground(j);
            c.derivative(y, phi, phid)
        })
    }

    /// One step like [`Rk4Member::step`], also returning the forces at the starting state
    /// `y` (its first RK4 stage), from which the observables at `y` follow.
    #[inline(always)]
    pub fn step_with_forces(&self, y: &State, i: u32) -> (State, Forces) {
        let (phi, phid) = self.ground(2 * i as usize);
        let c = &self.coeffs;
        let f = c.forces(y, phi, phid);
        let k1 = [y[1], f.body_acc, y[3], f.wheel_acc];
        let m = &self.member;
        let next = rk4_step_from_k1(y, &k1, i, m.h, m.hh, m.h6, |y, j| {
            let (phi, phid) = self.ground(j);
            c.derivative(y, phi, phid)
        });
        (next, f)
    }

    /// One step like [`Rk4Member::step`] (the same state, bit for bit), carrying the tangent
    /// `tangent` (`d y / d y0`) through the same stages: the result is the exact Jacobian
    /// of the discrete step applied to it, `K_s = J(y_s) (Y + a_s K_(s-1))` with the
    /// stage states `y_s` of the step.
    #[inline(always)]
    pub fn step_with_tangent(&self, y: &State, tangent: &Matrix, i: u32) -> (State, Matrix) {
        let (_, stages, j) = self.stages_and_jacobians(y, i);
        (stages.next, self.carry_tangent(tangent, &j))
    }

    /// The first rate, the stages of step `i` from `y` and the Jacobians at the four stage
    /// states.
    #[inline(always)]
    fn stages_and_jacobians(&self, y: &State, i: u32) -> (State, Stages, [Matrix; 4]) {
        let c = &self.coeffs;
        let (phi0, phid0) = self.ground(2 * i as usize);
        let k1 = c.derivative(y, phi0, phid0);
        let st = self.stages(y, &k1, i);
        let j = [
            jacobian_of(c, y, phi0, phid0),
            jacobian_of(c, &st.y2, st.phim, st.phidm),
            jacobian_of(c, &st.y3, st.phim, st.phidm),
            jacobian_of(c, &st.y4, st.phi1, st.phid1),
        ];
        (k1, st, j)
    }

    /// The tangent `tangent` through one step whose stage Jacobians are `j`.
    #[inline(always)]
    fn carry_tangent(&self, tangent: &Matrix, j: &[Matrix; 4]) -> Matrix {
        let m = &self.member;
        let t1 = jac_mul(&j[0], tangent);
        let t2 = jac_mul(&j[1], &mat_axpy(tangent, m.hh, &t1));
        let t3 = jac_mul(&j[2], &mat_axpy(tangent, m.hh, &t2));
        let t4 = jac_mul(&j[3], &mat_axpy(tangent, m.h, &t3));
        each4(|r| {
            each4(|q| {
                tangent[r][q] + m.h6 * (t1[r][q] + 2.0 * t2[r][q] + 2.0 * t3[r][q] + t4[r][q])
            })
        })
    }

    /// One step like [`Rk4Member::step_with_tangent`] (the same state and tangent, bit for
    /// bit), also carrying the derivatives `sensitivities` of the state by logarithmic
    /// forcing parameters (`d y / d ln f`, `d y / d ln phi0`) through the same stages:
    /// each stage's `J(y_s)` applied to the stage state's derivative, plus the stage
    /// rate's own dependence on the parameter (the ground input and, for the frequency,
    /// the step `h = T/N`), so the result is the exact derivative of the discrete step.
    #[inline(always)]
    pub fn step_with_tangent_and_parameters<const P: usize>(
        &self,
        y: &State,
        tangent: &Matrix,
        sensitivities: &[State; P],
        parameters: &[ForcingParameter; P],
        i: u32,
    ) -> (State, Matrix, [State; P]) {
        let (k1, st, j) = self.stages_and_jacobians(y, i);
        let next_tangent = self.carry_tangent(tangent, &j);
        let next_sensitivities =
            self.carry_parameters((y, &k1, i), &st, &j, sensitivities, parameters);
        (st.next, next_tangent, next_sensitivities)
    }

    /// [`Rk4Member::step_with_tangent_and_parameters`] without the tangent matrix (the same
    /// state and derivatives, bit for bit).
    #[inline(always)]
    pub fn step_with_parameters<const P: usize>(
        &self,
        y: &State,
        sensitivities: &[State; P],
        parameters: &[ForcingParameter; P],
        i: u32,
    ) -> (State, [State; P]) {
        let (k1, st, j) = self.stages_and_jacobians(y, i);
        let next_sensitivities =
            self.carry_parameters((y, &k1, i), &st, &j, sensitivities, parameters);
        (st.next, next_sensitivities)
    }

    /// The parameter derivatives through step `i` from `y` with first rate `k1`, stages
    /// `st` and stage Jacobians `j`.
    #[inline(always)]
    fn carry_parameters<const P: usize>(
        &self,
        (y, k1, i): (&State, &State, u32),
        st: &Stages,
        j: &[Matrix; 4],
        sensitivities: &[State; P],
        parameters: &[ForcingParameter; P],
    ) -> [State; P] {
        let c = &self.coeffs;
        let m = &self.member;
        // The ground at the stages: the step's start, middle (twice) and end.
        let ground = [
            self.ground(2 * i as usize),
            (st.phim, st.phidm),
            (st.phim, st.phidm),
            (st.phi1, st.phid1),
        ];
        let states = [y, &st.y2, &st.y3, &st.y4];
        let g: [(f64, f64); 4] =
            each4(|s| ground_sensitivity_of(c, states[s], ground[s].0, ground[s].1));
        let rates = [k1, &st.k2, &st.k3, &st.k4];
        // A loop, not `std::array::from_fn`, whose closure stays an out-of-line call here.
        let mut next = *sensitivities;
        for (q, out) in next.iter_mut().enumerate() {
            let s = &sensitivities[q];
            let (dh, dphi0, dphid) = parameters[q].log_rates();
            // A stage's derivative: J applied to its state's, plus the rate's own
            // dependence on the parameter (the ground input, through the wheel's
            // acceleration).
            let stage = |k: usize, v: &State| {
                let mut d = jac_vec(&j[k], v);
                d[3] += g[k].0 * dphi0 * ground[k].0 + g[k].1 * dphid * ground[k].1;
                d
            };
            // d(a k)/dq = a (dh k + dk/dq) for the stage steps a = h/2, h, h/6 (all
            // proportional to h).
            let d1 = stage(0, s);
            let d2 = stage(1, &each4(|r| s[r] + m.hh * (dh * rates[0][r] + d1[r])));
            let d3 = stage(2, &each4(|r| s[r] + m.hh * (dh * rates[1][r] + d2[r])));
            let d4 = stage(3, &each4(|r| s[r] + m.h * (dh * rates[2][r] + d3[r])));
            *out = each4(|r| {
                s[r] + m.h6
                    * (dh * (k1[r] + 2.0 * st.k2[r] + 2.0 * st.k3[r] + st.k4[r])
                        + (d1[r] + 2.0 * d2[r] + 2.0 * d3[r] + d4[r]))
            });
        }
        next
    }

    /// One step like [`Rk4Member::step_with_forces`] (the same state and forces, bit for
    /// bit), also carrying each tangent column of `columns` (`d y / d y0` applied to a
    /// direction) through the step's stages as [`Rk4Member::step_with_tangent`] carries
    /// the columns of its matrix (the same result, column by column). The ensemble
    /// engines carry the monodromy's four columns and a Lyapunov vector this way.
    #[inline(always)]
    pub fn step_with_forces_and_tangents(
        &self,
        y: &State,
        i: u32,
        columns: &mut [State],
    ) -> (State, Forces) {
        let c = &self.coeffs;
        let m = &self.member;
        let (phi0, phid0) = self.ground(2 * i as usize);
        let f = c.forces(y, phi0, phid0);
        let k1 = [y[1], f.body_acc, y[3], f.wheel_acc];
        let Stages {
            y2,
            y3,
            y4,
            phim,
            phidm,
            phi1,
            phid1,
            next,
            ..
        } = self.stages(y, &k1, i);
        if !columns.is_empty() {
            let j1 = jacobian_of(c, y, phi0, phid0);
            let j2 = jacobian_of(c, &y2, phim, phidm);
            let j3 = jacobian_of(c, &y3, phim, phidm);
            let j4 = jacobian_of(c, &y4, phi1, phid1);
            for v in columns.iter_mut() {
                let t1 = jac_vec(&j1, v);
                let t2 = jac_vec(&j2, &axpy(v, m.hh, &t1));
                let t3 = jac_vec(&j3, &axpy(v, m.hh, &t2));
                let t4 = jac_vec(&j4, &axpy(v, m.h, &t3));
                *v = each4(|r| v[r] + m.h6 * (t1[r] + 2.0 * t2[r] + 2.0 * t3[r] + t4[r]));
            }
        }
        (next, f)
    }

    /// The stage states of step `i` from `y` and its first rate `k1`, as
    /// rk4_step_from_k1 forms them (the same state, bit for bit), for the tangent steps,
    /// which evaluate the Jacobian at each.
    #[inline(always)]
    fn stages(&self, y: &State, k1: &State, i: u32) -> Stages {
        let c = &self.coeffs;
        let m = &self.member;
        let j = 2 * i as usize;
        let (phim, phidm) = self.ground(j + 1);
        let (phi1, phid1) = self.ground(j + 2);
        let y2 = axpy(y, m.hh, k1);
        let k2 = c.derivative(&y2, phim, phidm);
        let y3 = axpy(y, m.hh, &k2);
        let k3 = c.derivative(&y3, phim, phidm);
        let y4 = axpy(y, m.h, &k3);
        let k4 = c.derivative(&y4, phi1, phid1);
        let next = each4(|r| y[r] + m.h6 * (k1[r] + 2.0 * k2[r] + 2.0 * k3[r] + k4[r]));
        Stages {
            y2,
            y3,
            y4,
            k2,
            k3,
            k4,
            phim,
            phidm,
            phi1,
            phid1,
            next,
        }
    }

    /// True when the state is not finite or |x1| or |x2| exceeds the runaway limit.
    #[inline(always)]
    pub fn is_runaway(&self, y: &State) -> bool {
        is_runaway(y, self.limit)
    }

    /// Integrates `periods` forcing periods from `y0` at `t = 0`, calling `observer` after
    /// every step and at every period end. Stops at the first runaway state; `y` then
    /// holds the last good state.
    #[inline]
    pub fn run(&self, y: &mut State, periods: u64, observer: &mut impl Observer) -> MemberStatus {
        let n = self.steps_per_period();
        let mut step_index: u64 = 0;
        for k in 0..periods {
            for i in 0..n {
                let next = self.step(y, i);
                if self.is_runaway(&next) {
                    return MemberStatus::Diverged { period: k };
                }
                *y = next;
                let (phi, phid) = self.ground(2 * (i as usize + 1));
                observer.step(step_index, y, phi, phid);
                step_index += 1;
            }
            observer.period_end(k + 1, y);
        }
        MemberStatus::Ok
    }
}

/// The stage states of one RK4 step, the ground at its middle and end (m), and the state
/// it ends on.
struct Stages {
    y2: State,
    y3: State,
    y4: State,
    /// The rates at the second, third and fourth stage states.
    k2: State,
    k3: State,
    k4: State,
    /// Ground displacement (m) and velocity (m/s) at the step's middle and end.
    phim: f64,
    phidm: f64,
    phi1: f64,
    phid1: f64,
    next: State,
}

/// The classical RK4 step shared by every engine: `rate(y, j)` is the derivative at
/// half-step `j` of the period, and step `i` uses `j = 2i, 2i+1, 2i+1, 2i+2`. The update
/// is `y + h6 (k1 + 2 k2 + 2 k3 + k4)`, summed left to right, as in the GPU kernel.
#[inline(always)]
pub fn rk4_step(
    y: &State,
    i: u32,
    h: f64,
    hh: f64,
    h6: f64,
    rate: impl Fn(&State, usize) -> State,
) -> State {
    let k1 = rate(y, 2 * i as usize);
    rk4_step_from_k1(y, &k1, i, h, hh, h6, rate)
}

/// [`rk4_step`] with the first stage `k1 = rate(y, 2i)` already evaluated (the ensemble
/// engines evaluate it once for both the step and the observables at `y`).
#[inline(always)]
pub fn rk4_step_from_k1(
    y: &State,
    k1: &State,
    i: u32,
    h: f64,
    hh: f64,
    h6: f64,
    rate: impl Fn(&State, usize) -> State,
) -> State {
    let j = 2 * i as usize;
    let k2 = rate(&axpy(y, hh, k1), j + 1);
    let k3 = rate(&axpy(y, hh, &k2), j + 1);
    let k4 = rate(&axpy(y, h, &k3), j + 2);
    each4(|c| y[c] + h6 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]))
}

/// `a b` for 4x4 matrices.
#[inline(always)]
pub fn mat_mul(a: &Matrix, b: &Matrix) -> Matrix {
    each4(|r| {
        each4(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c] + a[r][3] * b[3][c])
    })
}

/// `j b` for a Jacobian of the model's shape ([`jacobian_of`]: rows 0 and 2 are the unit
/// rows e1 and e3, the rates of x1 and x2 being v1 and v2): rows 0 and 2 are rows 1 and 3
/// of `b`, rows 1 and 3 summed as [`mat_mul`] sums them. The same values as `mat_mul` for
/// finite `b` (its products with the zeros add nothing), at half its cost.
#[inline(always)]
fn jac_mul(j: &Matrix, b: &Matrix) -> Matrix {
    debug_assert!(j[0] == [0.0, 1.0, 0.0, 0.0] && j[2] == [0.0, 0.0, 0.0, 1.0]);
    let row = |r: usize| {
        each4(|c| j[r][0] * b[0][c] + j[r][1] * b[1][c] + j[r][2] * b[2][c] + j[r][3] * b[3][c])
    };
    [b[1], row(1), b[3], row(3)]
}

/// `j v` for a Jacobian of the model's shape, as [`jac_mul`] for one column.
#[inline(always)]
fn jac_vec(j: &Matrix, v: &State) -> State {
    debug_assert!(j[0] == [0.0, 1.0, 0.0, 0.0] && j[2] == [0.0, 0.0, 0.0, 1.0]);
    let row = |r: usize| j[r][0] * v[0] + j[r][1] * v[1] + j[r][2] * v[2] + j[r][3] * v[3];
    [v[1], row(1), v[3], row(3)]
}

/// `y + a k` for 4x4 matrices.
#[inline(always)]
fn mat_axpy(y: &Matrix, a: f64, k: &Matrix) -> Matrix {
    each4(|r| each4(|c| y[r][c] + a * k[r][c]))
}

#[inline(always)]
fn axpy(y: &State, a: f64, k: &State) -> State {
    [
        y[0] + a * k[0],
        y[1] + a * k[1],
        y[2] + a * k[2],
        y[3] + a * k[3],
    ]
}

/// `[f(0), f(1), f(2), f(3)]`: `std::array::from_fn` for the four state components,
/// written out so that it always inlines (`from_fn` stayed an out-of-line call in the
/// tangent steps, a tenth of a map's profile).
#[inline(always)]
fn each4<T>(f: impl Fn(usize) -> T) -> [T; 4] {
    [f(0), f(1), f(2), f(3)]
}
