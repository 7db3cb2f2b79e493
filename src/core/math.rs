//! Fixed-size linear-algebra aliases and the paper's signed power `sig^a`.

/// A 6-vector: `[x, y, z, phi, theta, psi]` or `[u, v, w, p, q, r]`.
pub type Vector6 = nalgebra::SVector<f64, 6>;
/// A 6×6 matrix.
pub type Matrix6 = nalgebra::SMatrix<f64, 6, 6>;
/// A 3-vector.
pub type Vector3 = nalgebra::Vector3<f64>;
/// A 3×3 matrix.
pub type Matrix3 = nalgebra::Matrix3<f64>;

/// `sig^a(x) = |x|^a sign(x)` for a scalar; `sig^a(0) = 0` for every `a`, so
/// negative exponents never produce an infinity at the origin.
#[inline]
pub fn sig(x: f64, a: f64) -> f64 {
    if x == 0.0 {
        0.0
    } else {
        x.abs().powf(a).copysign(x)
    }
}

/// Element-wise `sig^a` on a 6-vector.
#[inline]
pub fn sig6(x: &Vector6, a: f64) -> Vector6 {
    x.map(|xi| sig(xi, a))
}

/// `m^a` for `m >= 0`, with exact fast paths for the exponents the laws use
/// most (0, 0.5, 1, 1.5, 2: `sqrt` is correctly rounded, `powf` is ~5x slower).
#[inline]
pub fn pow_abs(m: f64, a: f64) -> f64 {
    if a == 0.5 {
        m.sqrt()
    } else if a == 1.0 {
        m
    } else if a == 1.5 {
        m * m.sqrt()
    } else if a == 2.0 {
        m * m
    } else if a == 0.0 {
        1.0
    } else {
        m.powf(a)
    }
}

/// Element-wise sign with `sign(0) = 0`.
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// The skew-symmetric cross-product matrix `S(a)` with `S(a) b = a × b`.
#[inline]
pub fn skew(a: &Vector3) -> Matrix3 {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sig_is_odd_and_zero_safe() {
        assert_eq!(sig(0.0, -0.2), 0.0);
        assert_eq!(sig(-4.0, 0.5), -2.0);
        assert_eq!(sig(4.0, 0.5), 2.0);
    }

    #[test]
    fn pow_abs_matches_powf() {
        for m in [0.0, 1e-300, 0.3, 2.0, 1e100] {
            for a in [0.0, 0.5, 1.0, 1.5, 2.0, 0.7, 1.1] {
                let want = f64::powf(m, a);
                let got = pow_abs(m, a);
                assert!(
                    (got - want).abs() <= 1e-15 * want.abs(),
                    "{m}^{a}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(1.0, -2.0, 3.0);
        let b = Vector3::new(0.5, 4.0, -1.0);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-12);
    }
}
