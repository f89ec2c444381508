//! The figures as data: what each plots, in which units, over which extents.
//! Drawing ([`crate::draw`]) only renders these, so a test can check a
//! figure's extents against the data without reading pixels.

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
    /// Horizontal spans: the points in pairs, (start, lane) and (end, lane),
    /// each pair drawn as a thick bar (a state held over a time).
    Spans,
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
    /// are clamped), shown as a colour bar beside the plot.
    pub range: (f64, f64),
    /// The colour bar's ticks, inside `range`.
    pub ticks: Vec<f64>,
}

/// One horizontal bar of a bar chart, in its lane (see [`Figure::y_lanes`]):
/// its value for each run, in the runs' order.
#[derive(Debug, Clone)]
pub struct Bar {
    pub label: String,
    pub segments: Vec<(String, f64)>,
}

#[derive(Debug, Clone, Default)]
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
    /// A horizontal bar chart instead of x-y series: x is the value, each
    /// bar in its lane of [`Figure::y_lanes`].
    pub bars: Vec<Bar>,
    /// The legend names of the runs (bar charts).
    pub runs: Vec<String>,
    /// Named lanes: the y axis shows these names at these values, and
    /// nothing else (modes, units, bars).
    pub y_lanes: Vec<(f64, String)>,
    /// The legend beside the plot rather than over it (maps, whose every
    /// corner holds data).
    pub legend_outside: bool,
    /// What the figure shows and what to look for in it (the page's caption).
    pub caption: String,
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

/// Ticks for a colour bar over `range`: about six round values inside it.
pub fn colour_ticks(range: (f64, f64)) -> Vec<f64> {
    let span = (range.1 - range.0).abs().max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (range.0 / step).ceil() * step;
    (0..=7).map(|k| first + k as f64 * step).filter(|v| *v <= range.1 + 1e-9 * span).collect()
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
            runs: names,
            ..Figure::default()
        }
    }

    fn caption(mut self, text: &str) -> Figure {
        self.caption = text.to_string();
        self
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
    ]
    .into_iter()
    // the audit is the plant's: a summary recomputed from a record has none
    .chain(runs.iter().any(|r| r.summary.recomputed.is_none()).then(|| energy(runs)))
    .chain(network(runs))
    .chain(clutch_jerk(runs))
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
    let mut f = Figure::new("12_network", "Real time: held frames, lost units and events", runs, "time (s)", "");
    for (i, u) in bus::UnitId::CONTROLLERS.iter().enumerate() {
        f.y_lanes.push((i as f64 + 1.0, u.name().to_string()));
    }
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
    Some(f.caption(
        "A real-time run's network, one lane per unit: the ticks on which its frame came too late and the last one \
         was held, those on which the unit was lost and its safe state applied, and its events (lost, rejoined, \
         announced, handed over). A healthy run has an empty figure; a swap shows one hand-over event.",
    ))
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
        // the time outside is the summary's, counted at every 1 ms tick; the
        // points are the recorded rows among them
        let label = format!(
            "outside the band: {:.3} s ({} ticks; {} recorded rows shown)",
            r.summary.trace_violation_s,
            r.summary.trace_violation_ticks,
            out.len()
        );
        f.line(named(&label, r, runs.len()), PALETTE[i][1], Kind::Points, out);
    }
    f.fit().caption(
        "The vehicle's speed against the cycle's reference (dashed), inside the EPA driver tolerance: 2 mph either \
         side, within 1 s (grey). The points are recorded rows outside the band; the legend gives the time outside \
         as the summary counts it, at every 1 ms tick. A driver that follows the cycle stays inside the band \
         throughout (violations 0)",
    )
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
    f.fit().caption(
        "The torque the HVC asks of the engine (dashed) and what the engine delivers at its crankshaft. While it \
         runs the delivered torque should follow the request within a few ticks; it is zero while the engine is \
         off and negative for the moment MG1 motors it to a start",
    )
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
    f.fit().caption(
        "The battery's state of charge against the statechart's low and high limits (dashed). A charge-sustaining \
         controller keeps it between them and ends the cycle near its start; the summary's SOC-corrected fuel \
         economy charges the difference to the fuel",
    )
}

/// Figs. 5.5, 5.6: a machine's speed.
pub fn machine_speed(runs: &[&RunData], file: &str, title: &str, signal: &str, name: &str) -> Figure {
    let mut f = Figure::new(file, title, runs, "time (s)", &format!("{name} speed (rpm)"));
    for (i, r) in runs.iter().enumerate() {
        f.trace((&format!("{name} speed"), r, runs.len()), PALETTE[i][0], Kind::Line, (signal, RADPS_TO_RPM));
    }
    f.fit().caption(
        "A machine's speed over the cycle. MG2 is geared to the wheels, so its speed is the vehicle's; MG1 sets the \
         engine's speed through the planetary gear (with the clutch on carrier 1 it also drives in EV mode). Look \
         for speeds inside the machine's limit and no oscillation after a mode change",
    )
}

/// The lanes of the modes figure: (signal, its value, the lane's name),
/// top to bottom.
const MODE_LANES: [(&str, f64, &str); 5] = [
    ("hvc.vehicle_mode_enum", 1.0, "vehicle: hybrid"),
    ("hvc.vehicle_mode_enum", 0.0, "vehicle: EV"),
    ("hvc.engine_mode_enum", 2.0, "engine: power"),
    ("hvc.engine_mode_enum", 1.0, "engine: idle"),
    ("hvc.engine_mode_enum", 0.0, "engine: off"),
];

/// The spans (start, end) of the rows where `values` equal `v`: a state
/// holds from its first row to the next row's time.
fn spans(time_s: &[f64], values: &[f64], v: f64) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, (t, x)) in time_s.iter().zip(values).enumerate() {
        let end = time_s.get(i + 1).copied().unwrap_or(*t);
        match (start, (*x - v).abs() < 1e-9) {
            (None, true) => start = Some((*t, end)),
            (Some((s0, _)), true) => start = Some((s0, end)),
            (Some(span), false) => {
                out.push(span);
                start = None;
            }
            (None, false) => {}
        }
    }
    out.extend(start);
    out
}

/// Figs. 5.7, 5.9: the engine's and the vehicle's mode over time, each
/// state a labelled lane.
pub fn modes(runs: &[&RunData]) -> Figure {
    let mut f = Figure::new("06_modes", "Figs. 5.7/5.9 Engine and vehicle mode", runs, "time (s)", "");
    let n = MODE_LANES.len();
    for (k, (_, _, name)) in MODE_LANES.iter().enumerate() {
        f.y_lanes.push(((n - k) as f64, name.to_string()));
    }
    for (i, r) in runs.iter().enumerate() {
        // a second run just below the first, in its own colours
        let offset = -0.22 * i as f64;
        for (k, (signal, v, name)) in MODE_LANES.iter().enumerate() {
            let lane = (n - k) as f64 + offset;
            let pts =
                spans(&r.time_s, r.get(signal), *v).into_iter().flat_map(|(a, b)| [(a, lane), (b, lane)]).collect();
            let vehicle = signal.starts_with("hvc.vehicle");
            let colour = PALETTE[i][if vehicle { 0 } else { 1 }];
            // two runs: the legend tells their colours apart, once per mode
            let label = match (runs.len(), k) {
                (1, _) => name.to_string(),
                (_, 0) => named("vehicle mode", r, runs.len()),
                (_, 2) => named("engine mode", r, runs.len()),
                _ => String::new(),
            };
            f.series.push(Series { label, color: colour, kind: Kind::Spans, points: pts });
        }
    }
    f.x_range = (0.0, runs.iter().filter_map(|r| r.time_s.last()).fold(1.0, |a, b| a.max(*b)));
    // room above the lanes for the legend of two runs
    let top = if runs.len() > 1 { 1.5 } else { 0.6 };
    f.y_range = (0.4 - 0.22 * (runs.len() - 1) as f64, n as f64 + top);
    f.caption(
        "Each lane is a state, filled where it holds: the vehicle in EV or hybrid mode, the engine off, idling or \
         delivering power. Look for the engine running only when the statechart's rules call for it (power demand, \
         low SOC, speed, warm-up) and for few, not many short, engine-on episodes; the summary gives the shares.",
    )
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
    f.fit().caption(
        "The engine's speed with MG1's: through the planetary gear MG1 holds the engine at the speed the HVC chose. \
         At each start MG1 spins the engine up; in EV mode both are still or MG1 turns with the clutch engaged",
    )
}

mod energy;
mod jerk;
mod maps;
pub mod optimum;

pub use energy::energy;
pub use jerk::clutch_jerk;
pub use maps::{bsfc, machine_map};

#[cfg(test)]
mod tests;
