//! Comparing a replayed unit's frames with the recorded ones, field by
//! field: bit for bit, or within a relative tolerance.

use bus::{BusFrames, FieldType, Frame, UnitId};

use super::report::{FirstDiff, SignalDiff};

/// Counts per field of one frame type.
#[derive(Debug, Default)]
pub(super) struct Tally {
    ticks: Vec<u64>,
    first_at: Vec<u64>,
    max_rel: Vec<f64>,
    pub(super) differing_ticks: u64,
    pub(super) first_tick: Option<u64>,
    pub(super) first: Vec<FirstDiff>,
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1.0)
}

fn compare_frame<F: Frame>(live: &F, rec: &F, k: u64, tol: f64, t: &mut Tally) {
    if t.ticks.is_empty() {
        t.ticks = vec![0; F::FIELDS.len()];
        t.first_at = vec![0; F::FIELDS.len()];
        t.max_rel = vec![0.0; F::FIELDS.len()];
    }
    let mut any = false;
    let (mut recorded, mut replayed) = ([0.0; bus::MAX_FIELDS], [0.0; bus::MAX_FIELDS]);
    rec.write_values(&mut recorded);
    live.write_values(&mut replayed);
    for (i, field) in F::FIELDS.iter().enumerate() {
        let (a, b) = (recorded[i], replayed[i]);
        let same = match field.ty {
            FieldType::F64 if tol > 0.0 => a.to_bits() == b.to_bits() || rel(a, b) <= tol,
            _ => a.to_bits() == b.to_bits(),
        };
        if same {
            continue;
        }
        any = true;
        if t.ticks[i] == 0 {
            t.first_at[i] = k;
        }
        t.ticks[i] += 1;
        let r = rel(a, b);
        t.max_rel[i] = if r.is_nan() { f64::INFINITY } else { t.max_rel[i].max(r) };
        if t.first_tick.is_none_or(|f| f == k) {
            t.first_tick = Some(k);
            t.first.push(FirstDiff { signal: format!("{}.{}", F::NAME, field.name), recorded: a, replayed: b });
        }
    }
    if any {
        t.differing_ticks += 1;
    }
}

fn signals<F: Frame>(t: &Tally) -> Vec<SignalDiff> {
    F::FIELDS
        .iter()
        .enumerate()
        .filter(|(i, _)| t.ticks.get(*i).is_some_and(|&n| n > 0))
        .map(|(i, f)| SignalDiff {
            signal: format!("{}.{}", F::NAME, f.name),
            ticks: t.ticks[i],
            first_tick: t.first_at[i],
            max_rel: t.max_rel[i],
        })
        .collect()
}

pub(super) fn compare_unit(unit: UnitId, live: &BusFrames, rec: &BusFrames, k: u64, tol: f64, t: &mut Tally) {
    match unit {
        UnitId::Driver => compare_frame(&live.driver, &rec.driver, k, tol, t),
        UnitId::HvcEcu => compare_frame(&live.hvc, &rec.hvc, k, tol, t),
        UnitId::EngineEcu => compare_frame(&live.engine, &rec.engine, k, tol, t),
        UnitId::Mg1Ecu => compare_frame(&live.mg1, &rec.mg1, k, tol, t),
        UnitId::Mg2Ecu => compare_frame(&live.mg2, &rec.mg2, k, tol, t),
        UnitId::Plant => {}
    }
}

pub(super) fn unit_signals(unit: UnitId, t: &Tally) -> Vec<SignalDiff> {
    match unit {
        UnitId::Driver => signals::<bus::DriverCmd>(t),
        UnitId::HvcEcu => signals::<bus::HvcCmd>(t),
        UnitId::EngineEcu => signals::<bus::EngineCmd>(t),
        UnitId::Mg1Ecu => signals::<bus::Mg1Cmd>(t),
        UnitId::Mg2Ecu => signals::<bus::Mg2Cmd>(t),
        UnitId::Plant => Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_compares_bit_for_bit_or_within_tolerance() {
        let a = bus::DriverCmd { tick: 7, ..Default::default() };
        let mut b = a;
        let mut t = Tally::default();
        compare_frame(&b, &a, 7, 0.0, &mut t);
        assert_eq!(t.differing_ticks, 0);
        let i = bus::DriverCmd::FIELDS.iter().position(|f| f.ty == FieldType::F64).unwrap();
        let name = bus::DriverCmd::FIELDS[i].name;
        // one f64 field a hair off
        let mut values = vec![0.0; bus::DriverCmd::FIELDS.len()];
        a.write_values(&mut values);
        values[i] = 1e-12;
        b = bus::DriverCmd::from_values(&values).unwrap();
        compare_frame(&b, &a, 8, 0.0, &mut t);
        assert_eq!(t.differing_ticks, 1);
        assert_eq!(t.first_tick, Some(8));
        assert_eq!(t.first[0].signal, format!("driver.{name}"));
        let s = signals::<bus::DriverCmd>(&t);
        assert_eq!(s.len(), 1);
        assert_eq!((s[0].ticks, s[0].first_tick), (1, 8));
        // within a tolerance of 1e-9, it is the same
        let mut t = Tally::default();
        compare_frame(&b, &a, 8, 1e-9, &mut t);
        assert_eq!(t.differing_ticks, 0);
    }
}
