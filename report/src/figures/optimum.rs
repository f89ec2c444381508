//! The optimum of a cycle (`launch optimize --vs RUN`) beside runs of it:
//! SOC trajectories side by side, when the engine ran, and where on its
//! BSFC map.

use super::maps::fuelled_points;
use super::{Figure, Kind, LIMIT, Rgb, Series, bsfc, sample, spans};
use crate::data::RunData;

/// What the figures need of the optimum: one entry a step.
#[derive(Debug, Clone, Default)]
pub struct OptimalRun {
    /// "optimum (dynamic programming)" or the like.
    pub label: String,
    pub time_s: Vec<f64>,
    pub soc_frac: Vec<f64>,
    pub engine_on: Vec<bool>,
    pub engine_speed_rpm: Vec<f64>,
    pub engine_torque_nm: Vec<f64>,
}

/// The optimum's colour, then the runs'.
const OPTIMUM: Rgb = (0, 0, 0);
const RUNS: [Rgb; 6] = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75)];

fn colour(i: usize) -> Rgb {
    RUNS[i % RUNS.len()]
}

/// The name of a run in these figures' legends: its HVC build's, without
/// the version (every run here is of one vehicle and cycle).
fn short(r: &RunData) -> String {
    let hvc = r.summary.processes.iter().find(|p| p.unit == "hvc_ecu").map(|p| p.build.clone());
    let name = |b: String| b.split_whitespace().next().map(str::to_string).unwrap_or(b);
    hvc.map(name).unwrap_or_else(|| r.label.clone())
}

/// The legend names the runs: the title says what they ran.
fn titled(file: &str, title: &str, runs: &[&RunData], x: &str, y: &str) -> Figure {
    let what = runs.first().map(|r| format!(", {} over {}", r.vehicle.name(), r.cycle.name)).unwrap_or_default();
    Figure {
        file: file.into(),
        title: format!("{title}{what}: the optimum and {} run(s)", runs.len()),
        x_label: x.into(),
        y_label: y.into(),
        ..Figure::default()
    }
}

/// Every figure of the optimum beside `runs`.
pub fn all(o: &OptimalRun, runs: &[&RunData]) -> Vec<Figure> {
    vec![soc(o, runs), engine_on(o, runs), engine_points(o, runs)]
}

/// The SOC trajectories side by side: the optimum's and each run's.
pub fn soc(o: &OptimalRun, runs: &[&RunData]) -> Figure {
    let mut f = titled("optimum_soc", "SOC trajectories", runs, "time (s)", "SOC (%)");
    if let Some(r) = runs.first() {
        let c = &r.vehicle.spec.control;
        let t_end = o.time_s.last().copied().unwrap_or(1.0);
        for (name, v) in [("SOC low limit", c.soc_low_frac), ("SOC high limit", c.soc_high_frac)] {
            let label = format!("{name} {:.0} %", 100.0 * v);
            f.line(label, LIMIT, Kind::Dashed, vec![(0.0, 100.0 * v), (t_end, 100.0 * v)]);
        }
    }
    let pts = o.time_s.iter().zip(&o.soc_frac).map(|(t, s)| (*t, 100.0 * s)).collect();
    f.line(o.label.clone(), OPTIMUM, Kind::Line, pts);
    for (i, r) in runs.iter().enumerate() {
        let soc = r.get("sensors.battery_soc_frac");
        f.line(short(r), colour(i), Kind::Line, r.time_s.iter().zip(soc).map(|(t, s)| (*t, 100.0 * s)).collect());
    }
    f.fit().caption(
        "The battery's state of charge of the optimum (black: dynamic programming over the whole cycle, known in \
         advance) and of each run. The optimum spends the battery where the engine would run poorly and charges it \
         where the engine's extra power is cheap; a strategy that tracks its shape burns close to its fuel. The \
         limits (dashed) are the rule-based statechart's",
    )
}

/// When the engine ran: a lane for the optimum, one for each run.
pub fn engine_on(o: &OptimalRun, runs: &[&RunData]) -> Figure {
    let mut f = titled("optimum_engine_on", "Engine on", runs, "time (s)", "");
    let n = runs.len() + 1;
    let lane = |f: &mut Figure, k: usize, label: String, colour: Rgb, on: Vec<(f64, f64)>| {
        let y = (n - k) as f64;
        f.y_lanes.push((y, label.clone()));
        let points = on.into_iter().flat_map(|(a, b)| [(a, y), (b, y)]).collect();
        f.series.push(Series { label, color: colour, kind: Kind::Spans, points });
    };
    let on: Vec<f64> = o.engine_on.iter().map(|b| f64::from(u8::from(*b))).collect();
    lane(&mut f, 0, o.label.clone(), OPTIMUM, spans(&o.time_s, &on, 1.0));
    for (i, r) in runs.iter().enumerate() {
        let on: Vec<f64> =
            r.get("sensors.engine_fuel_rate_gps").iter().map(|g| f64::from(u8::from(*g > 0.0))).collect();
        lane(&mut f, i + 1, short(r), colour(i), spans(&r.time_s, &on, 1.0));
    }
    f.x_range = (0.0, o.time_s.last().copied().unwrap_or(1.0).max(1.0));
    f.y_range = (0.4, n as f64 + 0.6);
    f.caption(
        "Where the engine was fuelled: the optimum's schedule (top) and each run's. The optimum runs the engine in \
         fewer, longer episodes at the cycle's high-power stretches; a strategy with many short ones pays for each \
         start and for running the engine lightly loaded",
    )
}

/// The optimum's and each run's fuelled operating points on the BSFC map.
pub fn engine_points(o: &OptimalRun, runs: &[&RunData]) -> Figure {
    let Some(first) = runs.first() else { return titled("optimum_engine_bsfc", "", runs, "", "") };
    let mut f = bsfc(&[first]);
    let title = titled("optimum_engine_bsfc", "Engine operating points on the BSFC map", runs, "", "").title;
    f.file = "optimum_engine_bsfc".into();
    f.title = title;
    // the map's lines, not the first run's points: every run's are added below, in its colour
    f.series.retain(|s| s.kind != Kind::Points);
    for (i, r) in runs.iter().enumerate() {
        let points = sample(fuelled_points(r), 3000);
        f.series.push(Series { label: short(r), color: colour(i), kind: Kind::Points, points });
    }
    let on = o.engine_on.iter().zip(o.engine_speed_rpm.iter().zip(&o.engine_torque_nm));
    let pts = on.filter(|(on, _)| **on).map(|(_, (s, t))| (*s, *t)).collect();
    f.series.push(Series { label: o.label.clone(), color: OPTIMUM, kind: Kind::Markers, points: pts });
    f.caption(
        "The engine's fuelled operating points on its BSFC map: the optimum's (black markers, one a step) and each \
         run's (one a record row, sampled). The optimum runs near the optimal operating line at powers where the \
         map is best; points below it are the engine loaded lightly",
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_optimum_is_drawn_with_every_run_and_its_engine_on_where_it_was() {
        let o = OptimalRun {
            label: "optimum".into(),
            time_s: vec![0.0, 1.0, 2.0, 3.0],
            soc_frac: vec![0.6, 0.59, 0.6, 0.61],
            engine_on: vec![false, true, true, false],
            engine_speed_rpm: vec![0.0, 1500.0, 1600.0, 0.0],
            engine_torque_nm: vec![0.0, 60.0, 70.0, 0.0],
        };
        let f = soc(&o, &[]);
        let line = f.series.iter().find(|s| s.label == "optimum").unwrap();
        assert_eq!(line.points, vec![(0.0, 60.0), (1.0, 59.0), (2.0, 60.0), (3.0, 61.0)]);
        assert!(f.y_range.0 < 59.0 && f.y_range.1 > 61.0, "{:?}", f.y_range);
        let e = engine_on(&o, &[]);
        // on from the step at 1 s to the end of the step at 2 s, in the top lane
        assert_eq!(e.series[0].points, vec![(1.0, 1.0), (3.0, 1.0)]);
        assert_eq!(e.y_lanes, vec![(1.0, "optimum".to_string())]);
    }
}
