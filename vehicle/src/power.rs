//! The machines' loss model at the DC bus.

use crate::Motor;

/// A machine's loss model at the DC bus, from its vehicle file: mechanical
/// power plus copper, inverter and iron losses, with the current from the
/// torque constant (`i = T / (1.5 p ψ)`), plus the loss map where the file
/// has one. What a controller estimates the electric power of a torque with
/// (the HVC, ECMS) and what the report's efficiency maps show; the plant's
/// own motor model is the dq one.
#[derive(Debug, Clone)]
pub struct PowerModel {
    torque_per_a: f64,
    r_ohm: f64,
    switching_w_per_a: f64,
    iron_w_per_radps2: f64,
    loss_map: Option<blocks::Table2d>,
}

impl PowerModel {
    pub fn new(m: &Motor) -> PowerModel {
        PowerModel {
            torque_per_a: 1.5 * m.pole_pairs_count as f64 * m.pm_flux_linkage_wb,
            r_ohm: m.stator_resistance_ohm + m.inverter_resistance_ohm,
            switching_w_per_a: m.inverter_switching_loss_w_per_a,
            iron_w_per_radps2: m.iron_loss_w_per_radps2,
            loss_map: m.loss_map(),
        }
    }

    /// Battery-side power of a torque at a speed (negative: generating).
    #[inline]
    pub fn electric_w(&self, torque_nm: f64, speed_radps: f64) -> f64 {
        torque_nm * speed_radps + self.loss_w(torque_nm, speed_radps)
    }

    /// The machine's and inverter's losses at a torque and speed (>= 0).
    #[inline]
    pub fn loss_w(&self, torque_nm: f64, speed_radps: f64) -> f64 {
        let i = (torque_nm / self.torque_per_a).abs();
        let map = self.loss_map.as_ref().map_or(0.0, |m| m.eval(torque_nm.abs(), speed_radps.abs()));
        1.5 * self.r_ohm * i * i + self.switching_w_per_a * i + self.iron_w_per_radps2 * speed_radps * speed_radps + map
    }
}
