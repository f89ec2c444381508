//! Figs. 5.10 and 5.11: operating points on the engine's BSFC map and on
//! each machine's efficiency map, the maps drawn fine, with a colour bar.

use super::{Figure, Heat, Kind, LIMIT, PALETTE, RADPS_TO_RPM, colour_ticks, named, sample};
use crate::data::RunData;

/// Columns and rows of a map as drawn: fine enough that its cells are not
/// seen as blocks and its edge follows the full-load curve.
const MAP_COLUMNS: usize = 160;
const MAP_ROWS: usize = 120;

pub(super) fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    let i = xs.partition_point(|v| *v < x);
    if i == 0 {
        return ys[0];
    }
    if i >= xs.len() {
        return ys[ys.len() - 1];
    }
    let (x0, x1, y0, y1) = (xs[i - 1], xs[i], ys[i - 1], ys[i]);
    y0 + (y1 - y0) * (x - x0) / (x1 - x0).max(1e-12)
}

/// A table's value at (x, y), bilinear between its grid points (clamped to
/// its edges): `table[j][i]` at `(xs[i], ys[j])`.
fn bilinear(xs: &[f64], ys: &[f64], table: &[Vec<f64>], x: f64, y: f64) -> f64 {
    let cell = |v: &[f64], at: f64| {
        let i = v.partition_point(|p| *p <= at).clamp(1, v.len().max(2) - 1);
        let w = ((at - v[i - 1]) / (v[i] - v[i - 1]).max(1e-12)).clamp(0.0, 1.0);
        (i, w)
    };
    if xs.len() < 2 || ys.len() < 2 {
        return table.first().and_then(|r| r.first()).copied().unwrap_or(f64::NAN);
    }
    let ((i, wx), (j, wy)) = (cell(xs, x), cell(ys, y));
    let at = |j: usize, i: usize| table.get(j).and_then(|r| r.get(i)).copied().unwrap_or(f64::NAN);
    let lo = at(j - 1, i - 1) * (1.0 - wx) + at(j - 1, i) * wx;
    let hi = at(j, i - 1) * (1.0 - wx) + at(j, i) * wx;
    lo * (1.0 - wy) + hi * wy
}

/// `n + 1` evenly spaced values from `a` to `b`.
fn grid(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..=n).map(|k| a + (b - a) * k as f64 / n as f64).collect()
}

/// Fig. 5.10: engine operating points on the BSFC map, with the optimal
/// line; the map only under the full-load curve.
pub fn bsfc(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new(
        "08_engine_bsfc",
        "Fig. 5.10 Engine operating points on the BSFC map",
        runs,
        "engine speed (rpm)",
        "engine torque (N*m)",
    );
    let v = &runs[0].vehicle;
    let e = &v.spec.engine;
    let full = |rpm: f64| interp(&e.full_load_speed_rpm, &e.full_load_torque_nm, rpm);
    let (s0, s1) = (e.bsfc_speed_rpm.first().copied().unwrap_or(0.0), e.bsfc_speed_rpm.last().copied().unwrap_or(1.0));
    let t1 = e.full_load_torque_nm.iter().cloned().fold(0.0, f64::max);
    let xs = grid(s0, s1, MAP_COLUMNS);
    let ys = grid(0.0, t1, MAP_ROWS);
    // a cell is drawn where its whole height is under full load
    let dy = t1 / MAP_ROWS as f64;
    let values: Vec<Vec<f64>> = ys
        .iter()
        .map(|&t| {
            xs.iter()
                .map(|&s| {
                    if t + 0.5 * dy <= full(s) + 1e-9 {
                        bilinear(&e.bsfc_speed_rpm, &e.bsfc_torque_nm, &e.bsfc_g_per_kwh, s, t)
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        })
        .collect();
    // the best BSFC dark, 1.6 times it and above light (the low-torque corner runs to thousands)
    let best = values.iter().flatten().cloned().filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
    let range = (best.floor(), (1.6 * best).ceil());
    f.heat = Some(Heat { label: "BSFC (g/kWh)".into(), xs, ys, values, range, ticks: colour_ticks(range) });
    f.line(
        "full load".into(),
        LIMIT,
        Kind::Dashed,
        e.full_load_speed_rpm.iter().cloned().zip(e.full_load_torque_nm.iter().cloned()).collect(),
    );
    let line = &v.optimal_line;
    let opt: Vec<(f64, f64)> = (1..=60)
        .map(|i| line.max_power_w * i as f64 / 60.0)
        .map(|p| {
            let w = line.speed_for_power_radps(p);
            (w * RADPS_TO_RPM, p / w.max(1e-6))
        })
        .collect();
    f.line("optimal operating line".into(), (0, 0, 0), Kind::Line, opt);
    for (i, r) in runs.iter().enumerate() {
        let pts = fuelled_points(r);
        f.line(named("operating points (fuelled)", r, runs.len()), PALETTE[i][1], Kind::Points, sample(pts, 6000));
    }
    f.legend_outside = true;
    f.fit().caption(
        "The engine's operating points while fuelled, on its brake-specific fuel consumption map (grams of fuel per \\
         kWh of work: darker is better, the colour bar gives the values), which ends at the full-load curve \\
         (dashed). A good controller keeps the points on or near the optimal operating line (black), where each \\
         power costs the least fuel; points far below it are the engine loaded lightly, at a poor BSFC",
    )
}

/// The engine's operating points (rpm, N*m) of the record's rows on which
/// it was fuelled and delivered torque.
pub(super) fn fuelled_points(r: &RunData) -> Vec<(f64, f64)> {
    r.get("sensors.engine_speed_radps")
        .iter()
        .zip(r.get("sensors.engine_torque_nm"))
        .zip(r.get("sensors.engine_fuel_rate_gps"))
        .filter(|((_, t), fuel)| **fuel > 0.0 && **t > 0.0)
        .map(|((w, t), _)| (w * RADPS_TO_RPM, *t))
        .collect()
}

/// Fig. 5.11: a machine's operating points on its efficiency map (from the
/// machine's loss model: copper, inverter and iron losses).
pub fn machine_map(runs: &[&RunData], mg2: bool) -> Figure {
    let (name, file, title) = if mg2 {
        ("MG2", "09_mg2_efficiency", "Fig. 5.11 MG2 operating points on its efficiency map")
    } else {
        ("MG1", "10_mg1_efficiency", "Fig. 5.11 MG1 operating points on its efficiency map")
    };
    let mut f = Figure::new(file, title, runs, &format!("{name} speed (rpm)"), &format!("{name} torque (N*m)"));
    let m = if mg2 { &runs[0].vehicle.spec.mg2 } else { &runs[0].vehicle.spec.mg1 };
    let model = vehicle::PowerModel::new(m);
    let xs = grid(-m.max_speed_rpm, m.max_speed_rpm, MAP_COLUMNS);
    let ys = grid(-m.max_torque_nm, m.max_torque_nm, MAP_ROWS);
    let values = ys
        .iter()
        .map(|&t| {
            xs.iter()
                .map(|&rpm| {
                    let w = rpm / RADPS_TO_RPM;
                    let limit = m.max_torque_nm.min(m.max_power_w / w.abs().max(1e-6));
                    let mech = t * w;
                    if t.abs() > limit + 1e-9 || mech.abs() < 1.0 {
                        return f64::NAN;
                    }
                    let el = model.electric_w(t, w);
                    let eta = if mech > 0.0 { mech / el } else { el / mech };
                    if eta.is_finite() && eta > 0.0 { 100.0 * eta.min(1.0) } else { f64::NAN }
                })
                .collect()
        })
        .collect();
    let range = (50.0, 100.0);
    f.heat = Some(Heat { label: "efficiency (%)".into(), xs, ys, values, range, ticks: colour_ticks(range) });
    let (speed, torque) = if mg2 {
        ("sensors.mg2_speed_radps", "sensors.mg2_torque_nm")
    } else {
        ("sensors.mg1_speed_radps", "sensors.mg1_torque_nm")
    };
    for (i, r) in runs.iter().enumerate() {
        let pts: Vec<(f64, f64)> = r
            .get(speed)
            .iter()
            .zip(r.get(torque))
            .filter(|(_, t)| t.abs() > 0.5)
            .map(|(w, t)| (w * RADPS_TO_RPM, *t))
            .collect();
        f.line(named("operating points", r, runs.len()), PALETTE[i][1], Kind::Points, sample(pts, 6000));
    }
    f.legend_outside = true;
    f.fit().caption(
        "The machine's operating points on its efficiency map (motoring in the first and third quadrants, \\
         generating in the second and fourth), from its loss model: copper, iron and inverter losses. The map \\
         ends at the machine's torque and power limits; look for most points where the map is light (efficient), \\
         and few at high torque and low speed, where the copper losses are large",
    )
}
