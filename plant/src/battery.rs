//! The high-voltage battery: open-circuit voltage by SOC, a series
//! resistance, coulomb counting, and the BMS's current and SOC limits.
//!
//! The battery current is the sum of what the two inverters (and the
//! accessories) draw from the DC bus, the report's Eq. 22
//! (`I_bat = I_MG2 + I_MG1`); with a boost converter, after its losses.

use blocks::Table1d;
use vehicle::Battery;

/// SOC band over which the BMS tapers its limits to zero at the SOC limits.
const SOC_TAPER_FRAC: f64 = 0.02;

#[derive(Debug, Clone)]
pub struct BatteryParams {
    pub ocv: Table1d,
    pub r_ohm: f64,
    pub capacity_as: f64,
    pub max_discharge_a: f64,
    pub max_charge_a: f64,
    pub soc_min: f64,
    pub soc_max: f64,
    pub temperature_degc: f64,
    /// Coulombic efficiency of charging.
    pub charge_efficiency: f64,
}

/// One tick of the battery.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BatteryTick {
    /// Positive: discharging.
    pub current_a: f64,
    pub voltage_v: f64,
    pub ocv_v: f64,
    /// Chemical energy released, OCV * I * dt (negative when charging: what
    /// is stored, the coulombic efficiency times OCV * I * dt).
    pub chemical_j: f64,
    /// Ohmic loss, I² R dt.
    pub loss_j: f64,
    /// Charging: the energy of the charge lost to side reactions.
    pub coulombic_loss_j: f64,
    /// The power asked for exceeds the battery's maximum power (V²/4R); the
    /// current was held at that maximum.
    pub power_infeasible: bool,
}

impl BatteryParams {
    pub fn from_spec(b: &Battery, ocv: Table1d) -> BatteryParams {
        BatteryParams {
            ocv,
            r_ohm: b.internal_resistance_ohm,
            capacity_as: b.capacity_ah * 3600.0,
            max_discharge_a: b.max_discharge_current_a,
            max_charge_a: b.max_charge_current_a,
            soc_min: b.soc_min_frac,
            soc_max: b.soc_max_frac,
            temperature_degc: b.temperature_degc,
            charge_efficiency: b.charge_efficiency_frac,
        }
    }

    /// The BMS limits at the terminals: (discharge W, charge W), both >= 0.
    pub fn limits_w(&self, soc: f64) -> (f64, f64) {
        self.limits_at_ocv_w(soc, self.ocv.eval(soc))
    }

    /// [`BatteryParams::limits_w`] with the open-circuit voltage at `soc`
    /// already looked up.
    pub fn limits_at_ocv_w(&self, soc: f64, ocv: f64) -> (f64, f64) {
        let dis = self.max_discharge_a * (ocv - self.max_discharge_a * self.r_ohm).max(0.0);
        let chg = self.max_charge_a * (ocv + self.max_charge_a * self.r_ohm);
        let dis_k = ((soc - self.soc_min) / SOC_TAPER_FRAC).clamp(0.0, 1.0);
        let chg_k = ((self.soc_max - soc) / SOC_TAPER_FRAC).clamp(0.0, 1.0);
        (dis * dis_k, chg * chg_k)
    }

    /// Draws `power_w` at the terminals (negative: charging) for `dt_s`,
    /// updating `soc`.
    pub fn step(&self, soc: &mut f64, power_w: f64, dt_s: f64) -> BatteryTick {
        let ocv = self.ocv.eval(*soc);
        // P = (OCV - I R) I  =>  I = (OCV - sqrt(OCV² - 4 R P)) / 2R
        let disc = ocv * ocv - 4.0 * self.r_ohm * power_w;
        let (current, infeasible) = if disc >= 0.0 {
            ((ocv - disc.sqrt()) / (2.0 * self.r_ohm), false)
        } else {
            (ocv / (2.0 * self.r_ohm), true)
        };
        // of a charging current only the coulombic efficiency's share is stored
        let stored = if current < 0.0 { self.charge_efficiency * current } else { current };
        *soc -= stored * dt_s / self.capacity_as;
        BatteryTick {
            current_a: current,
            voltage_v: ocv - current * self.r_ohm,
            ocv_v: ocv,
            chemical_j: ocv * stored * dt_s,
            loss_j: current * current * self.r_ohm * dt_s,
            coulombic_loss_j: ocv * (stored - current) * dt_s,
            power_infeasible: infeasible,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bat() -> BatteryParams {
        BatteryParams {
            ocv: Table1d::new(vec![0.0, 1.0], vec![300.0, 400.0]).unwrap(),
            r_ohm: 0.1,
            capacity_as: 6.5 * 3600.0,
            max_discharge_a: 250.0,
            max_charge_a: 200.0,
            soc_min: 0.3,
            soc_max: 0.9,
            temperature_degc: 25.0,
            charge_efficiency: 0.95,
        }
    }

    #[test]
    fn terminal_power_is_delivered_and_losses_close() {
        let b = bat();
        let mut soc = 0.5;
        for p in [20_000.0, -15_000.0, 0.0, 80_000.0] {
            let t = b.step(&mut soc, p, 0.001);
            assert!((t.voltage_v * t.current_a - p).abs() < 1e-6, "P = V I at {p}");
            assert!((t.chemical_j - (p * 0.001 + t.loss_j + t.coulombic_loss_j)).abs() < 1e-9);
            assert!(t.coulombic_loss_j >= 0.0);
        }
    }

    #[test]
    fn charging_stores_the_coulombic_share_and_loses_the_rest() {
        let b = bat();
        let mut soc = 0.5;
        // 10 kW of charging at 350 V OCV: about 29 A, 5 % of its charge lost
        let t = b.step(&mut soc, -10_000.0, 1.0);
        let i = -t.current_a;
        assert!((soc - (0.5 + 0.95 * i / b.capacity_as)).abs() < 1e-12, "{soc}");
        assert!((t.coulombic_loss_j - 0.05 * t.ocv_v * i).abs() < 1e-9, "{}", t.coulombic_loss_j);
        assert!(t.coulombic_loss_j > 450.0 && t.coulombic_loss_j < 550.0, "{}", t.coulombic_loss_j);
        // discharging loses no charge
        let mut soc = 0.5;
        let t = b.step(&mut soc, 10_000.0, 1.0);
        assert_eq!(t.coulombic_loss_j, 0.0);
        assert!((soc - (0.5 - t.current_a / b.capacity_as)).abs() < 1e-12);
    }

    #[test]
    fn coulomb_counting() {
        let b = bat();
        let mut soc = 0.5;
        // 1 hour at 6.5 A would empty the full capacity: 36 s takes 1 %
        let mut i = 0.0;
        for _ in 0..36_000 {
            i = b.step(&mut soc, 6.5 * 350.0, 0.001).current_a;
        }
        assert!(i > 6.0 && i < 7.0);
        assert!((soc - (0.5 - 0.01 * i / 6.5)).abs() < 1e-4, "{soc}");
    }

    #[test]
    fn limits_taper_to_zero_at_the_soc_limits() {
        let b = bat();
        assert_eq!(b.limits_w(0.3).0, 0.0);
        assert!(b.limits_w(0.31).0 > 0.0);
        assert_eq!(b.limits_w(0.9).1, 0.0);
        assert!(b.limits_w(0.5).0 > 50_000.0);
    }

    #[test]
    fn impossible_power_is_flagged_not_nan() {
        let b = bat();
        let mut soc = 0.5;
        let t = b.step(&mut soc, 1e9, 0.001);
        assert!(t.power_infeasible);
        assert!(t.current_a.is_finite() && soc.is_finite());
    }
}
