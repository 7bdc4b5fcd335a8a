//! The stroboscopic map of a branch in scaled unknowns, and its derivatives.

use super::{BranchPoint, ContinuationSpec, Parameter};
use crate::error::{QcarError, Result};
use crate::integrate::tangent::{
    ForcingParameter, monodromy, monodromy_with_parameters, parameter_derivatives,
};
use crate::integrate::{ForcingTable, MemberStatus, Rk4Member};
use crate::model::{Coefficients, Excitation, Matrix, State, VehicleParams};
use crate::studies::orbit::{multipliers, orbit_extremes};

/// The stroboscopic map `P^K` of the branch in scaled unknowns: `G(z, lambda) =
/// S P(S^-1 z) - z` with `S` the scales at `lambda`.
pub(in crate::studies) struct ScaledMap {
    vehicle: VehicleParams,
    coeffs: Coefficients,
    parameter: Parameter,
    pub(in crate::studies) period: u64,
    pub(in crate::studies) table: ForcingTable,
    /// How the parameter derivatives are run.
    pub(in crate::studies) derivatives: Derivatives,
}

/// How [`ScaledMap::evaluate_with_derivatives`] runs: both give the same values, bit for
/// bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(in crate::studies) enum Derivatives {
    /// The monodromy in one run, the state with the parameter derivatives in another,
    /// side by side: on idle cores it takes the monodromy's time (for a lone branch).
    Beside,
    /// One run carries the state, the monodromy and the derivatives: the least work, for
    /// callers that keep every core busy with other branches (a map's rows).
    Fused,
}

/// `G`, its Jacobian in `z` and the orbit's monodromy at one point.
pub(in crate::studies) struct Evaluation {
    pub(in crate::studies) g: State,
    pub(in crate::studies) dg: Matrix,
    pub(in crate::studies) monodromy: Matrix,
}

impl ScaledMap {
    /// The map of `vehicle`'s period-`period` orbits with `n` steps per period, whose
    /// one-parameter forms vary `parameter`.
    pub(in crate::studies) fn with(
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

    pub(super) fn new(spec: &ContinuationSpec, n: u32, period: usize) -> Self {
        Self::with(&spec.vehicle, spec.parameter, n, period)
    }

    pub(super) fn excitation(&self, lambda: f64) -> Excitation {
        self.parameter.excitation(lambda.exp())
    }

    /// The scales `(phi0, phi0 w, phi0, phi0 w)` of a forcing.
    fn scales_at(e: &Excitation) -> State {
        let v = e.velocity_amplitude();
        [e.phi0, v, e.phi0, v]
    }

    pub(in crate::studies) fn to_state_at(&self, z: &State, e: &Excitation) -> State {
        let s = Self::scales_at(e);
        std::array::from_fn(|c| z[c] * s[c])
    }

    pub(in crate::studies) fn to_scaled_at(&self, y: &State, e: &Excitation) -> State {
        let s = Self::scales_at(e);
        std::array::from_fn(|c| y[c] / s[c])
    }

    pub(super) fn to_scaled(&self, y: &State, lambda: f64) -> State {
        self.to_scaled_at(y, &self.excitation(lambda))
    }

    fn ran_away(e: &Excitation) -> QcarError {
        QcarError::Integration(format!(
            "the orbit ran away at f = {} Hz, phi0 = {} m",
            e.f, e.phi0
        ))
    }

    /// `G`, `dG/dz` and the monodromy at a forcing.
    pub(in crate::studies) fn evaluate_at(&self, z: &State, e: &Excitation) -> Result<Evaluation> {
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

    /// `G`, `dG/dz`, the monodromy and `dG/dq` for each logarithmic forcing parameter `q`
    /// of `parameters`, at a forcing: the derivatives of the discrete map itself (carried
    /// through the RK4 stages, in the monodromy's run or beside it, see [`Derivatives`]),
    /// with the scales' own dependence on `q`.
    pub(in crate::studies) fn evaluate_with_derivatives<const P: usize>(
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
    pub(super) fn evaluate_with_parameter_derivative(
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
    pub(in crate::studies) fn point_at(
        &self,
        z: &State,
        e: &Excitation,
        monodromy: &Matrix,
    ) -> BranchPoint {
        let y = self.to_state_at(z, e);
        let member = Rk4Member::new(&self.vehicle, e, &self.table);
        let samples = orbit_extremes(&member, &self.coeffs, &y, self.period);
        let x = samples.extrema;
        BranchPoint {
            excitation: *e,
            period: self.period as usize,
            fixed_point: y,
            min: x.min,
            max: x.max,
            contact_lost_fraction: samples.contact_lost_fraction,
            lift_off_margin: samples.lift_off_margin,
            multipliers: multipliers(monodromy),
            steps_per_period: self.table.steps_per_period(),
        }
    }

    pub(super) fn point(&self, z: &State, lambda: f64, monodromy: &Matrix) -> BranchPoint {
        self.point_at(z, &self.excitation(lambda), monodromy)
    }
}
