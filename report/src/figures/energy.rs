//! The energy audit as horizontal bars: every source, every loss, what was
//! stored, each labelled.

use record::summary::Losses;

use super::{Bar, Figure, RunData};

/// A loss of the audit: its name (as the figure says it) and where it is.
type Loss = (&'static str, fn(&Losses) -> f64);

/// Every loss the audit keeps, by its sink.
const LOSSES: [Loss; 14] = [
    ("loss: engine (heat, friction)", |l| l.engine_j),
    ("loss: engine start fuel", |l| l.engine_start_fuel_j),
    ("loss: MG1 (copper, iron, inverter)", |l| l.mg1_j),
    ("loss: MG2 (copper, iron, inverter)", |l| l.mg2_j),
    ("loss: battery resistance", |l| l.battery_j),
    ("loss: battery coulombic", |l| l.battery_coulombic_j),
    ("loss: boost converter", |l| l.boost_converter_j),
    ("loss: accessories", |l| l.accessories_j),
    ("loss: aerodynamic drag", |l| l.aerodynamic_j),
    ("loss: rolling resistance", |l| l.rolling_j),
    ("loss: friction brakes", |l| l.friction_brakes_j),
    ("loss: driveline", |l| l.driveline_j),
    ("loss: gear meshes", |l| l.gear_mesh_j),
    ("loss: clutch", |l| l.clutch_j),
];

/// The energy audit (MJ), one bar per item, top to bottom: the sources
/// (fuel, battery discharged), every loss, then what was stored (battery
/// charged; kinetic and grade energy with the closure error, the rest).
/// A run whose summary was recomputed from its record has no audit: its
/// bars are left out, and the figure says so.
pub fn energy(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new("11_energy", "Energy audit: sources, losses, stored", runs, "energy (MJ)", "");
    let audited: Vec<&&RunData> = runs.iter().filter(|r| r.summary.recomputed.is_none()).collect();
    let mut items: Vec<(String, Vec<f64>)> = Vec::new();
    let mut push = |name: &str, v: f64, k: usize, n: usize| match items.iter_mut().find(|i| i.0 == name) {
        Some(i) => i.1[k] = v,
        None => {
            let mut values = vec![0.0; n];
            values[k] = v;
            items.push((name.to_string(), values));
        }
    };
    for (k, r) in audited.iter().enumerate() {
        let n = audited.len();
        let a = &r.summary.energy_audit;
        let fuel = a.fuel_chemical_j / 1e6;
        let battery = a.battery_chemical_j / 1e6;
        push("source: fuel", fuel, k, n);
        push("source: battery discharged", battery.max(0.0), k, n);
        let mut listed = 0.0;
        for (name, get) in LOSSES {
            let v = get(&a.losses) / 1e6;
            listed += v;
            push(name, v, k, n);
        }
        push("stored: battery charged", (-battery).max(0.0), k, n);
        listed += (-battery).max(0.0);
        push("stored: kinetic and grade, and the closure error", fuel + battery.max(0.0) - listed, k, n);
    }
    let names: Vec<String> = audited.iter().map(|r| r.label.clone()).collect();
    let lanes = items.len();
    for (k, (name, values)) in items.into_iter().enumerate() {
        f.y_lanes.push(((lanes - k) as f64, name.clone()));
        f.bars.push(Bar { label: name, segments: names.iter().cloned().zip(values).collect() });
    }
    let max = f.bars.iter().flat_map(|b| b.segments.iter().map(|s| s.1.abs())).fold(0.0, f64::max);
    let min = f.bars.iter().flat_map(|b| b.segments.iter().map(|s| s.1)).fold(0.0, f64::min);
    // room right of the longest bar for its value
    f.x_range = (min * 1.3, max.max(1e-3) * 1.3);
    f.y_range = (0.4, lanes as f64 + 0.6);
    f.runs = names;
    let left_out: Vec<&str> =
        runs.iter().filter(|r| r.summary.recomputed.is_some()).map(|r| r.label.as_str()).collect();
    let mut caption = String::from(
        "Where the energy came from (the fuel's chemical energy, the battery discharged) and where it went: every \\
         loss of the model, named as one, and what was stored (the battery charged, the vehicle's kinetic and \\
         potential energy at the end). The last bar also holds the closure error, what the books do not account \\
         for: the summary gives it, well under 1 % of the fuel for a sound run. Each bar's value is beside it, with \\
         its share of the sources.",
    );
    if !left_out.is_empty() {
        caption.push_str(&format!(
            " Not shown: {} (cut short, its summary recomputed from the record, which holds no energy audit).",
            left_out.join(", ")
        ));
    }
    f.caption(&caption)
}
