//! The clutch's jerk: the vehicle's jerk around the clutch event with the
//! largest one (the summary's `jerk.clutch_max_time_s`), with the clutch's
//! command and its lock marked, against the bound the tests hold.

use super::{Figure, Kind, LIMIT, PALETTE, REFERENCE, RunData, named};

/// Half the window shown around the event (s).
const HALF_WINDOW_S: f64 = 0.6;
/// The bound on the clutch's own jerk (m/s³, tick to tick) the Prius's
/// UDDS test holds.
pub const CLUTCH_JERK_BOUND_MPS3: f64 = 50.0;

/// The figure, when a run's summary has a clutch event's jerk (runs of
/// earlier builds, and summaries recomputed from a record, have none).
pub fn clutch_jerk(runs: &[&RunData]) -> Option<Figure> {
    let centre = runs.iter().find_map(|r| r.summary.jerk.as_ref().filter(|j| j.clutch_max_mps3 > 0.0))?;
    let (t0, t1) = (centre.clutch_max_time_s - HALF_WINDOW_S, centre.clutch_max_time_s + HALF_WINDOW_S);
    let mut f = Figure::new("13_clutch_jerk", "The clutch's jerk at the vehicle", runs, "time (s)", "jerk (m/s³)");
    let mut top: f64 = CLUTCH_JERK_BOUND_MPS3;
    for (i, r) in runs.iter().enumerate() {
        let (t, a) = (&r.time_s, r.get("sensors.vehicle_accel_mps2"));
        let jerk: Vec<(f64, f64)> = (1..t.len().min(a.len()))
            .filter(|&k| t[k] >= t0 && t[k] <= t1 && t[k] > t[k - 1])
            .map(|k| (t[k], (a[k] - a[k - 1]) / (t[k] - t[k - 1])))
            .collect();
        top = jerk.iter().fold(top, |m, p| m.max(p.1.abs()));
        f.line(named("jerk", r, runs.len()), PALETTE[i][0], Kind::Line, jerk);
        for (signal, what, colour) in [
            ("hvc.clutch_engage_flag", "clutch told", PALETTE[i][1]),
            ("sensors.clutch_engaged_flag", "clutch locked", PALETTE[i][2]),
        ] {
            let v = r.get(signal);
            let changes: Vec<f64> = (1..t.len().min(v.len()))
                .filter(|&k| t[k] >= t0 && t[k] <= t1 && v[k] != v[k - 1])
                .map(|k| t[k])
                .collect();
            for (n, tc) in changes.into_iter().enumerate() {
                let label = if n == 0 { named(what, r, runs.len()) } else { String::new() };
                f.line(label, colour, Kind::Dashed, vec![(tc, -0.9 * top), (tc, 0.9 * top)]);
            }
        }
    }
    for y in [CLUTCH_JERK_BOUND_MPS3, -CLUTCH_JERK_BOUND_MPS3] {
        let label = if y > 0.0 { format!("bound ±{CLUTCH_JERK_BOUND_MPS3:.0} m/s³") } else { String::new() };
        f.line(label, LIMIT, Kind::Dashed, vec![(t0, y), (t1, y)]);
    }
    f.line(String::new(), REFERENCE, Kind::Line, vec![(t0, 0.0), (t1, 0.0)]);
    let mut f = f.fit();
    f.x_range = (t0, t1);
    Some(f.caption(
        "The vehicle's jerk (the change of its acceleration from one record row to the next, over their time) \
         around the clutch event with the largest jerk over the run, with the HVC's clutch command and the plant's \
         lock marked (dashed). At the record's 1 ms raster (`--raster-ms 1`) it is the summary's tick-to-tick jerk; \
         at a coarser raster, the mean over a row. The bound (grey) is the 50 m/s³ the Prius's UDDS test holds on \
         the clutch's own events",
    ))
}
