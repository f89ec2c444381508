//! A minimal, spec-complete ASAM MDF 4.1 writer for one channel group of
//! fixed-size records (and, written when the file is finished, a second
//! data group of events), and a reader for the files it writes.
//!
//! Layout: ID, HD (+ MD comment), FH (+ MD comment with the tool), DG, CG,
//! then a TX name (and a TX unit) and a CN per channel, the first channel
//! being the time master (channel type 2, sync type 1), then one DT block of
//! records; at finish, optionally a second DG (its CG named, its channels,
//! its DT) after the first DT. Values are stored in their native types (IEEE 754 double, 64- and
//! 32-bit unsigned integers, little-endian); no conversions.
//!
//! Crash safety: the file is created as an unfinished MDF (`UnFinMF `, with
//! the flags saying the cycle count and the DT length still need updating),
//! records are appended and flushed to the OS at least every
//! [`FLUSH_INTERVAL`], and [`MdfWriter::finish`] patches the DT length, the
//! cycle count and the identification. A reader that honours the unfinished
//! flags (asammdf does) reads a killed run's file up to its last written
//! record; so does [`MdfReader`].

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use bus::FieldType;

/// Records are written to the OS at least this often.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(200);

const ID_FINISHED: &[u8; 8] = b"MDF     ";
const ID_UNFINISHED: &[u8; 8] = b"UnFinMF ";
/// Unfinalised flags: bit 0, the CG cycle counters need updating; bit 2, the
/// length of the last DT block needs updating.
const UNFIN_FLAGS: u16 = 0x0001 | 0x0004;

/// One channel of the record.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub name: String,
    pub unit: String,
    pub kind: FieldType,
    /// Byte offset in the record.
    pub byte_offset: u32,
    /// The time master channel (exactly one, first).
    pub master: bool,
}

impl Channel {
    fn data_type(&self) -> u8 {
        match self.kind {
            FieldType::F64 => 4,                  // IEEE 754 floating point, little-endian
            FieldType::U64 | FieldType::U32 => 0, // unsigned integer, little-endian
        }
    }

    fn bits(&self) -> u32 {
        8 * self.kind.size() as u32
    }
}

/// What the file says about itself.
#[derive(Debug, Clone, Default)]
pub struct FileInfo {
    /// Free text for the HD comment (vehicle, cycle, network...).
    pub comment: String,
    pub tool_version: String,
    /// Name/value pairs for the HD comment's `<common_properties>`.
    pub properties: Vec<(String, String)>,
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn xml_unescape(s: &str) -> String {
    s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&apos;", "'").replace("&amp;", "&")
}

fn header(out: &mut Vec<u8>, id: &[u8; 4], length: u64, links: u64) {
    out.extend_from_slice(id);
    out.extend_from_slice(&[0u8; 4]);
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(&links.to_le_bytes());
}

fn text_block_len(text: &str) -> u64 {
    24 + ((text.len() as u64 + 1 + 7) & !7)
}

fn text_block(out: &mut Vec<u8>, id: &[u8; 4], text: &str) {
    let len = text_block_len(text);
    header(out, id, len, 0);
    out.extend_from_slice(text.as_bytes());
    let pad = len as usize - 24 - text.len();
    out.extend(std::iter::repeat_n(0u8, pad));
}

fn u64s(out: &mut Vec<u8>, v: &[u64]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// A second data group, written when the file is finished: a named
/// channel group (time master first) and its records.
#[derive(Debug, Clone)]
pub struct EventGroup {
    pub name: String,
    pub channels: Vec<Channel>,
    pub records: Vec<Vec<u8>>,
}

/// Writes one channel group of fixed-size records.
#[derive(Debug)]
pub struct MdfWriter {
    file: BufWriter<File>,
    record_size: usize,
    records: u64,
    dg_offset: u64,
    dt_offset: u64,
    cycle_count_offset: u64,
    last_flush: Instant,
}

fn check_master(channels: &[Channel]) -> io::Result<()> {
    if channels.first().is_none_or(|c| !c.master) || channels.iter().skip(1).any(|c| c.master) {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "the first channel, and only it, must be the time master",
        ));
    }
    Ok(())
}

/// The bytes of one record (row) of these channels.
pub fn record_size_of(channels: &[Channel]) -> usize {
    channels.iter().map(|c| c.byte_offset as usize + c.kind.size()).max().unwrap_or(0)
}

/// Appends a DG, its CG (named `acq_name` if given) and every channel's
/// TX name, TX unit and CN to `b`, which starts at file offset `base`;
/// the DG's data link points right after them (where the DT goes). Returns
/// the file offsets of the DG and of the CG's cycle count.
fn data_group(b: &mut Vec<u8>, base: u64, channels: &[Channel], acq_name: Option<&str>, cycles: u64) -> (u64, u64) {
    let dg = base + b.len() as u64;
    let cg = dg + 64;
    let mut pos = cg + 104;
    let acq = acq_name.map(|n| {
        let at = pos;
        pos += text_block_len(n);
        at
    });
    let mut places = Vec::with_capacity(channels.len());
    for c in channels {
        let name = pos;
        pos += text_block_len(&c.name);
        let unit = pos;
        pos += text_block_len(&c.unit);
        let cn = pos;
        pos += 160;
        places.push((name, unit, cn));
    }
    let dt = pos;
    // DG: dg_next, cg_first, data, md_comment; rec_id_size 0
    header(b, b"##DG", 64, 4);
    u64s(b, &[0, cg, dt, 0]);
    b.extend_from_slice(&[0u8; 8]);
    // CG: cg_next, cn_first, tx_acq_name, si_acq_source, sr_first, md_comment
    header(b, b"##CG", 104, 6);
    u64s(b, &[0, places.first().map(|p| p.2).unwrap_or(0), acq.unwrap_or(0), 0, 0, 0]);
    b.extend_from_slice(&0u64.to_le_bytes()); // record id
    let cycle_count_offset = base + b.len() as u64;
    b.extend_from_slice(&cycles.to_le_bytes()); // cycle count (patched at finish for the main group)
    b.extend_from_slice(&0u16.to_le_bytes()); // flags
    b.extend_from_slice(&0u16.to_le_bytes()); // path separator
    b.extend_from_slice(&[0u8; 4]);
    b.extend_from_slice(&(record_size_of(channels) as u32).to_le_bytes()); // data bytes
    b.extend_from_slice(&0u32.to_le_bytes()); // invalidation bytes
    if let Some(n) = acq_name {
        text_block(b, b"##TX", n);
    }
    for (i, c) in channels.iter().enumerate() {
        let (name, unit, cn) = places[i];
        debug_assert_eq!(base + b.len() as u64, name);
        text_block(b, b"##TX", &c.name);
        text_block(b, b"##TX", &c.unit);
        debug_assert_eq!(base + b.len() as u64, cn);
        let next = places.get(i + 1).map(|p| p.2).unwrap_or(0);
        channel_block(b, c, next, name, unit);
    }
    debug_assert_eq!(base + b.len() as u64, dt);
    (dg, cycle_count_offset)
}

/// A CN block: cn_next, composition, tx_name, si_source, cc_conversion,
/// data, md_unit, md_comment, then the channel's layout.
fn channel_block(b: &mut Vec<u8>, c: &Channel, next: u64, name: u64, unit: u64) {
    header(b, b"##CN", 160, 8);
    u64s(b, &[next, 0, name, 0, 0, 0, unit, 0]);
    b.push(if c.master { 2 } else { 0 }); // channel type
    b.push(if c.master { 1 } else { 0 }); // sync type: time
    b.push(c.data_type());
    b.push(0); // bit offset
    b.extend_from_slice(&c.byte_offset.to_le_bytes());
    b.extend_from_slice(&c.bits().to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes()); // flags
    b.extend_from_slice(&0u32.to_le_bytes()); // invalidation bit position
    b.push(0xff); // precision: unrestricted
    b.push(0);
    b.extend_from_slice(&0u16.to_le_bytes()); // attachments
    for _ in 0..6 {
        b.extend_from_slice(&0f64.to_le_bytes()); // ranges and limits (not set)
    }
}

impl MdfWriter {
    /// Creates the file and writes everything but the records.
    pub fn create(path: &Path, channels: &[Channel], info: &FileInfo) -> io::Result<MdfWriter> {
        check_master(channels)?;
        let record_size = record_size_of(channels);
        let now_ns = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0);
        let mut props = String::new();
        if !info.properties.is_empty() {
            props.push_str("<common_properties>");
            for (k, v) in &info.properties {
                props.push_str(&format!("<e name=\"{}\" type=\"string\">{}</e>", xml_escape(k), xml_escape(v)));
            }
            props.push_str("</common_properties>");
        }
        let hd_comment = format!("<HDcomment><TX>{}</TX>{props}</HDcomment>", xml_escape(&info.comment));
        let fh_comment = format!(
            "<FHcomment><TX>created</TX><tool_id>hev-soft-ecu</tool_id><tool_vendor>hev-soft-ecu project</tool_vendor><tool_version>{}</tool_version></FHcomment>",
            xml_escape(&info.tool_version)
        );
        // layout
        let hd = 64u64;
        let fh = hd + 104;
        let fh_md = fh + 56;
        let hd_md = fh_md + text_block_len(&fh_comment);
        let dg = hd_md + text_block_len(&hd_comment);
        let mut b = Vec::with_capacity(dg as usize + 4096);
        // ID
        b.extend_from_slice(ID_UNFINISHED);
        b.extend_from_slice(b"4.10    ");
        b.extend_from_slice(b"hev-ecu ");
        b.extend_from_slice(&[0u8; 4]);
        b.extend_from_slice(&410u16.to_le_bytes());
        b.extend_from_slice(&[0u8; 30]);
        b.extend_from_slice(&UNFIN_FLAGS.to_le_bytes());
        b.extend_from_slice(&0u16.to_le_bytes());
        // HD: dg_first, fh_first, ch_first, at_first, ev_first, md_comment
        header(&mut b, b"##HD", 104, 6);
        u64s(&mut b, &[dg, fh, 0, 0, 0, hd_md]);
        b.extend_from_slice(&now_ns.to_le_bytes());
        b.extend_from_slice(&0i16.to_le_bytes()); // tz offset
        b.extend_from_slice(&0i16.to_le_bytes()); // dst offset
        b.extend_from_slice(&[0u8, 0, 0, 0]); // time flags, time class, flags, reserved
        b.extend_from_slice(&0f64.to_le_bytes()); // start angle
        b.extend_from_slice(&0f64.to_le_bytes()); // start distance
        // FH: fh_next, md_comment
        header(&mut b, b"##FH", 56, 2);
        u64s(&mut b, &[0, fh_md]);
        b.extend_from_slice(&now_ns.to_le_bytes());
        b.extend_from_slice(&0i16.to_le_bytes());
        b.extend_from_slice(&0i16.to_le_bytes());
        b.extend_from_slice(&[0u8; 4]); // time flags, reserved
        text_block(&mut b, b"##MD", &fh_comment);
        text_block(&mut b, b"##MD", &hd_comment);
        debug_assert_eq!(b.len() as u64, dg);
        let (dg, cycle_count_offset) = data_group(&mut b, 0, channels, None, 0);
        let dt = b.len() as u64;
        header(&mut b, b"##DT", 24, 0);
        // read too: a salvage after a full disk reads the last whole record back
        let f = std::fs::OpenOptions::new().read(true).write(true).create(true).truncate(true).open(path)?;
        let mut file = BufWriter::with_capacity(1 << 20, f);
        file.write_all(&b)?;
        file.flush()?;
        Ok(MdfWriter {
            file,
            record_size,
            records: 0,
            dg_offset: dg,
            dt_offset: dt,
            cycle_count_offset,
            last_flush: Instant::now(),
        })
    }

    pub fn record_size(&self) -> usize {
        self.record_size
    }

    pub fn records(&self) -> u64 {
        self.records
    }

    /// Appends one record (exactly [`MdfWriter::record_size`] bytes).
    pub fn append(&mut self, record: &[u8]) -> io::Result<()> {
        if record.len() != self.record_size {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("record of {} bytes, the channel group has {}", record.len(), self.record_size),
            ));
        }
        self.file.write_all(record)?;
        self.records += 1;
        if self.records.is_multiple_of(64) && self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.file.flush()?;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    /// After a failed write (a full disk): the records the file holds
    /// whole, with the DT block's length and the cycle count patched to
    /// them in place (not one byte more on the disk: a part-written record
    /// is cut off), the file still marked unfinished. Returns how many, and
    /// the last one's bytes.
    pub fn salvage(self) -> io::Result<(u64, Option<Vec<u8>>)> {
        use std::os::unix::fs::FileExt;
        // what the buffer still holds is dropped: the disk has no room for it
        let (f, _) = self.file.into_parts();
        let size = self.record_size as u64;
        let start = self.dt_offset + 24;
        let rows = f.metadata()?.len().saturating_sub(start) / size.max(1);
        f.set_len(start + rows * size)?;
        f.write_all_at(&(24 + rows * size).to_le_bytes(), self.dt_offset + 8)?;
        f.write_all_at(&rows.to_le_bytes(), self.cycle_count_offset)?;
        f.sync_all()?;
        let mut last = None;
        if rows > 0 {
            let mut b = vec![0u8; self.record_size];
            f.read_exact_at(&mut b, start + (rows - 1) * size)?;
            last = Some(b);
        }
        Ok((rows, last))
    }

    /// Hands everything appended so far to the OS.
    pub fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }

    /// Patches the DT length, the cycle count and the identification; the
    /// file is then a finished MDF 4.1. Returns the number of records.
    pub fn finish(self) -> io::Result<u64> {
        self.finish_with(None)
    }

    /// [`MdfWriter::finish`], with a second data group after the records.
    pub fn finish_with(mut self, events: Option<&EventGroup>) -> io::Result<u64> {
        self.file.flush()?;
        let mut f = self.file.into_inner().map_err(|e| e.into_error())?;
        let dt_len = 24 + self.records * self.record_size as u64;
        if let Some(g) = events {
            check_master(&g.channels)?;
            let size = record_size_of(&g.channels);
            if let Some(r) = g.records.iter().find(|r| r.len() != size) {
                let msg = format!("an event record of {} bytes, its group has {size}", r.len());
                return Err(io::Error::new(io::ErrorKind::InvalidInput, msg));
            }
            let base = self.dt_offset + dt_len;
            let mut b = Vec::new();
            let (dg, _) = data_group(&mut b, base, &g.channels, Some(&g.name), g.records.len() as u64);
            header(&mut b, b"##DT", 24 + (size * g.records.len()) as u64, 0);
            g.records.iter().for_each(|r| b.extend_from_slice(r));
            f.seek(SeekFrom::Start(base))?;
            f.write_all(&b)?;
            // the first data group's dg_next
            f.seek(SeekFrom::Start(self.dg_offset + 24))?;
            f.write_all(&dg.to_le_bytes())?;
        }
        f.seek(SeekFrom::Start(self.dt_offset + 8))?;
        f.write_all(&dt_len.to_le_bytes())?;
        f.seek(SeekFrom::Start(self.cycle_count_offset))?;
        f.write_all(&self.records.to_le_bytes())?;
        f.seek(SeekFrom::Start(60))?;
        f.write_all(&0u16.to_le_bytes())?;
        f.seek(SeekFrom::Start(0))?;
        f.write_all(ID_FINISHED)?;
        f.sync_all()?;
        Ok(self.records)
    }
}

mod read;

pub use read::{MdfFile, MdfGroup, MdfReader};

#[cfg(test)]
mod tests {
    use super::*;

    fn channels() -> Vec<Channel> {
        vec![
            Channel { name: "time".into(), unit: "s".into(), kind: FieldType::F64, byte_offset: 0, master: true },
            Channel { name: "a.tick".into(), unit: "1".into(), kind: FieldType::U64, byte_offset: 8, master: false },
            Channel { name: "a.x_m".into(), unit: "m".into(), kind: FieldType::F64, byte_offset: 16, master: false },
            Channel { name: "a.f_flag".into(), unit: "1".into(), kind: FieldType::U32, byte_offset: 24, master: false },
        ]
    }

    fn rec(k: u64) -> Vec<u8> {
        let mut r = Vec::new();
        r.extend_from_slice(&(k as f64 * 0.001).to_le_bytes());
        r.extend_from_slice(&k.to_le_bytes());
        r.extend_from_slice(&(k as f64 * 1.5).to_le_bytes());
        r.extend_from_slice(&((k % 2) as u32).to_le_bytes());
        r
    }

    #[test]
    fn writes_and_reads_back() {
        let p = std::env::temp_dir().join(format!("mdf-test-{}.mf4", std::process::id()));
        let mut w = MdfWriter::create(
            &p,
            &channels(),
            &FileInfo {
                comment: "a <test> & more".into(),
                tool_version: "0".into(),
                properties: vec![("run_context".into(), "a = \"<b> & 'c'\"\nd = 1\n".into())],
            },
        )
        .unwrap();
        assert_eq!(w.record_size(), 28);
        for k in 0..1000 {
            w.append(&rec(k)).unwrap();
        }
        assert!(w.append(&[0u8; 3]).is_err());
        assert_eq!(w.finish().unwrap(), 1000);
        let f = MdfReader::read(&p).unwrap();
        assert!(f.finished);
        assert_eq!(f.channels, channels());
        assert_eq!(f.records(), 1000);
        let x = f.channel("a.x_m").unwrap().clone();
        assert_eq!(f.value(&x, 10), 15.0);
        assert_eq!(f.record(999), rec(999).as_slice());
        assert!(f.comment.contains("<TX>a &lt;test&gt; &amp; more</TX>"), "{}", f.comment);
        assert_eq!(f.property("run_context").as_deref(), Some("a = \"<b> & 'c'\"\nd = 1\n"));
        assert_eq!(f.property("nothing"), None);
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn a_second_group_of_events_reads_back() {
        let p = std::env::temp_dir().join(format!("mdf-test-ev-{}.mf4", std::process::id()));
        let mut w = MdfWriter::create(&p, &channels(), &FileInfo::default()).unwrap();
        for k in 0..100 {
            w.append(&rec(k)).unwrap();
        }
        let ev = EventGroup {
            name: "calibration".into(),
            channels: vec![
                Channel { name: "time".into(), unit: "s".into(), kind: FieldType::F64, byte_offset: 0, master: true },
                Channel {
                    name: "c.g_radps".into(),
                    unit: "rad/s".into(),
                    kind: FieldType::F64,
                    byte_offset: 8,
                    master: false,
                },
            ],
            records: vec![[0.5f64.to_le_bytes(), 80f64.to_le_bytes()].concat()],
        };
        let bad = EventGroup { records: vec![vec![0u8; 3]], ..ev.clone() };
        assert!(MdfWriter::create(&p, &channels(), &FileInfo::default()).unwrap().finish_with(Some(&bad)).is_err());
        let mut w2 = MdfWriter::create(&p, &channels(), &FileInfo::default()).unwrap();
        for k in 0..100 {
            w2.append(&rec(k)).unwrap();
        }
        drop(w);
        assert_eq!(w2.finish_with(Some(&ev)).unwrap(), 100);
        let f = MdfReader::read(&p).unwrap();
        assert_eq!(f.records(), 100);
        assert_eq!(f.record(99), rec(99).as_slice());
        let e = f.events.unwrap();
        assert_eq!((e.name.as_str(), e.records()), ("calibration", 1));
        assert_eq!(e.value("c.g_radps", 0), Some(80.0));
        assert_eq!(e.value("time", 0), Some(0.5));
        let _ = std::fs::remove_file(&p);
    }

    #[test]
    fn an_unfinished_file_reads_up_to_its_last_record() {
        let p = std::env::temp_dir().join(format!("mdf-test-unfin-{}.mf4", std::process::id()));
        let mut w = MdfWriter::create(&p, &channels(), &FileInfo::default()).unwrap();
        for k in 0..500 {
            w.append(&rec(k)).unwrap();
        }
        w.flush().unwrap();
        // as if killed now: never finished, and a torn last record
        std::fs::OpenOptions::new().append(true).open(&p).unwrap().write_all(&[1, 2, 3]).unwrap();
        std::mem::forget(w);
        let f = MdfReader::read(&p).unwrap();
        assert!(!f.finished);
        assert_eq!(f.records(), 500);
        assert_eq!(f.record(499), rec(499).as_slice());
        let _ = std::fs::remove_file(&p);
    }
}
