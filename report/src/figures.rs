//! The figures as data: what each plots, in which units, over which extents.
//! Drawing ([`crate::draw`]) only renders these, so a test can check a
//! figure's extents against the data without reading pixels.

use record::summary::Losses;
use vehicle::{MPH_TO_MPS, RPM_TO_RADPS};

const MPS_TO_MPH: f64 = 1.0 / MPH_TO_MPS;
const RADPS_TO_RPM: f64 = 1.0 / RPM_TO_RADPS;

use crate::data::RunData;

/// An RGB colour.
pub type Rgb = (u8, u8, u8);

/// Colours of the first run, then of the `--vs` run.
pub const PALETTE: [[Rgb; 3]; 2] =
    [[(31, 119, 180), (214, 39, 40), (44, 160, 44)], [(255, 127, 14), (148, 103, 189), (140, 86, 75)]];
pub const REFERENCE: Rgb = (60, 60, 60);
pub const LIMIT: Rgb = (120, 120, 120);

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Line,
    /// A dashed reference (limits).
    Dashed,
    Points,
    /// Points joined by a line (a sweep's values of one axis).
    LinePoints,
    /// Large points, not joined (a sweep's draws).
    Markers,
}

#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub color: Rgb,
    pub kind: Kind,
    pub points: Vec<(f64, f64)>,
}

/// A shaded band between two curves on a common x.
#[derive(Debug, Clone)]
pub struct Band {
    pub label: String,
    pub color: Rgb,
    /// (x, low, high)
    pub points: Vec<(f64, f64, f64)>,
}

/// A map drawn as coloured cells (BSFC, machine efficiency).
#[derive(Debug, Clone)]
pub struct Heat {
    /// What the colour means, with its unit and range.
    pub label: String,
    pub xs: Vec<f64>,
    pub ys: Vec<f64>,
    /// `values[j][i]` at `(xs[i], ys[j])`; `NaN`: not a point of the map.
    pub values: Vec<Vec<f64>>,
    /// The colour scale: `range.0` dark, `range.1` light (values beyond
    /// are clamped).
    pub range: (f64, f64),
}

/// One stacked bar: its segments from the bottom up.
#[derive(Debug, Clone)]
pub struct Bar {
    pub label: String,
    pub segments: Vec<(String, f64)>,
}

#[derive(Debug, Clone)]
pub struct Figure {
    /// File name without extension (`01_speed`).
    pub file: String,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub series: Vec<Series>,
    pub bands: Vec<Band>,
    pub heat: Option<Heat>,
    /// A stacked bar chart instead of x-y series (x is the bar index).
    pub bars: Vec<Bar>,
    /// The legend names of the runs (bar charts).
    pub runs: Vec<String>,
}

/// At most this many points of a series are drawn (a pixel column holds a
/// few; every extreme is kept).
const MAX_POINTS: usize = 8000;

/// Every `n`-th point, plus the min and max of each stride, in order.
pub fn thin(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points;
    }
    let stride = points.len().div_ceil(MAX_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    for chunk in points.chunks(stride) {
        let lo = chunk.iter().enumerate().min_by(|a, b| a.1.1.total_cmp(&b.1.1)).map(|(i, _)| i).unwrap_or(0);
        let hi = chunk.iter().enumerate().max_by(|a, b| a.1.1.total_cmp(&b.1.1)).map(|(i, _)| i).unwrap_or(0);
        let (a, b) = (lo.min(hi), lo.max(hi));
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

/// The extent of the values, padded by 4 % (and a unit where all are equal).
pub fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        return (lo - 1.0, hi + 1.0);
    }
    let pad = 0.04 * (hi - lo);
    (lo - pad, hi + pad)
}

impl Figure {
    fn new(file: &str, title: &str, runs: &[&RunData], x_label: &str, y_label: &str) -> Figure {
        let names: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
        Figure {
            file: file.to_string(),
            title: format!("{title}: {}", names.join(" vs ")),
            x_label: x_label.to_string(),
            y_label: y_label.to_string(),
            x_range: (0.0, 1.0),
            y_range: (0.0, 1.0),
            series: Vec::new(),
            bands: Vec::new(),
            heat: None,
            bars: Vec::new(),
            runs: names,
        }
    }

    /// Sets the extents from everything plotted.
    fn fit(mut self) -> Figure {
        let xs = self.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
        let xs = xs.chain(self.bands.iter().flat_map(|b| b.points.iter().map(|p| p.0)));
        let xs: Vec<f64> = xs.chain(self.heat.iter().flat_map(|h| h.xs.iter().cloned())).collect();
        let ys = self.series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
        let ys = ys.chain(self.bands.iter().flat_map(|b| b.points.iter().flat_map(|p| [p.1, p.2])));
        let ys: Vec<f64> = ys.chain(self.heat.iter().flat_map(|h| h.ys.iter().cloned())).collect();
        self.x_range = extent(xs.into_iter());
        self.y_range = extent(ys.into_iter());
        if let Some(h) = &self.heat {
            // a map fills the plot exactly
            let (x0, x1) = (h.xs.first().copied().unwrap_or(0.0), h.xs.last().copied().unwrap_or(1.0));
            let (y0, y1) = (h.ys.first().copied().unwrap_or(0.0), h.ys.last().copied().unwrap_or(1.0));
            self.x_range = (self.x_range.0.min(x0), self.x_range.1.max(x1));
            self.y_range = (self.y_range.0.min(y0), self.y_range.1.max(y1));
        }
        self
    }

    fn line(&mut self, label: String, color: Rgb, kind: Kind, points: Vec<(f64, f64)>) {
        let points = if kind == Kind::Points { points } else { thin(points) };
        self.series.push(Series { label, color, kind, points });
    }

    /// A signal of run `r` (of `runs`) over time, scaled.
    fn trace(
        &mut self,
        (label, r, runs): (&str, &RunData, usize),
        color: Rgb,
        kind: Kind,
        (signal, scale): (&str, f64),
    ) {
        self.line(named(label, r, runs), color, kind, over_time(r, signal, scale));
    }
}

/// `label` with the run's name when there are two runs.
fn named(label: &str, run: &RunData, runs: usize) -> String {
    if runs > 1 { format!("{label} ({})", run.label) } else { label.to_string() }
}

fn over_time(r: &RunData, signal: &str, scale: f64) -> Vec<(f64, f64)> {
    r.time_s.iter().zip(r.get(signal)).map(|(t, v)| (*t, v * scale)).collect()
}

/// At most `n` evenly spaced points of a scatter.
fn sample(points: Vec<(f64, f64)>, n: usize) -> Vec<(f64, f64)> {
    if points.len() <= n {
        return points;
    }
    let step = points.len() as f64 / n as f64;
    (0..n).map(|i| points[(i as f64 * step) as usize]).collect()
}

/// Every figure of the report, for one run or two.
pub fn all(runs: &[&RunData]) -> Vec<Figure> {
    vec![
        speed(runs),
        engine_torque(runs),
        soc(runs),
        machine_speed(runs, "04_mg2_speed", "Fig. 5.5 MG2 speed", "sensors.mg2_speed_radps", "MG2"),
        machine_speed(runs, "05_mg1_speed", "Fig. 5.6 MG1 speed", "sensors.mg1_speed_radps", "MG1"),
        modes(runs),
        engine_vs_mg1(runs),
        bsfc(runs),
        machine_map(runs, true),
        machine_map(runs, false),
        energy(runs),
    ]
    .into_iter()
    .chain(network(runs))
    .collect()
}

/// A real-time run: per unit (lane 1 driver ... 5 mg2_ecu), the recorded
/// ticks on which its frame was held (it missed its deadline) and those on
/// which it was lost (the safe state applied), and its events. `None` when
/// no run is a real-time one.
pub fn network(runs: &[&RunData]) -> Option<Figure> {
    if !runs.iter().any(|r| r.summary.mode == "realtime") {
        return None;
    }
    let mut f = Figure::new(
        "12_network",
        "Real time: held frames, lost units and events",
        runs,
        "time (s)",
        "unit: 1 driver, 2 hvc_ecu, 3 engine_ecu, 4 mg1_ecu, 5 mg2_ecu",
    );
    for (n, r) in runs.iter().enumerate() {
        // Sensors(k) tells of tick k - 1
        let bits = |name: &str, bit: u32, lane: f64| -> Vec<(f64, f64)> {
            r.time_s
                .iter()
                .zip(r.get(name))
                .filter(|(_, b)| (**b as u32) & bit != 0)
                .map(|(t, _)| (t - bus::TICK_S, lane))
                .collect()
        };
        let lane = |i: usize| i as f64 + 1.0 + 0.3 * n as f64;
        let mut held = Vec::new();
        let mut lost = Vec::new();
        for i in 0..5 {
            let l = bits("sensors.net_lost_units_bits", 1 << i, lane(i) + 0.12);
            let h: Vec<(f64, f64)> = bits("sensors.net_held_units_bits", 1 << i, lane(i))
                .into_iter()
                .filter(|p| !l.iter().any(|q| (q.0 - p.0).abs() < 1e-9))
                .collect();
            held.extend(h);
            lost.extend(l);
        }
        f.line(named("frame held (a miss)", r, runs.len()), PALETTE[n][0], Kind::Points, held);
        f.line(named("unit lost (safe state)", r, runs.len()), PALETTE[n][1], Kind::Points, lost);
        let events: Vec<(f64, f64)> = r
            .summary
            .realtime
            .iter()
            .flat_map(|rt| &rt.events)
            .filter_map(|e| {
                let i = bus::UnitId::CONTROLLERS.iter().position(|u| e.unit == u.name())?;
                Some((e.time_s, lane(i) + 0.24))
            })
            .collect();
        f.line(
            named("event (lost, rejoined, announced, handover)", r, runs.len()),
            PALETTE[n][2],
            Kind::Points,
            events,
        );
    }
    let mut f = f.fit();
    f.x_range = (0.0, runs.iter().filter_map(|r| r.time_s.last()).fold(1.0, |a, b| a.max(*b)));
    f.y_range = (0.5, 5.9);
    Some(f)
}

/// Fig. 5.2: speed against the trace, the EPA band, the violations.
pub fn speed(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new("01_speed", "Fig. 5.2 Vehicle speed vs the cycle", runs, "time (s)", "speed (mph)");
    let first = runs[0];
    let mut cur = [driver::Cursor::default(); 2];
    let band: Vec<(f64, f64, f64)> = first
        .time_s
        .iter()
        .map(|&t| {
            let (lo, hi) = first.cycle.tolerance_band_at(&mut cur, t);
            (t, lo * MPS_TO_MPH, hi * MPS_TO_MPH)
        })
        .collect();
    f.bands.push(Band { label: "EPA driver tolerance".into(), color: (200, 200, 200), points: thin_band(&band) });
    f.line(
        format!("{} reference", first.cycle.name),
        REFERENCE,
        Kind::Dashed,
        over_time(first, "driver.ref_speed_mps", MPS_TO_MPH),
    );
    for (i, r) in runs.iter().enumerate() {
        let v = over_time(r, "sensors.vehicle_speed_mps", MPS_TO_MPH);
        let mut cur = [driver::Cursor::default(); 2];
        let out: Vec<(f64, f64)> = v
            .iter()
            .filter(|(t, s)| {
                let (lo, hi) = r.cycle.tolerance_band_at(&mut cur, *t);
                *s < lo * MPS_TO_MPH - 1e-9 || *s > hi * MPS_TO_MPH + 1e-9
            })
            .cloned()
            .collect();
        f.line(named("vehicle speed", r, runs.len()), PALETTE[i][0], Kind::Line, v);
        let n = out.len();
        f.line(named(&format!("outside the band ({n} samples)"), r, runs.len()), PALETTE[i][1], Kind::Points, out);
    }
    f.fit()
}

fn thin_band(b: &[(f64, f64, f64)]) -> Vec<(f64, f64, f64)> {
    let stride = b.len().div_ceil(MAX_POINTS).max(1);
    b.iter().step_by(stride).cloned().collect()
}

/// Fig. 5.3: engine torque requested and delivered.
pub fn engine_torque(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new("02_engine_torque", "Fig. 5.3 Engine torque", runs, "time (s)", "torque (N*m)");
    for (i, r) in runs.iter().enumerate() {
        f.trace(("requested", r, runs.len()), PALETTE[i][1], Kind::Dashed, ("hvc.engine_torque_req_nm", 1.0));
        f.trace(("delivered", r, runs.len()), PALETTE[i][0], Kind::Line, ("sensors.engine_torque_nm", 1.0));
    }
    f.fit()
}

/// Fig. 5.4: SOC with the statechart's limits.
pub fn soc(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new("03_soc", "Fig. 5.4 Battery state of charge", runs, "time (s)", "SOC (%)");
    let c = &runs[0].vehicle.spec.control;
    let t_end = runs.iter().filter_map(|r| r.time_s.last()).cloned().fold(0.0, f64::max);
    for (name, v) in [("SOC low limit", c.soc_low_frac), ("SOC high limit", c.soc_high_frac)] {
        f.line(format!("{name} {:.0} %", 100.0 * v), LIMIT, Kind::Dashed, vec![(0.0, 100.0 * v), (t_end, 100.0 * v)]);
    }
    for (i, r) in runs.iter().enumerate() {
        f.trace(("SOC", r, runs.len()), PALETTE[i][0], Kind::Line, ("sensors.battery_soc_frac", 100.0));
    }
    f.fit()
}

/// Figs. 5.5, 5.6: a machine's speed.
pub fn machine_speed(runs: &[&RunData], file: &str, title: &str, signal: &str, name: &str) -> Figure {
    let mut f = Figure::new(file, title, runs, "time (s)", &format!("{name} speed (rpm)"));
    for (i, r) in runs.iter().enumerate() {
        f.trace((&format!("{name} speed"), r, runs.len()), PALETTE[i][0], Kind::Line, (signal, RADPS_TO_RPM));
    }
    f.fit()
}

/// Figs. 5.7, 5.9: engine and vehicle mode with the vehicle speed.
pub fn modes(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new(
        "06_modes",
        "Figs. 5.7/5.9 Engine and vehicle mode",
        runs,
        "time (s)",
        "speed (mph); engine mode 0 off, 10 idle, 20 power; vehicle mode 30 EV, 40 hybrid",
    );
    for (i, r) in runs.iter().enumerate() {
        f.trace(
            ("vehicle speed (mph)", r, runs.len()),
            PALETTE[i][0],
            Kind::Line,
            ("sensors.vehicle_speed_mps", MPS_TO_MPH),
        );
        f.trace(("engine mode", r, runs.len()), PALETTE[i][1], Kind::Line, ("hvc.engine_mode_enum", 10.0));
        let vm = r.time_s.iter().zip(r.get("hvc.vehicle_mode_enum")).map(|(t, m)| (*t, 30.0 + 10.0 * m)).collect();
        f.line(named("vehicle mode", r, runs.len()), PALETTE[i][2], Kind::Line, vm);
    }
    f.fit()
}

/// Fig. 5.8: engine speed with MG1 speed.
pub fn engine_vs_mg1(runs: &[&RunData]) -> Figure {
    let mut f =
        Figure::new("07_engine_mg1_speed", "Fig. 5.8 Engine speed and MG1 speed", runs, "time (s)", "speed (rpm)");
    for (i, r) in runs.iter().enumerate() {
        f.trace(
            ("engine speed", r, runs.len()),
            PALETTE[i][0],
            Kind::Line,
            ("sensors.engine_speed_radps", RADPS_TO_RPM),
        );
        f.trace(("MG1 speed", r, runs.len()), PALETTE[i][1], Kind::Line, ("sensors.mg1_speed_radps", RADPS_TO_RPM));
    }
    f.fit()
}

/// Fig. 5.10: engine operating points on the BSFC map, with the optimal line.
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
    // the map, masked above full load
    let full = |rpm: f64| interp(&e.full_load_speed_rpm, &e.full_load_torque_nm, rpm);
    let values: Vec<Vec<f64>> = e
        .bsfc_torque_nm
        .iter()
        .enumerate()
        .map(|(j, t)| {
            e.bsfc_speed_rpm
                .iter()
                .enumerate()
                .map(|(i, s)| if *t <= full(*s) + 1e-9 { e.bsfc_g_per_kwh[j][i] } else { f64::NAN })
                .collect()
        })
        .collect();
    // the best BSFC dark, twice it and above light (the low-torque corner runs to thousands)
    let best = values.iter().flatten().cloned().filter(|v| v.is_finite()).fold(f64::INFINITY, f64::min);
    let range = (best, 2.0 * best);
    f.heat = Some(Heat {
        label: format!("BSFC {:.0} (dark) to {:.0}+ g/kWh (light)", range.0, range.1),
        xs: e.bsfc_speed_rpm.clone(),
        ys: e.bsfc_torque_nm.clone(),
        values,
        range,
    });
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
        let pts: Vec<(f64, f64)> = r
            .get("sensors.engine_speed_radps")
            .iter()
            .zip(r.get("sensors.engine_torque_nm"))
            .zip(r.get("sensors.engine_fuel_rate_gps"))
            .filter(|((_, t), fuel)| **fuel > 0.0 && **t > 0.0)
            .map(|((w, t), _)| (w * RADPS_TO_RPM, *t))
            .collect();
        f.line(named("operating points (fuelled)", r, runs.len()), PALETTE[i][1], Kind::Points, sample(pts, 6000));
    }
    f.fit()
}

fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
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
    const N: usize = 60;
    let xs: Vec<f64> = (0..=N).map(|i| -m.max_speed_rpm + 2.0 * m.max_speed_rpm * i as f64 / N as f64).collect();
    let ys: Vec<f64> = (0..=N).map(|j| -m.max_torque_nm + 2.0 * m.max_torque_nm * j as f64 / N as f64).collect();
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
    f.heat =
        Some(Heat { label: "efficiency 50 % (dark) to 100 % (light)".into(), xs, ys, values, range: (50.0, 100.0) });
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
    f.fit()
}

/// The energy audit as stacked bars (MJ): for each run, the sources (fuel,
/// battery discharged) and where the energy went (every loss, the battery
/// charged, and what is left: kinetic and grade energy, closure error).
pub fn energy(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new("11_energy", "Energy audit: sources and where they went", runs, "", "energy (MJ)");
    type Loss = (&'static str, fn(&Losses) -> f64);
    const LOSSES: [Loss; 14] = [
        ("engine", |l| l.engine_j),
        ("engine start fuel", |l| l.engine_start_fuel_j),
        ("MG1", |l| l.mg1_j),
        ("MG2", |l| l.mg2_j),
        ("battery loss", |l| l.battery_j),
        ("battery coulombic", |l| l.battery_coulombic_j),
        ("boost converter", |l| l.boost_converter_j),
        ("accessories", |l| l.accessories_j),
        ("aerodynamic drag", |l| l.aerodynamic_j),
        ("rolling resistance", |l| l.rolling_j),
        ("friction brakes", |l| l.friction_brakes_j),
        ("driveline", |l| l.driveline_j),
        ("gear meshes", |l| l.gear_mesh_j),
        ("clutch", |l| l.clutch_j),
    ];
    for (i, r) in runs.iter().enumerate() {
        let a = &r.summary.energy_audit;
        let fuel = a.fuel_chemical_j / 1e6;
        let battery = a.battery_chemical_j / 1e6;
        // runs in the title's order
        let suffix = if runs.len() > 1 { format!(", run {} of the title", i + 1) } else { String::new() };
        let sources = vec![("fuel".to_string(), fuel), ("battery discharged".to_string(), battery.max(0.0))];
        let mut sinks: Vec<(String, f64)> =
            LOSSES.iter().map(|(l, get)| (l.to_string(), get(&a.losses) / 1e6)).collect();
        sinks.push(("battery charged".into(), (-battery).max(0.0)));
        let listed: f64 = sinks.iter().map(|s| s.1).sum();
        sinks.push(("kinetic, grade, closure".into(), fuel + battery.max(0.0) - listed));
        f.bars.push(Bar { label: format!("sources{suffix}"), segments: sources });
        f.bars.push(Bar { label: format!("where it went{suffix}"), segments: sinks });
    }
    f.x_range = (0.0, f.bars.len() as f64);
    let tops = f.bars.iter().map(|b| b.segments.iter().map(|s| s.1.max(0.0)).sum::<f64>());
    let bottoms = f.bars.iter().map(|b| b.segments.iter().map(|s| s.1.min(0.0)).sum::<f64>());
    f.y_range = extent(tops.chain(bottoms).chain([0.0]));
    f
}

#[cfg(test)]
mod tests;
