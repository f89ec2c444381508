//! PI controller with limits and anti-windup.

/// Gains of a PI controller, in the units of `output / error` and
/// `output / (error * s)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PiGains {
    pub kp: f64,
    pub ki_per_s: f64,
}

/// A PI controller. The integrator state is in output units, so limits and
/// resets are easy to reason about.
///
/// Anti-windup is conditional integration: while the unclamped output is
/// beyond a limit and the error drives it further out, the integrator holds.
/// The integrator itself is also clamped to the output range, so after a long
/// saturation it recovers at once when the error changes sign.
#[derive(Debug, Clone, PartialEq)]
pub struct Pi {
    gains: PiGains,
    integrator: f64,
}

impl Pi {
    pub fn new(gains: PiGains) -> Self {
        Self { gains, integrator: 0.0 }
    }

    pub fn gains(&self) -> PiGains {
        self.gains
    }

    /// New gains from the next step on; the integrator (in output units)
    /// carries over, so the output does not jump.
    pub fn set_gains(&mut self, gains: PiGains) {
        self.gains = gains;
    }

    /// The integrator's value, in output units.
    pub fn integrator(&self) -> f64 {
        self.integrator
    }

    /// Sets the integrator (bumpless transfer: preset it to the output the
    /// previous controller produced).
    pub fn reset_to(&mut self, integrator: f64) {
        self.integrator = if integrator.is_finite() { integrator } else { 0.0 };
    }

    /// One step: returns the output clamped to `[lo, hi]`. A non-finite error
    /// is treated as zero, so a bad sensor value cannot poison the state.
    pub fn step(&mut self, error: f64, dt_s: f64, lo: f64, hi: f64) -> f64 {
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        let error = if error.is_finite() { error } else { 0.0 };
        let p = self.gains.kp * error;
        let candidate = self.integrator + self.gains.ki_per_s * error * dt_s;
        let unclamped = p + candidate;
        let pushing_out = (unclamped > hi && error > 0.0) || (unclamped < lo && error < 0.0);
        if !pushing_out {
            self.integrator = candidate;
        }
        self.integrator = self.integrator.clamp(lo, hi);
        (p + self.integrator).clamp(lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pi(kp: f64, ki: f64) -> Pi {
        Pi::new(PiGains { kp, ki_per_s: ki })
    }

    #[test]
    fn proportional_and_integral_parts_add() {
        let mut c = pi(2.0, 10.0);
        // first step: p = 2, i = 10 * 1 * 0.1 = 1
        let u = c.step(1.0, 0.1, -100.0, 100.0);
        assert!((u - 3.0).abs() < 1e-12);
        let u = c.step(1.0, 0.1, -100.0, 100.0);
        assert!((u - 4.0).abs() < 1e-12);
    }

    #[test]
    fn output_respects_limits() {
        let mut c = pi(100.0, 100.0);
        for _ in 0..100 {
            let u = c.step(5.0, 0.01, -1.0, 2.0);
            assert!((-1.0..=2.0).contains(&u));
        }
    }

    #[test]
    fn anti_windup_recovers_immediately_after_saturation() {
        let mut c = pi(0.0, 1.0);
        // saturate high for a long time
        for _ in 0..10_000 {
            c.step(10.0, 0.01, -1.0, 1.0);
        }
        assert!(c.integrator() <= 1.0);
        // a negative error must bring the output down within a few steps,
        // not after unwinding 1000 units of integral
        let mut u = 1.0;
        for _ in 0..30 {
            u = c.step(-10.0, 0.01, -1.0, 1.0);
        }
        assert!(u < 0.0, "output still {u} after error reversed");
    }

    #[test]
    fn without_saturation_it_is_a_plain_pi() {
        // closed loop on an integrator plant x' = u, setpoint 1: PI drives error
        // to 0 (closed-loop poles at -1 and -4 per second)
        let mut c = pi(5.0, 4.0);
        let mut x = 0.0;
        for _ in 0..10_000 {
            let u = c.step(1.0 - x, 0.001, -1e9, 1e9);
            x += u * 0.001;
        }
        assert!((x - 1.0).abs() < 1e-3, "x = {x}");
    }

    #[test]
    fn nan_error_does_not_poison_state() {
        let mut c = pi(1.0, 1.0);
        c.step(1.0, 0.1, -10.0, 10.0);
        let before = c.integrator();
        let u = c.step(f64::NAN, 0.1, -10.0, 10.0);
        assert!(u.is_finite());
        assert_eq!(c.integrator(), before);
    }
}
