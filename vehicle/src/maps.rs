//! Engine maps on rad/s axes, and the optimal operating line derived from them.

use blocks::{Table1d, Table2d};

use crate::{Engine, RPM_TO_RADPS};

/// The engine's maps, with speed axes converted to rad/s once.
#[derive(Debug, Clone)]
pub struct EngineMaps {
    pub full_load_nm: Table1d,
    pub motoring_nm: Table1d,
    /// BSFC in g/kWh over (torque N*m, speed rad/s), as in the file.
    pub bsfc: Table2d,
    pub zero_torque_fuel_gps: Table1d,
    /// Fuel flow (g/s) over (torque N*m, speed rad/s): the BSFC map turned
    /// into flow at its grid points, with the zero-torque flow as the row at
    /// 0 N*m. Interpolating flow rather than BSFC keeps it monotone in torque
    /// (BSFC grows like 1/T at light load and interpolates badly).
    pub fuel_gps: Table2d,
}

fn rads(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| x * RPM_TO_RADPS).collect()
}

impl EngineMaps {
    /// Builds the tables; an error names the offending key.
    pub fn build(e: &Engine) -> Result<EngineMaps, (String, String)> {
        fn err(key: &'static str) -> impl Fn(blocks::TableError) -> (String, String) {
            move |x| (key.to_string(), x.to_string())
        }
        let full_load_nm = Table1d::new(rads(&e.full_load_speed_rpm), e.full_load_torque_nm.clone())
            .map_err(err("engine.full_load_torque_nm"))?;
        let motoring_nm = Table1d::new(rads(&e.full_load_speed_rpm), e.motoring_torque_nm.clone())
            .map_err(err("engine.motoring_torque_nm"))?;
        let bsfc = Table2d::new(e.bsfc_torque_nm.clone(), rads(&e.bsfc_speed_rpm), &e.bsfc_g_per_kwh)
            .map_err(err("engine.bsfc_g_per_kwh"))?;
        let zero_torque_fuel_gps = Table1d::new(rads(&e.bsfc_speed_rpm), e.zero_torque_fuel_rate_gps.clone())
            .map_err(err("engine.zero_torque_fuel_rate_gps"))?;
        let speeds = rads(&e.bsfc_speed_rpm);
        let mut torques = vec![0.0];
        torques.extend_from_slice(&e.bsfc_torque_nm);
        let mut rows = vec![e.zero_torque_fuel_rate_gps.clone()];
        for (t, bsfc_row) in e.bsfc_torque_nm.iter().zip(&e.bsfc_g_per_kwh) {
            rows.push(bsfc_row.iter().zip(&speeds).map(|(b, w)| b * t * w / 3.6e6).collect());
        }
        let fuel_gps = Table2d::new(torques, speeds, &rows).map_err(err("engine.bsfc_torque_nm"))?;
        Ok(EngineMaps { full_load_nm, motoring_nm, bsfc, zero_torque_fuel_gps, fuel_gps })
    }

    /// Fuel flow of a fuelled engine at a speed and brake torque. At zero or
    /// negative torque it is the zero-torque (idle) flow.
    #[inline]
    pub fn fuel_rate_gps(&self, speed_radps: f64, torque_nm: f64) -> f64 {
        self.fuel_gps.eval(torque_nm.max(0.0), speed_radps.max(0.0))
    }
}

/// The engine's optimal operating line: for each power, the speed that burns
/// the least fuel on the BSFC map within the full-load curve. Derived from the
/// map, so the two can never disagree. Speed is non-decreasing with power.
#[derive(Debug, Clone)]
pub struct OptimalLine {
    /// Brake power (W) → speed (rad/s).
    pub speed_radps: Table1d,
    pub max_power_w: f64,
    pub min_speed_radps: f64,
}

impl OptimalLine {
    pub fn compute(maps: &EngineMaps, e: &Engine) -> Result<OptimalLine, blocks::TableError> {
        // no lugging: the loaded engine turns at least its loaded floor
        let lo = e.min_loaded_rpm() * RPM_TO_RADPS;
        let hi = e.max_speed_rpm * RPM_TO_RADPS;
        const N_SPEED: usize = 240;
        let speeds: Vec<f64> = (0..N_SPEED).map(|i| lo + (hi - lo) * i as f64 / (N_SPEED - 1) as f64).collect();
        let max_power_w = speeds.iter().map(|&w| maps.full_load_nm.eval(w) * w).fold(0.0, f64::max);
        const N_POWER: usize = 48;
        let mut powers = Vec::with_capacity(N_POWER);
        let mut best_speeds = Vec::with_capacity(N_POWER);
        let mut last = lo;
        for i in 0..N_POWER {
            let p = max_power_w * (i as f64 + 1.0) / N_POWER as f64;
            let mut best = (f64::INFINITY, hi);
            for &w in &speeds {
                let t = p / w;
                if t > maps.full_load_nm.eval(w) {
                    continue;
                }
                let f = maps.fuel_rate_gps(w, t);
                if f < best.0 {
                    best = (f, w);
                }
            }
            last = last.max(best.1);
            powers.push(p);
            best_speeds.push(last);
        }
        powers.insert(0, 0.0);
        best_speeds.insert(0, lo);
        let speed_radps = Table1d::new(powers, best_speeds)?;
        Ok(OptimalLine { speed_radps, max_power_w, min_speed_radps: lo })
    }

    #[inline]
    pub fn speed_for_power_radps(&self, power_w: f64) -> f64 {
        self.speed_radps.eval(power_w)
    }
}
