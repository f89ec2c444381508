//! Clarke and Park transforms, in the convention of the report's Eq. 26:
//!
//! ```text
//! [Id]         [cos θ   cos(θ - 2π/3)   cos(θ + 2π/3)] [Ia]
//! [Iq] = 2/3 · [sin θ   sin(θ - 2π/3)   sin(θ + 2π/3)] [Ib]
//! [I0]         [1/2     1/2             1/2          ] [Ic]
//! ```
//!
//! This is amplitude-invariant (a balanced set of amplitude `I` gives
//! `|Id + j Iq| = I`). Its q axis is the negative of the common
//! "q = -α sin θ + β cos θ" convention; the plant's inverter model uses the
//! inverse of exactly this transform, so both ends agree.

use std::f64::consts::FRAC_1_SQRT_2;

const SQRT3_2: f64 = 0.866_025_403_784_438_6;
const INV_SQRT3: f64 = 0.577_350_269_189_625_8;

/// Stationary two-axis components.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaBeta {
    pub alpha: f64,
    pub beta: f64,
}

/// Rotor-frame components and the zero sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dq0 {
    pub d: f64,
    pub q: f64,
    pub zero: f64,
}

/// Clarke transform (amplitude-invariant): `α = 2/3 (a - b/2 - c/2)`,
/// `β = (b - c) / √3`. Also returns the zero sequence `(a + b + c) / 3`.
#[inline]
pub fn clarke(a: f64, b: f64, c: f64) -> (AlphaBeta, f64) {
    let alpha = (2.0 / 3.0) * (a - 0.5 * (b + c));
    let beta = (b - c) * INV_SQRT3;
    (AlphaBeta { alpha, beta }, (a + b + c) / 3.0)
}

/// Inverse Clarke transform.
#[inline]
pub fn inverse_clarke(ab: AlphaBeta, zero: f64) -> (f64, f64, f64) {
    let a = ab.alpha + zero;
    let b = -0.5 * ab.alpha + SQRT3_2 * ab.beta + zero;
    let c = -0.5 * ab.alpha - SQRT3_2 * ab.beta + zero;
    (a, b, c)
}

/// Park transform of Eq. 26, from precomputed `sin θ` and `cos θ`:
/// `d = α cos θ + β sin θ`, `q = α sin θ - β cos θ`.
#[inline]
pub fn park(ab: AlphaBeta, sin_theta: f64, cos_theta: f64) -> (f64, f64) {
    let d = ab.alpha * cos_theta + ab.beta * sin_theta;
    let q = ab.alpha * sin_theta - ab.beta * cos_theta;
    (d, q)
}

/// Inverse of [`park`]. In this convention the Park matrix is a reflection,
/// so it is its own inverse.
#[inline]
pub fn inverse_park(d: f64, q: f64, sin_theta: f64, cos_theta: f64) -> AlphaBeta {
    AlphaBeta { alpha: d * cos_theta + q * sin_theta, beta: d * sin_theta - q * cos_theta }
}

/// Eq. 26: phase currents to d, q and zero sequence at electrical angle `theta_rad`.
#[inline]
pub fn abc_to_dq0(a: f64, b: f64, c: f64, theta_rad: f64) -> Dq0 {
    let (s, co) = theta_rad.sin_cos();
    let (ab, zero) = clarke(a, b, c);
    let (d, q) = park(ab, s, co);
    Dq0 { d, q, zero }
}

/// Inverse of [`abc_to_dq0`].
#[inline]
pub fn dq0_to_abc(dq0: Dq0, theta_rad: f64) -> (f64, f64, f64) {
    let (s, co) = theta_rad.sin_cos();
    inverse_clarke(inverse_park(dq0.d, dq0.q, s, co), dq0.zero)
}

/// RMS of a balanced three-phase set with dq amplitude `(d, q)`.
#[inline]
pub fn phase_rms(d: f64, q: f64) -> f64 {
    (d * d + q * q).sqrt() * FRAC_1_SQRT_2
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::f64::consts::PI;

    /// Eq. 26 written out literally, to check the factored implementation against.
    fn eq26(a: f64, b: f64, c: f64, th: f64) -> Dq0 {
        let k = 2.0 * PI / 3.0;
        Dq0 {
            d: 2.0 / 3.0 * (th.cos() * a + (th - k).cos() * b + (th + k).cos() * c),
            q: 2.0 / 3.0 * (th.sin() * a + (th - k).sin() * b + (th + k).sin() * c),
            zero: 2.0 / 3.0 * 0.5 * (a + b + c),
        }
    }

    proptest! {
        #[test]
        fn matches_eq26_literally(a in -500.0f64..500.0, b in -500.0f64..500.0, c in -500.0f64..500.0, th in -20.0f64..20.0) {
            let got = abc_to_dq0(a, b, c, th);
            let want = eq26(a, b, c, th);
            prop_assert!((got.d - want.d).abs() < 1e-9);
            prop_assert!((got.q - want.q).abs() < 1e-9);
            prop_assert!((got.zero - want.zero).abs() < 1e-9);
        }

        #[test]
        fn round_trip(d in -500.0f64..500.0, q in -500.0f64..500.0, z in -10.0f64..10.0, th in -20.0f64..20.0) {
            let (a, b, c) = dq0_to_abc(Dq0 { d, q, zero: z }, th);
            let back = abc_to_dq0(a, b, c, th);
            prop_assert!((back.d - d).abs() < 1e-9 && (back.q - q).abs() < 1e-9 && (back.zero - z).abs() < 1e-9);
        }

        /// A balanced sinusoidal set rotating with the rotor maps to constant d/q.
        #[test]
        fn balanced_set_gives_constant_dq(amp in 1.0f64..400.0, phi in -PI..PI) {
            let k = 2.0 * PI / 3.0;
            let mut first = None;
            for step in 0..50 {
                let th = step as f64 * 0.37;
                let (a, b, c) = ((th + phi).cos() * amp, (th + phi - k).cos() * amp, (th + phi + k).cos() * amp);
                let dq = abc_to_dq0(a, b, c, th);
                prop_assert!(dq.zero.abs() < 1e-9);
                prop_assert!(((dq.d * dq.d + dq.q * dq.q).sqrt() - amp).abs() < 1e-9);
                match first {
                    None => first = Some((dq.d, dq.q)),
                    Some((d0, q0)) => prop_assert!((dq.d - d0).abs() < 1e-9 && (dq.q - q0).abs() < 1e-9),
                }
            }
        }
    }

    #[test]
    fn rms_of_unit_amplitude() {
        assert!((phase_rms(1.0, 0.0) - FRAC_1_SQRT_2).abs() < 1e-15);
    }
}
