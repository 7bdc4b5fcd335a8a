//! Integrators: the f64 reference RK4 on the phase grid every member with the same `N`
//! shares (SI and dimensionless forms), the rule that picks `N`, an adaptive DOP853
//! used as an independent accuracy reference, and RK4 on a road table with the ride
//! metrics (`road`).

pub mod dimensionless;
pub mod dop853;
pub mod forcing;
pub mod rk4;
pub mod road;
pub mod tangent;

/// Defines the function it wraps, whose body runs compiled for AVX2 where the CPU has
/// it (a copy of the body in a `#[target_feature]` function, chosen by run-time
/// detection), else for the build's baseline. AVX2 without FMA: the same IEEE operations
/// in the same order (Rust never fuses a multiply and an add by itself), so the results
/// are the same bit for bit; the three-operand instructions and wider registers only cut
/// the register traffic of these long scalar loops (half the baseline build's
/// instructions were register moves). Arguments must be plain names (no patterns) and
/// generics const parameters only.
macro_rules! with_avx2 {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident $(<$(const $c:ident: $ct:ty),*>)? ($($arg:ident: $ty:ty),* $(,)?)
            -> $ret:ty $body:block
    ) => {
        $(#[$meta])*
        $vis fn $name $(<$(const $c: $ct),*>)? ($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn avx2 $(<$(const $c: $ct),*>)? ($($arg: $ty),*) -> $ret $body
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (just detected).
                return unsafe { avx2 $(::<$($c),*>)? ($($arg),*) };
            }
            $body
        }
    };
}
pub(crate) use with_avx2;

pub use dop853::Dop853Options;
pub use forcing::ForcingTable;
pub use rk4::{MemberConstants, Rk4Member};

use crate::error::{QcarError, Result};
use crate::model::{Excitation, State, VehicleParams, linear};

/// How a member's integration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemberStatus {
    /// All requested periods were integrated.
    Ok,
    /// The state ran away (non-finite, or |x1| or |x2| above `1e6 L`) during forcing
    /// period `period` (0-based: the interval `[period T, (period + 1) T)`).
    Diverged {
        /// 0-based index of the forcing period in which the runaway happened.
        period: u64,
    },
}

impl MemberStatus {
    /// `ok` or `diverged`, as written to CSV.
    pub fn label(&self) -> &'static str {
        match self {
            MemberStatus::Ok => "ok",
            MemberStatus::Diverged { .. } => "diverged",
        }
    }
}

/// Receives the trajectory of a reference run.
pub trait Observer {
    /// After global step `n` (0-based): `y` at `t = (n + 1) h`, with the ground input
    /// `phi` (m) and `phid` (m/s) at that time.
    fn step(&mut self, _n: u64, _y: &State, _phi: f64, _phid: f64) {}
    /// At the end of forcing period `k` (`k >= 1`): the stroboscopic point `y(kT)`.
    fn period_end(&mut self, _k: u64, _y: &State) {}
}

/// An observer that ignores everything.
impl Observer for () {}

/// Smallest number of RK4 steps per forcing period any engine accepts.
pub const MIN_STEPS_PER_PERIOD: u32 = 4;

/// Largest number of RK4 steps per forcing period any engine accepts (a forcing table
/// holds `2N` entries per distinct `N`, and a period of 2^24 steps is already 16 million
/// member-steps).
pub const MAX_STEPS_PER_PERIOD: u32 = 1 << 24;

/// Checks a step count as the user gave it (`field` names it in errors) and returns it.
pub fn checked_steps_per_period(field: &str, n: u64) -> Result<u32> {
    if (MIN_STEPS_PER_PERIOD as u64..=MAX_STEPS_PER_PERIOD as u64).contains(&n) {
        Ok(n as u32)
    } else {
        Err(QcarError::invalid(
            field,
            n,
            format!(">= {MIN_STEPS_PER_PERIOD} and <= {MAX_STEPS_PER_PERIOD}"),
        ))
    }
}

/// Smallest number of steps per forcing period of the default rule.
pub const DEFAULT_MIN_STEPS_PER_PERIOD: u32 = 400;

/// Steps per period of the fastest linear mode in the default rule.
pub const STEPS_PER_FAST_PERIOD: f64 = 60.0;

/// The default number of RK4 steps per forcing period:
/// `N = max(N_min, ceil(60 f_fast / f))`, `f_fast` the largest undamped natural frequency
/// `|lambda|/(2 pi)` of the linearised model (11.80 Hz for the case study).
pub fn default_steps_per_period(params: &VehicleParams, f: f64, n_min: u32) -> Result<u32> {
    let f_fast = linear::fastest_mode_hz(params)?;
    Ok(steps_for_fast_mode(f_fast, f, n_min))
}

/// What a forcing frequency too low for the default step rule must be, in words: at
/// least the frequency (Hz) at which a period of a vehicle whose fastest mode is `f_fast`
/// (Hz) takes [`MAX_STEPS_PER_PERIOD`] steps.
pub fn slowest_forcing_text(f_fast: f64) -> String {
    let lowest = STEPS_PER_FAST_PERIOD * f_fast / MAX_STEPS_PER_PERIOD as f64;
    // Four digits, rounded up: the bound as written is allowed.
    let unit = 10f64.powi(lowest.log10().floor() as i32 - 3);
    format!(
        ">= {:.3e} Hz for this vehicle (a period of the forcing takes at most {MAX_STEPS_PER_PERIOD} RK4 steps)",
        (lowest / unit).ceil() * unit
    )
}

/// The default rule given the fastest mode `f_fast` (Hz) and forcing frequency `f` (Hz).
pub fn steps_for_fast_mode(f_fast: f64, f: f64, n_min: u32) -> u32 {
    let n = (STEPS_PER_FAST_PERIOD * f_fast / f).ceil();
    // Clamp before converting: an absurdly small f must not wrap around.
    let n = if n.is_finite() {
        n.min(u32::MAX as f64)
    } else {
        0.0
    } as u32;
    n.max(n_min)
}

/// Reference RK4 run collecting the stroboscopic points `y(kT)`, `k = 0..=periods`
/// (fewer if the member diverges).
pub fn strobe_rk4(
    params: &VehicleParams,
    exc: &Excitation,
    y0: State,
    steps_per_period: u32,
    periods: u64,
) -> (Vec<State>, MemberStatus) {
    struct Strobe(Vec<State>);
    impl Observer for Strobe {
        fn period_end(&mut self, _k: u64, y: &State) {
            self.0.push(*y);
        }
    }
    let table = ForcingTable::new(steps_per_period);
    let member = Rk4Member::new(params, exc, &table);
    let mut points = Strobe(vec![y0]);
    let mut y = y0;
    let status = member.run(&mut y, periods, &mut points);
    (points.0, status)
}
