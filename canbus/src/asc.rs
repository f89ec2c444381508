//! Vector ASC, the text bus log CANalyzer and CANoe write (and python-can,
//! SavvyCAN and asammdf read): a header (date, `base hex  timestamps
//! absolute`), a trigger block, a line a frame. Classic frames as
//! `0.001000 1  100             Rx   d 8 00 11 ...`; CAN FD frames as
//! `0.001000 CANFD   1 Rx      100   Sensors_1 1 0 f 64 00 11 ...`.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use crate::layout::dlc_of;
use crate::mdf_log::CanFrame;

/// `Thu Dec 24 01:23:45.678 am 2026`, as Vector's tools date a log (UTC).
pub fn vector_date(t: SystemTime) -> String {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    let secs = d.as_secs();
    let days = (secs / 86_400) as i64;
    let (y, m, day) = civil_from_days(days);
    let weekday = ["Thu", "Fri", "Sat", "Sun", "Mon", "Tue", "Wed"][days.rem_euclid(7) as usize];
    let month = ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"][m as usize - 1];
    let (h, min, s) = ((secs / 3600) % 24, (secs / 60) % 60, secs % 60);
    let (h12, ampm) = match h {
        0 => (12, "am"),
        1..=11 => (h, "am"),
        12 => (12, "pm"),
        _ => (h - 12, "pm"),
    };
    format!("{weekday} {month} {day:02} {h12:02}:{min:02}:{s:02}.{:03} {ampm} {y}", d.subsec_millis())
}

/// Days since 1970-01-01 to (year, month, day) (Howard Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (yoe + era * 400 + i64::from(m <= 2), m, d)
}

/// Writes an ASC log.
#[derive(Debug)]
pub struct AscLog {
    file: BufWriter<File>,
    line: String,
    frames: u64,
}

impl AscLog {
    /// Creates the file and writes the header; `started` dates it, `comment` goes in a comment line.
    pub fn create(path: &Path, started: SystemTime, comment: &str) -> io::Result<AscLog> {
        let mut file = BufWriter::with_capacity(1 << 20, File::create(path)?);
        let date = vector_date(started);
        writeln!(file, "date {date}")?;
        writeln!(file, "base hex  timestamps absolute")?;
        writeln!(file, "internal events logged")?;
        for l in comment.lines() {
            writeln!(file, "// {l}")?;
        }
        writeln!(file, "Begin Triggerblock {date}")?;
        writeln!(file, "   0.000000 Start of measurement")?;
        Ok(AscLog { file, line: String::with_capacity(256), frames: 0 })
    }

    /// One frame's line; `name` is its message's (shown for CAN FD frames, as Vector's tools do).
    pub fn append(&mut self, f: &CanFrame<'_>, name: &str) -> io::Result<()> {
        let l = &mut self.line;
        l.clear();
        if f.fd {
            let _ = write!(
                l,
                "{:>11.6} CANFD {:>3} Rx {:>8x} {:>32} 1 0 {:x} {:>2}",
                f.time_s,
                1,
                f.id,
                name,
                dlc_of(f.data.len()),
                f.data.len()
            );
        } else {
            let id = format!("{:X}", f.id);
            let _ = write!(l, "{:>11.6} 1  {id:<15} Rx   d {:x}", f.time_s, f.data.len());
        }
        for b in f.data {
            let _ = write!(l, " {b:02X}");
        }
        l.push('\n');
        self.file.write_all(l.as_bytes())?;
        self.frames += 1;
        Ok(())
    }

    /// Ends the trigger block; returns the frames written.
    pub fn finish(mut self) -> io::Result<u64> {
        writeln!(self.file, "End TriggerBlock")?;
        self.file.flush()?;
        self.file.get_ref().sync_all()?;
        Ok(self.frames)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn dates_as_vector_writes_them() {
        // 2026-12-24 01:23:45.678 UTC, a Thursday
        let t = UNIX_EPOCH + Duration::from_millis(1_798_075_425_678);
        assert_eq!(vector_date(t), "Thu Dec 24 01:23:45.678 am 2026");
        assert_eq!(vector_date(UNIX_EPOCH + Duration::from_secs(13 * 3600)), "Thu Jan 01 01:00:00.000 pm 1970");
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
    }
}
