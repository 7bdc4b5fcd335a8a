//! Floquet multipliers: the eigenvalues of a monodromy matrix, in a fixed order.

use nalgebra::{Complex, Matrix4};

use crate::model::Matrix;

/// The eigenvalues of the monodromy `m`, largest modulus first (ties: positive imaginary
/// part first, so a complex pair comes as `a + bi, a - bi`).
pub fn multipliers(m: &Matrix) -> [Complex<f64>; 4] {
    let a = Matrix4::from_fn(|r, c| m[r][c]);
    let e = a.complex_eigenvalues();
    let mut v: Vec<Complex<f64>> = e.iter().copied().collect();
    v.sort_by(|p, q| q.norm().total_cmp(&p.norm()).then(q.im.total_cmp(&p.im)));
    [v[0], v[1], v[2], v[3]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorted_by_modulus_pairs_together() {
        // A rotation-scaling block (0.9 e^{+-i 0.5}) and two reals, -0.95 and 0.1.
        let (r, t) = (0.9f64, 0.5f64);
        let m: Matrix = [
            [r * t.cos(), -r * t.sin(), 0.0, 0.0],
            [r * t.sin(), r * t.cos(), 0.0, 0.0],
            [0.0, 0.0, -0.95, 0.0],
            [0.0, 0.0, 0.0, 0.1],
        ];
        let mu = multipliers(&m);
        assert!((mu[0].re + 0.95).abs() < 1e-14 && mu[0].im == 0.0);
        assert!((mu[1].norm() - 0.9).abs() < 1e-14 && mu[1].im > 0.0);
        assert!((mu[2] - mu[1].conj()).norm() < 1e-14);
        assert!((mu[3].re - 0.1).abs() < 1e-14);
    }
}
