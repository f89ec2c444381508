//! Drive cycles: the UDDS and the HWFET built in, any other from a CSV file.
//!
//! A cycle CSV has a header line with `time_s` and exactly one speed column,
//! `speed_mph`, `speed_kmh` or `speed_mps`, then one row per point. Times must
//! be non-negative, strictly increasing and below [`MAX_CYCLE_S`]; speeds
//! non-negative and at most [`MAX_SPEED_MPS`]; the acceleration between two
//! points at most [`MAX_ACCEL_MPS2`] either way. Between points the speed is
//! interpolated linearly (to the 1 ms tick).

use std::path::Path;

use input::InputError;

use vehicle::MPH_TO_MPS;

/// The EPA Urban Dynamometer Driving Schedule (40 CFR Part 86, Appendix I),
/// 1 Hz, mph. US government work, public domain.
const UDDS_CSV: &str = include_str!("../cycles/udds.csv");
/// The EPA Highway Fuel Economy Test (40 CFR Part 600, Appendix I), 1 Hz,
/// mph. US government work, public domain.
const HWFET_CSV: &str = include_str!("../cycles/hwfet.csv");

/// The built-in cycles by name, with their CSV text.
pub const BUILT_IN: [(&str, &str); 2] = [("udds", UDDS_CSV), ("hwfet", HWFET_CSV)];

/// The built-in cycle of this name (any case), if there is one.
pub fn built_in_name(s: &str) -> Option<&'static str> {
    BUILT_IN.iter().map(|(n, _)| *n).find(|n| n.eq_ignore_ascii_case(s))
}

/// EPA driver tolerance: 2 mph either side of the trace within 1 s.
pub const TOLERANCE_MPS: f64 = 2.0 * MPH_TO_MPS;
pub const TOLERANCE_WINDOW_S: f64 = 1.0;

/// The highest speed a cycle may hold: 200 km/h. The fastest road cycles
/// stay well below it (US06 129 km/h, WLTC class 3 131 km/h, Artemis
/// motorway 150 km/h); above it is a unit mistake or a corrupt file.
pub const MAX_SPEED_MPS: f64 = 200.0 / 3.6;
/// The largest acceleration (or deceleration) between two points: 1.5 g,
/// beyond what any road car's tyres give (the US06 asks 3.8 m/s^2).
pub const MAX_ACCEL_MPS2: f64 = 1.5 * 9.81;
/// The longest cycle: about 11.6 days of driving, far beyond any test.
pub const MAX_CYCLE_S: f64 = 1e6;

/// A speed trace.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycle {
    pub name: String,
    pub times_s: Vec<f64>,
    pub speeds_mps: Vec<f64>,
}

/// A position in a cycle for lookups that walk forward in time: the next
/// lookup is almost always in the same segment or the one after, so it costs
/// a comparison instead of a binary search. Any time order still works.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cursor {
    segment: usize,
}

/// A point's physical bounds: its time, its speed (`v` in the file's unit
/// `col`, `scale` to m/s) and the acceleration from the point before.
fn check_bounds(t: f64, v: f64, col: &str, scale: f64, before: Option<(&f64, &f64)>) -> Result<(), String> {
    if t > MAX_CYCLE_S {
        return Err(format!("time_s = {t} is beyond {MAX_CYCLE_S} s (11.6 days): not a drive cycle"));
    }
    let v_mps = v * scale;
    if v_mps > MAX_SPEED_MPS {
        return Err(format!(
            "{col} = {v} ({} km/h) is above 200 km/h, more than any road cycle holds (US06 and WLTC stay \
             below 132 km/h); is the column's unit right?",
            if v_mps < 1e6 { format!("{:.1}", v_mps * 3.6) } else { format!("{:.2e}", v_mps * 3.6) }
        ));
    }
    if let Some((&t0, &v0)) = before {
        let a = (v_mps - v0) / (t - t0);
        if a.abs() > MAX_ACCEL_MPS2 {
            return Err(format!(
                "{col} = {v} at time_s = {t} means {a:.1} m/s^2 from the row before ({:.2} m/s at {t0} s): \
                 beyond what a car can do (at most {MAX_ACCEL_MPS2:.1} m/s^2, 1.5 g, either way)",
                v0
            ));
        }
    }
    Ok(())
}

/// The columns of a cycle's header: time's, and the speed's with its scale
/// to m/s; the error says what is wrong with them.
fn header_columns(cols: &[&str]) -> Result<(usize, usize, f64), String> {
    let mut time_col = None;
    let mut speed_col = None;
    for (i, c) in cols.iter().enumerate() {
        let scale = match *c {
            "time_s" => {
                if time_col.replace(i).is_some() {
                    return Err("column `time_s` appears twice".into());
                }
                continue;
            }
            "speed_mph" => MPH_TO_MPS,
            "speed_kmh" => 1.0 / 3.6,
            "speed_mps" => 1.0,
            other => {
                return Err(format!(
                    "unknown column `{other}`; a cycle has `time_s` and one of `speed_mph`, `speed_kmh`, `speed_mps`"
                ));
            }
        };
        if speed_col.replace((i, scale)).is_some() {
            return Err("more than one speed column; give exactly one of `speed_mph`, `speed_kmh`, `speed_mps`".into());
        }
    }
    let Some(time_col) = time_col else {
        return Err("no `time_s` column in the header".into());
    };
    let Some((speed_col, scale)) = speed_col else {
        return Err("no speed column in the header; give one of `speed_mph`, `speed_kmh`, `speed_mps`".into());
    };
    Ok((time_col, speed_col, scale))
}

impl Cycle {
    /// The built-in UDDS (its text is part of the build; a test parses it).
    pub fn udds() -> Result<Cycle, InputError> {
        Cycle::parse(UDDS_CSV, Path::new("<built-in udds.csv>"), "udds")
    }

    /// The built-in HWFET.
    pub fn hwfet() -> Result<Cycle, InputError> {
        Cycle::parse(HWFET_CSV, Path::new("<built-in hwfet.csv>"), "hwfet")
    }

    /// A built-in cycle (`udds`, `hwfet`) or a path to a CSV file.
    pub fn by_name_or_path(s: &str) -> Result<Cycle, InputError> {
        match built_in_name(s) {
            Some("udds") => Cycle::udds(),
            Some(_) => Cycle::hwfet(),
            None => Cycle::load(Path::new(s)),
        }
    }

    pub fn load(path: &Path) -> Result<Cycle, InputError> {
        let err = |m: String| InputError::new(path, m);
        let text = std::fs::read_to_string(path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => {
                err("no such file (give `udds` or `hwfet` for a built-in cycle, or the path of a CSV with `time_s` and `speed_mph`, `speed_kmh` or `speed_mps`)".into())
            }
            _ => err(format!("cannot read it: {e}")),
        })?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "cycle".into());
        Cycle::parse(&text, path, &name)
    }

    /// Parses cycle CSV text; `path` is used in messages.
    pub fn parse(text: &str, path: &Path, name: &str) -> Result<Cycle, InputError> {
        let fail = |line: Option<usize>, m: String| match line {
            Some(l) => InputError::new(path, m).at_line(l),
            None => InputError::new(path, m),
        };
        let mut lines =
            text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let Some((hline, header)) = lines.next() else {
            return Err(fail(
                None,
                "the file is empty; expected a header `time_s,speed_mph` (or speed_kmh, speed_mps) and rows".into(),
            ));
        };
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let (time_col, speed_col, scale) = header_columns(&cols).map_err(|m| fail(Some(hline + 1), m))?;
        let mut times_s = Vec::new();
        let mut speeds_mps = Vec::new();
        let mut first_row = 0;
        for (i, line) in lines {
            let n = i + 1;
            if times_s.is_empty() {
                first_row = n;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != cols.len() {
                return Err(fail(Some(n), format!("{} fields, the header has {}", fields.len(), cols.len())));
            }
            let num = |col: usize, what: &str| -> Result<f64, InputError> {
                let s = fields[col];
                let v: f64 = s.parse().map_err(|_| fail(Some(n), format!("{what} `{s}` is not a number")))?;
                if !v.is_finite() {
                    return Err(fail(Some(n), format!("{what} `{s}` is not a finite number")));
                }
                Ok(v)
            };
            let t = num(time_col, "time_s")?;
            let v = num(speed_col, cols[speed_col])?;
            if t < 0.0 {
                return Err(fail(Some(n), format!("time_s = {t} is negative")));
            }
            if let Some(&last) = times_s.last()
                && t <= last
            {
                return Err(fail(Some(n), format!("time_s = {t} does not increase (the row before has {last})")));
            }
            if v < 0.0 {
                return Err(fail(
                    Some(n),
                    format!("{} = {v} is negative (no reversing in a drive cycle)", cols[speed_col]),
                ));
            }
            check_bounds(t, v, cols[speed_col], scale, times_s.last().zip(speeds_mps.last()))
                .map_err(|m| fail(Some(n), m))?;
            times_s.push(t);
            speeds_mps.push(v * scale);
        }
        if times_s.len() < 2 {
            return Err(fail(None, format!("{} data rows; a cycle needs at least 2", times_s.len())));
        }
        // the vehicle starts at rest: a trace above the tolerance band at its
        // first point would count every tick of the catch-up as a violation
        if speeds_mps[0] > TOLERANCE_MPS {
            return Err(fail(
                Some(first_row),
                format!(
                    "the cycle starts at {:.1} mph (time_s = {}); the vehicle starts at rest, so a cycle starts \
                     within 2 mph of 0: begin it with a row at speed 0 and the ramp up to this one",
                    speeds_mps[0] / MPH_TO_MPS,
                    times_s[0]
                ),
            ));
        }
        Ok(Cycle { name: name.to_string(), times_s, speeds_mps })
    }

    /// Length of the cycle.
    pub fn duration_s(&self) -> f64 {
        self.times_s.last().copied().unwrap_or(0.0)
    }

    /// Index `i` with `times[i] <= t < times[i+1]`, clamped to a valid
    /// segment, starting the search at the cursor.
    #[inline]
    fn segment(&self, cur: &mut Cursor, t: f64) -> usize {
        let n = self.times_s.len();
        let ts = &self.times_s;
        let h = cur.segment;
        for i in [h, h + 1] {
            if i + 1 < n && ts[i] <= t && t < ts[i + 1] {
                cur.segment = i;
                return i;
            }
        }
        let upper = ts.partition_point(|&x| x <= t);
        let i = upper.clamp(1, n - 1) - 1;
        cur.segment = i;
        i
    }

    /// Reference speed at `t` (linear between points, held beyond the ends).
    #[inline]
    pub fn speed_mps(&self, t: f64) -> f64 {
        self.speed_at(&mut Cursor::default(), t)
    }

    /// [`Cycle::speed_mps`] with a cursor.
    #[inline]
    pub fn speed_at(&self, cur: &mut Cursor, t: f64) -> f64 {
        let n = self.times_s.len();
        if t <= self.times_s[0] {
            return self.speeds_mps[0];
        }
        if t >= self.times_s[n - 1] {
            return self.speeds_mps[n - 1];
        }
        let i = self.segment(cur, t);
        let (t0, t1) = (self.times_s[i], self.times_s[i + 1]);
        let (v0, v1) = (self.speeds_mps[i], self.speeds_mps[i + 1]);
        v0 + (v1 - v0) * (t - t0) / (t1 - t0)
    }

    /// Slope of the trace at `t` (the segment's acceleration; 0 beyond the ends).
    #[inline]
    pub fn accel_mps2(&self, t: f64) -> f64 {
        self.accel_at(&mut Cursor::default(), t)
    }

    /// [`Cycle::accel_mps2`] with a cursor.
    #[inline]
    pub fn accel_at(&self, cur: &mut Cursor, t: f64) -> f64 {
        let n = self.times_s.len();
        if t < self.times_s[0] || t >= self.times_s[n - 1] {
            return 0.0;
        }
        let i = self.segment(cur, t);
        (self.speeds_mps[i + 1] - self.speeds_mps[i]) / (self.times_s[i + 1] - self.times_s[i])
    }

    /// The EPA tolerance band at `t`: from 2 mph below the lowest to 2 mph
    /// above the highest point of the trace within 1 s of `t`.
    pub fn tolerance_band_mps(&self, t: f64) -> (f64, f64) {
        self.tolerance_band_at(&mut [Cursor::default(); 2], t)
    }

    /// [`Cycle::tolerance_band_mps`] with cursors for the window's two ends.
    pub fn tolerance_band_at(&self, cur: &mut [Cursor; 2], t: f64) -> (f64, f64) {
        let (a, b) = (t - TOLERANCE_WINDOW_S, t + TOLERANCE_WINDOW_S);
        let (va, vb) = (self.speed_at(&mut cur[0], a), self.speed_at(&mut cur[1], b));
        let mut lo = va.min(vb);
        let mut hi = va.max(vb);
        let start = if a < self.times_s[0] { 0 } else { self.segment(&mut cur[0], a) + 1 };
        for i in start..self.times_s.len() {
            if self.times_s[i] >= b {
                break;
            }
            lo = lo.min(self.speeds_mps[i]);
            hi = hi.max(self.speeds_mps[i]);
        }
        (lo - TOLERANCE_MPS, hi + TOLERANCE_MPS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Cycle, InputError> {
        Cycle::parse(text, Path::new("c.csv"), "c")
    }

    #[test]
    fn built_in_udds() {
        let c = Cycle::udds().unwrap();
        assert_eq!(c.name, "udds");
        assert_eq!(c.times_s.len(), 1370);
        assert_eq!(c.duration_s(), 1369.0);
        let max = c.speeds_mps.iter().cloned().fold(0.0, f64::max) / MPH_TO_MPS;
        assert!((max - 56.7).abs() < 0.05, "UDDS top speed {max} mph");
        // distance 7.45 miles
        let d: f64 =
            c.times_s.windows(2).zip(c.speeds_mps.windows(2)).map(|(t, v)| (t[1] - t[0]) * (v[0] + v[1]) / 2.0).sum();
        assert!((d / 1609.344 - 7.45).abs() < 0.02, "{} miles", d / 1609.344);
    }

    #[test]
    fn interpolates_to_the_millisecond() {
        let c = parse("time_s,speed_mps\n0,0\n1,2\n3,2\n").unwrap();
        assert_eq!(c.speed_mps(0.5), 1.0);
        assert_eq!(c.speed_mps(0.001), 0.002);
        assert_eq!(c.accel_mps2(0.5), 2.0);
        assert_eq!(c.accel_mps2(2.0), 0.0);
        assert_eq!(c.speed_mps(10.0), 2.0);
        assert_eq!(c.accel_mps2(10.0), 0.0);
    }

    #[test]
    fn cursor_lookups_equal_plain_ones_in_any_order() {
        let c = Cycle::udds().unwrap();
        let mut cur = Cursor::default();
        let mut band = [Cursor::default(); 2];
        for k in (0..1_400_000u64).step_by(997).chain([5, 1_000_000, 3, 1_368_999]) {
            let t = k as f64 * 1e-3;
            assert_eq!(c.speed_at(&mut cur, t), c.speed_mps(t));
            assert_eq!(c.accel_at(&mut cur, t), c.accel_mps2(t));
            assert_eq!(c.tolerance_band_at(&mut band, t), c.tolerance_band_mps(t));
        }
    }

    #[test]
    fn units_convert() {
        let k = parse("time_s,speed_kmh\n0,0\n1,36\n").unwrap();
        assert!((k.speeds_mps[1] - 10.0).abs() < 1e-12);
        let m = parse("speed_mph,time_s\n0,0\n10,1\n").unwrap();
        assert!((m.speeds_mps[1] - 4.4704).abs() < 1e-12);
    }

    #[test]
    fn tolerance_band() {
        let c = parse("time_s,speed_mph\n0,0\n1,10\n2,10\n3,0\n").unwrap();
        let (lo, hi) = c.tolerance_band_mps(1.5);
        assert!((hi - 12.0 * MPH_TO_MPS).abs() < 1e-9);
        // within 1 s of 1.5: 0.5 (5 mph) .. 2.5 (5 mph), points at 1 and 2 (10 mph)
        assert!((lo - 3.0 * MPH_TO_MPS).abs() < 1e-9, "{}", lo / MPH_TO_MPS);
    }

    #[test]
    fn bad_files_say_where_and_what() {
        let cases = [
            ("", None, "empty"),
            ("time_s,speed_mph\n", None, "0 data rows"),
            ("time_s\n0\n1\n", Some(1), "no speed column"),
            ("speed_mph\n0\n1\n", Some(1), "no `time_s`"),
            ("time_s,speed_mph,grade\n0,0,0\n", Some(1), "unknown column `grade`"),
            ("time_s,speed_mph,speed_kmh\n0,0,0\n", Some(1), "more than one speed column"),
            ("time_s,speed_mph\n0,0\n1,NaN\n", Some(3), "not a finite number"),
            ("time_s,speed_mph\n0,0\n1,abc\n", Some(3), "not a number"),
            ("time_s,speed_mph\n-1,0\n1,1\n", Some(2), "negative"),
            ("time_s,speed_mph\n0,0\n2,1\n2,3\n", Some(4), "does not increase"),
            ("time_s,speed_mph\n0,0\n3,1\n2,3\n", Some(4), "does not increase"),
            ("time_s,speed_mph\n0,0\n1,-3\n", Some(3), "negative"),
            ("time_s,speed_mph\n0,0\n100,1e30\n", Some(3), "above 200 km/h"),
            ("time_s,speed_kmh\n0,0\n100,201\n", Some(3), "above 200 km/h"),
            ("time_s,speed_mps\n0,0\n1,15\n", Some(3), "beyond what a car can do"),
            ("time_s,speed_mph\n0,60\n1,20\n", Some(3), "-17.9 m/s^2"),
            ("time_s,speed_mph\n0,0\n2e6,1\n", Some(3), "not a drive cycle"),
            ("time_s,speed_mph\n0,0\n1\n", Some(3), "1 fields"),
        ];
        for (text, line, want) in cases {
            let e = parse(text).expect_err(text);
            assert_eq!(e.line(), line, "{text:?}: {e}");
            assert!(e.message.contains(want), "{text:?}: {e}");
            assert!(e.to_string().starts_with("c.csv"), "{e}");
            assert!(!e.to_string().contains('\n'));
        }
    }

    #[test]
    fn missing_file() {
        let e = Cycle::by_name_or_path("no/such/cycle.csv").unwrap_err();
        assert!(e.to_string().starts_with("no/such/cycle.csv: no such file"), "{e}");
    }
}
