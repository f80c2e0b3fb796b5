//! Standard error of a mean from batch means: the window is cut into equal batches, each
//! batch gives one value, and the spread of those values (not of the correlated samples
//! inside them) gives the error of their mean.

use crate::math::Real;

/// Standard error of the mean of `values` (batch means): s / √n with s the sample standard
/// deviation. `None` with fewer than two values.
pub fn standard_error(values: &[Real]) -> Option<Real> {
    let n = values.len();
    if n < 2 {
        return None;
    }
    let mean = values.iter().sum::<Real>() / n as Real;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<Real>() / (n - 1) as Real;
    Some((var / n as Real).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_standard_error_is_the_spread_over_root_n() {
        // Mean 2.5, sample variance 5/3, n = 4: √(5/12).
        let se = standard_error(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((se - (5.0f64 / 12.0).sqrt()).abs() < 1e-12, "{se}");
        assert_eq!(standard_error(&[7.0, 7.0, 7.0]), Some(0.0));
        assert_eq!(standard_error(&[1.0]), None);
    }
}
