//! Rate limiter and first-order lag.

/// Limits how fast a signal may change, with separate rising and falling rates
/// (both positive, in signal units per second).
#[derive(Debug, Clone, PartialEq)]
pub struct RateLimiter {
    rise_per_s: f64,
    fall_per_s: f64,
    value: f64,
}

impl RateLimiter {
    pub fn new(rise_per_s: f64, fall_per_s: f64, initial: f64) -> Self {
        Self { rise_per_s: rise_per_s.abs(), fall_per_s: fall_per_s.abs(), value: initial }
    }

    pub fn value(&self) -> f64 {
        self.value
    }

    pub fn reset_to(&mut self, value: f64) {
        if value.is_finite() {
            self.value = value;
        }
    }

    pub fn step(&mut self, target: f64, dt_s: f64) -> f64 {
        if target.is_finite() {
            let delta = (target - self.value).clamp(-self.fall_per_s * dt_s, self.rise_per_s * dt_s);
            self.value += delta;
        }
        self.value
    }
}

/// First-order lag `tau * y' + y = u`, discretised exactly for a piecewise
/// constant input: `y += (u - y) * (1 - exp(-dt / tau))`. Unconditionally
/// stable for any `dt`; `tau <= 0` passes the input through.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrderLag {
    tau_s: f64,
    value: f64,
    // cached for the last dt, so the exp is not evaluated every step
    cached_dt_s: f64,
    cached_alpha: f64,
}

impl FirstOrderLag {
    pub fn new(tau_s: f64, initial: f64) -> Self {
        Self { tau_s, value: initial, cached_dt_s: f64::NAN, cached_alpha: 1.0 }
    }

    pub fn value(&self) -> f64 {
        self.value
    }

    pub fn reset_to(&mut self, value: f64) {
        if value.is_finite() {
            self.value = value;
        }
    }

    pub fn step(&mut self, input: f64, dt_s: f64) -> f64 {
        if !input.is_finite() {
            return self.value;
        }
        if dt_s != self.cached_dt_s {
            self.cached_dt_s = dt_s;
            self.cached_alpha = if self.tau_s > 0.0 { 1.0 - (-dt_s / self.tau_s).exp() } else { 1.0 };
        }
        self.value += (input - self.value) * self.cached_alpha;
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limiter_limits_both_directions() {
        let mut r = RateLimiter::new(2.0, 4.0, 0.0);
        assert!((r.step(10.0, 0.5) - 1.0).abs() < 1e-12);
        assert!((r.step(-10.0, 0.5) - -1.0).abs() < 1e-12);
        // reaches a near target exactly
        assert!((r.step(-1.5, 0.5) - -1.5).abs() < 1e-12);
    }

    #[test]
    fn lag_reaches_63_percent_after_one_time_constant() {
        let mut l = FirstOrderLag::new(0.1, 0.0);
        let mut y = 0.0;
        for _ in 0..100 {
            y = l.step(1.0, 0.001);
        }
        assert!((y - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "y = {y}");
    }

    #[test]
    fn lag_is_stable_for_large_steps() {
        let mut l = FirstOrderLag::new(0.001, 0.0);
        for _ in 0..10 {
            let y = l.step(1.0, 1.0);
            assert!((0.0..=1.0).contains(&y));
        }
    }
}
