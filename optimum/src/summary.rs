//! The optimum's figures as a run's `summary.json` has them, so that a
//! sweep tabulates an optimum beside the strategies' runs, and its
//! SOC-corrected fuel as a run's summary corrects it.

use record::Summary;
use record::summary::{FuelFigures, M_PER_MILE, ProcessInfo, TimeShare, soc_corrected_fuel_g};
use vehicle::Vehicle;

use crate::{Optimum, Part};

/// The optimum's figures as a run's summary: it follows the trace exactly
/// (no speed error), its audit is its model's (closed by construction).
pub fn summary_of(o: &Optimum, v: &Vehicle, network: &str) -> Summary {
    let corrected = corrected_g(v, &o.part(0.0, f64::INFINITY));
    let fuel = FuelFigures::of(o.fuel_g, corrected, o.distance_m, v.spec.engine.fuel_density_kg_per_l);
    let socs = o.points.iter().map(|p| p.soc_frac).chain([o.soc_end_frac]);
    let (lo, hi) = socs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let off = 1.0 - o.engine_on_frac;
    Summary {
        mode: "optimum".into(),
        wait: "none".into(),
        processes: vec![ProcessInfo {
            unit: "hvc_ecu".into(),
            build: "optimum (dynamic programming)".into(),
            ..ProcessInfo::default()
        }],
        network: network.to_string(),
        vehicle: v.name().to_string(),
        cycle: o.cycle.clone(),
        sim_time_s: o.points.len() as f64 * o.dt_s,
        distance_km: o.distance_m / 1000.0,
        distance_mi: o.distance_m / M_PER_MILE,
        fuel_g: o.fuel_g,
        fuel_l: fuel.fuel_l,
        fuel_l_per_100km: fuel.l_per_100km,
        mpg: fuel.mpg,
        soc_corrected_fuel_g: corrected,
        soc_corrected_mpg: fuel.corrected_mpg,
        soc_start_frac: o.soc_start_frac,
        soc_end_frac: o.soc_end_frac,
        soc_min_frac: lo,
        soc_max_frac: hi,
        time_share: TimeShare {
            ev_frac: off,
            hybrid_frac: o.engine_on_frac,
            engine_off_frac: off,
            engine_idle_frac: 0.0,
            engine_power_frac: o.engine_on_frac,
        },
        engine_start_count: u64::from(o.starts),
        ..Summary::default()
    }
}

/// A stretch's fuel, SOC-corrected as a run's summary corrects it.
pub fn corrected_g(v: &Vehicle, p: &Part) -> f64 {
    let fuel_chemical_j = p.fuel_g * v.spec.engine.fuel_lhv_j_per_kg / 1000.0;
    soc_corrected_fuel_g(v, p.fuel_g, p.battery_chemical_j, (p.engine_work_j, fuel_chemical_j))
}
