//! The ankle transmission of Digit: desired toe pitch and roll to the
//! toe-A/B motor targets that produce them through the ankle's closed
//! chain, as a polynomial fitted to MuJoCo's solution of that chain (see
//! `melp.digit.kinematics`).
//!
//! The right ankle is the mirror image of the left one:
//! `[A, B]_right(pitch, roll) = -[A, B]_left(-pitch, -roll)` (toe-A stays
//! toe-A; see [`crate::kinematics`] for why).

use crate::kinematics::{mirror_joints, Side};
use slip_core::error::{finite, length, MelpError, Result};

/// Highest total degree of the ankle-transmission polynomial.
pub const MAX_ANKLE_DEGREE: usize = 8;

/// Number of monomials of total degree `<= degree` in two variables.
pub const fn ankle_terms(degree: usize) -> usize {
    (degree + 1) * (degree + 2) / 2
}

/// The monomials of total degree `<= degree` (at most [`MAX_ANKLE_DEGREE`])
/// of pitch `p` and roll `r` into `out` (`ankle_terms(degree)` entries), in
/// the order `1, p, r, p², p r, r², p³, p² r, p r², r³, ...`: for each total
/// degree `k = 0..=degree`, `p^(k-j) r^j` for `j = 0..=k`, each power a
/// product of repeated multiplications. The one statement of this order:
/// the fit in Python (`melp.digit.kinematics`) uses it through the bindings.
pub fn monomials(p: f64, r: f64, degree: usize, out: &mut [f64]) {
    assert!(degree <= MAX_ANKLE_DEGREE && out.len() == ankle_terms(degree));
    let mut p_pow = [1.0; MAX_ANKLE_DEGREE + 1];
    let mut r_pow = [1.0; MAX_ANKLE_DEGREE + 1];
    for k in 1..=degree {
        p_pow[k] = p_pow[k - 1] * p;
        r_pow[k] = r_pow[k - 1] * r;
    }
    let mut t = 0;
    for k in 0..=degree {
        for j in 0..=k {
            out[t] = p_pow[k - j] * r_pow[j];
            t += 1;
        }
    }
}

/// The design matrix of a fit: for each sample `(pitch[i], roll[i])` (rad,
/// finite) the row of its [`monomials`], row-major (`n × ankle_terms(degree)`).
pub fn monomial_rows(pitch: &[f64], roll: &[f64], degree: usize) -> Result<Vec<f64>> {
    if degree > MAX_ANKLE_DEGREE {
        return Err(MelpError::Invalid {
            name: "degree",
            message: format!("must be <= {MAX_ANKLE_DEGREE}, got {degree}"),
        });
    }
    length("roll", roll.len(), pitch.len())?;
    finite("pitch", pitch)?;
    finite("roll", roll)?;
    let n_terms = ankle_terms(degree);
    let mut rows = vec![0.0; pitch.len() * n_terms];
    for ((p, r), row) in pitch.iter().zip(roll).zip(rows.chunks_exact_mut(n_terms)) {
        monomials(*p, *r, degree, row);
    }
    Ok(rows)
}

/// The left ankle's transmission: desired toe pitch and roll (rad) to
/// toe-A and toe-B motor joint targets (rad), a polynomial of total degree
/// `d` in two variables fitted to the closed-chain model.
///
/// Coefficient row `t` multiplies monomial `t` of [`monomials`], with `p`
/// the pitch and `r` the roll; column 0 gives toe-A, column 1 toe-B.
/// Inputs are clamped to the fitted box `pitch_range` × `roll_range` first.
#[derive(Debug, Clone, PartialEq)]
pub struct AnkleTransmission {
    degree: usize,
    coefficients: Vec<[f64; 2]>,
    pitch_range: [f64; 2],
    roll_range: [f64; 2],
}

fn range(name: &'static str, r: [f64; 2]) -> Result<[f64; 2]> {
    finite(name, &r)?;
    if r[0] > r[1] {
        return Err(MelpError::Invalid {
            name,
            message: format!("lo {} > hi {}", r[0], r[1]),
        });
    }
    Ok(r)
}

impl AnkleTransmission {
    /// Checks and stores the fit: `coefficients` has `(d+1)(d+2)/2` rows
    /// for a total degree `d <= MAX_ANKLE_DEGREE`, all finite; each range
    /// is finite with `lo <= hi`.
    pub fn new(
        coefficients: Vec<[f64; 2]>,
        pitch_range: [f64; 2],
        roll_range: [f64; 2],
    ) -> Result<Self> {
        let degree = (0..=MAX_ANKLE_DEGREE).find(|&d| ankle_terms(d) == coefficients.len());
        let Some(degree) = degree else {
            return Err(MelpError::Invalid {
                name: "coefficients",
                message: format!(
                    "needs (d+1)(d+2)/2 rows for a degree d <= {MAX_ANKLE_DEGREE} (1, 3, 6, 10, 15, ...), got {}",
                    coefficients.len()
                ),
            });
        };
        finite("coefficients", coefficients.as_flattened())?;
        Ok(Self {
            degree,
            coefficients,
            pitch_range: range("pitch_range", pitch_range)?,
            roll_range: range("roll_range", roll_range)?,
        })
    }

    /// Total degree of the polynomial.
    pub fn degree(&self) -> usize {
        self.degree
    }

    /// The coefficient rows (see the type's docs for the order).
    pub fn coefficients(&self) -> &[[f64; 2]] {
        &self.coefficients
    }

    /// `pitch_range` and `roll_range` (rad).
    pub fn domain(&self) -> ([f64; 2], [f64; 2]) {
        (self.pitch_range, self.roll_range)
    }

    /// `[toe_A, toe_B]` motor joint targets (rad) of the left ankle for toe
    /// pitch `pitch` and roll `roll` (rad). Allocation-free.
    pub fn motor_targets(&self, pitch: f64, roll: f64) -> [f64; 2] {
        let p = pitch.clamp(self.pitch_range[0], self.pitch_range[1]);
        let r = roll.clamp(self.roll_range[0], self.roll_range[1]);
        let mut terms = [0.0; ankle_terms(MAX_ANKLE_DEGREE)];
        let terms = &mut terms[..ankle_terms(self.degree)];
        monomials(p, r, self.degree, terms);
        let mut out = [0.0; 2];
        for (c, m) in self.coefficients.iter().zip(terms.iter()) {
            out[0] += c[0] * m;
            out[1] += c[1] * m;
        }
        out
    }

    /// [`motor_targets`](Self::motor_targets) of either ankle, in that
    /// leg's own joint angles: the right one is `-T(-pitch, -roll)`.
    pub fn motor_targets_for(&self, side: Side, pitch: f64, roll: f64) -> [f64; 2] {
        match side {
            Side::Left => self.motor_targets(pitch, roll),
            Side::Right => mirror_joints(&self.motor_targets(-pitch, -roll)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ankle_polynomial_follows_the_documented_monomial_order() {
        // A = 0.1 + p + 2 r + 3 p r ;  B = -r + 0.5 p^2 + r^3
        let mut c = vec![[0.0; 2]; ankle_terms(3)];
        c[0][0] = 0.1;
        c[1][0] = 1.0;
        c[2][0] = 2.0;
        c[4][0] = 3.0;
        c[2][1] = -1.0;
        c[3][1] = 0.5;
        c[9][1] = 1.0;
        let t = AnkleTransmission::new(c, [-1.0, 1.0], [-1.0, 1.0]).unwrap();
        assert_eq!(t.degree(), 3);
        let (p, r) = (0.3, -0.2);
        let [a, b] = t.motor_targets(p, r);
        assert!((a - (0.1 + p + 2.0 * r + 3.0 * p * r)).abs() < 1e-15);
        assert!((b - (-r + 0.5 * p * p + r * r * r)).abs() < 1e-15);
        assert_eq!(t.motor_targets_for(Side::Right, -p, -r), [-a, -b]);
        // clamped to the box
        assert_eq!(t.motor_targets(5.0, r), t.motor_targets(1.0, r));
    }

    #[test]
    fn bad_ankle_fits_name_the_argument() {
        let err = AnkleTransmission::new(vec![[0.0; 2]; 7], [-1.0, 1.0], [-1.0, 1.0]);
        assert!(matches!(
            err,
            Err(MelpError::Invalid {
                name: "coefficients",
                ..
            })
        ));
        let err = AnkleTransmission::new(vec![[0.0; 2]; 6], [1.0, -1.0], [-1.0, 1.0]);
        assert!(matches!(
            err,
            Err(MelpError::Invalid {
                name: "pitch_range",
                ..
            })
        ));
        let err = AnkleTransmission::new(vec![[0.0; 2]; 6], [-1.0, 1.0], [f64::NAN, 1.0]);
        assert!(matches!(
            err,
            Err(MelpError::NonFinite {
                name: "roll_range",
                ..
            })
        ));
    }

    #[test]
    fn design_rows_are_the_monomials_the_transmission_sums() {
        let (p, r) = ([0.3, -0.1], [-0.2, 0.4]);
        let rows = monomial_rows(&p, &r, 2).unwrap();
        let expected = [
            [1.0, 0.3, -0.2, 0.3 * 0.3, 0.3 * -0.2, -0.2 * -0.2],
            [1.0, -0.1, 0.4, -0.1 * -0.1, -0.1 * 0.4, 0.4 * 0.4],
        ];
        assert_eq!(rows, expected.concat());
        let c: Vec<[f64; 2]> = (0..6).map(|t| [t as f64, 1.0 - t as f64]).collect();
        let t = AnkleTransmission::new(c.clone(), [-1.0, 1.0], [-1.0, 1.0]).unwrap();
        let [a, b] = t.motor_targets(p[0], r[0]);
        let dot = |k: usize| rows[..6].iter().zip(&c).map(|(m, c)| m * c[k]).sum::<f64>();
        assert_eq!([a, b], [dot(0), dot(1)]);
        assert!(monomial_rows(&p, &r, MAX_ANKLE_DEGREE + 1).is_err());
        assert!(monomial_rows(&p, &r[..1], 2).is_err());
        assert!(monomial_rows(&[f64::NAN], &[0.0], 2).is_err());
    }
}
