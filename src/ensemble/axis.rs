//! Parameter axes of ensembles: `n` values from `lo` to `hi`, evenly or log-spaced, the
//! frequency grids of sweeps and the axes of maps.

use crate::error::{QcarError, Result};

/// Most values on one axis: 2^28 members at some 250 bytes of host memory each are
/// 64 GiB already, and a count beyond `usize`'s range must be an error, not an
/// allocation abort.
pub const MAX_AXIS_POINTS: usize = 1 << 28;

/// Checks the number of values `n` of an axis (named `count` in errors): 1 to
/// [`MAX_AXIS_POINTS`].
pub fn check_axis_count(count: &str, n: usize) -> Result<()> {
    if n == 0 {
        return Err(QcarError::invalid(count, n, ">= 1"));
    }
    if n > MAX_AXIS_POINTS {
        return Err(QcarError::invalid(
            count,
            n,
            format!(
                "<= {MAX_AXIS_POINTS} (2^28: the members alone would need more than 64 GiB; split a larger run into shards)"
            ),
        ));
    }
    Ok(())
}

/// `n` values from `lo` to `hi`, evenly or log-spaced (ends included, exactly). `name`
/// names the axis (errors speak of `NAME_min`, `NAME_max`) and `count` its number of
/// values.
pub fn axis(name: &str, count: &str, lo: f64, hi: f64, n: usize, log: bool) -> Result<Vec<f64>> {
    if !lo.is_finite() {
        return Err(QcarError::invalid(format!("{name}_min"), lo, "finite"));
    }
    if !hi.is_finite() {
        return Err(QcarError::invalid(format!("{name}_max"), hi, "finite"));
    }
    check_axis_count(count, n)?;
    if n > 1 && hi <= lo {
        return Err(QcarError::invalid(
            format!("{name}_max"),
            hi,
            format!("> {name}_min = {lo} (an empty range)"),
        ));
    }
    if log && lo <= 0.0 {
        return Err(QcarError::invalid(
            format!("{name}_min"),
            lo,
            "> 0 on a log axis",
        ));
    }
    Ok((0..n)
        .map(|i| {
            if n == 1 {
                lo
            } else if i == n - 1 {
                hi
            } else {
                let s = i as f64 / (n - 1) as f64;
                if log {
                    lo * (hi / lo).powf(s)
                } else {
                    lo + (hi - lo) * s
                }
            }
        })
        .collect())
}

/// `n` frequencies from `f_min` to `f_max` (Hz, both > 0), evenly or log-spaced.
pub fn frequency_grid(f_min: f64, f_max: f64, n: usize, log: bool) -> Result<Vec<f64>> {
    for (name, v) in [("f_min", f_min), ("f_max", f_max)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(QcarError::invalid(name, v, "finite and > 0 (Hz)"));
        }
    }
    axis("f", "n", f_min, f_max, n, log)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_are_exact_and_log_steps_equal() {
        let v = axis("f", "n", 0.3, 30.0, 7, true).unwrap();
        assert_eq!((v[0], v[6]), (0.3, 30.0));
        let ratios: Vec<f64> = v.windows(2).map(|w| w[1] / w[0]).collect();
        for r in &ratios {
            assert!((r / 100f64.powf(1.0 / 6.0) - 1.0).abs() < 1e-12);
        }
        assert_eq!(
            axis("y", "ny", -2.0, 2.0, 5, false).unwrap(),
            [-2.0, -1.0, 0.0, 1.0, 2.0]
        );
    }

    #[test]
    fn bad_axes_name_their_end() {
        let e = axis("y", "ny", 2.0, 1.0, 3, false).unwrap_err().to_string();
        assert!(e.contains("invalid y_max = 1"), "{e}");
        let e = axis("y", "ny", 0.0, 1.0, 3, true).unwrap_err().to_string();
        assert!(e.contains("invalid y_min = 0"), "{e}");
        let e = axis("f", "nf", 1.0, 2.0, 0, true).unwrap_err().to_string();
        assert!(e.contains("invalid nf = 0"), "{e}");
    }
}
