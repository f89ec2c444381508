//! An ASAM MDF 4.1 bus log of CAN (FD) data frames, as the standard's
//! "bus logging" describes it: one channel group flagged a bus event,
//! acquired from a CAN bus (its source information), whose records are the
//! time master and the `CAN_DataFrame` structure (a byte array composed of
//! `CAN_DataFrame.BusChannel`, `.ID`, `.IDE`, `.DLC`, `.DataLength`,
//! `.DataBytes`, `.Dir`, `.EDL`, `.BRS`, `.ESI`). asammdf's
//! `extract_bus_logging` decodes it with the DBC.
//!
//! Written as the record is: created unfinished (`UnFinMF `, its flags
//! saying the cycle count and the DT length need updating), records
//! appended, patched when finished; a reader that honours the flags reads
//! a killed run's log up to its last whole record.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

/// One CAN data frame of the log.
#[derive(Debug, Clone, Copy)]
pub struct CanFrame<'a> {
    pub time_s: f64,
    pub id: u32,
    pub data: &'a [u8],
    pub fd: bool,
}

fn header(out: &mut Vec<u8>, id: &[u8; 4], length: u64, links: u64) {
    out.extend_from_slice(id);
    out.extend_from_slice(&[0u8; 4]);
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(&links.to_le_bytes());
}

fn text_len(text: &str) -> u64 {
    24 + ((text.len() as u64 + 1 + 7) & !7)
}

fn text(out: &mut Vec<u8>, id: &[u8; 4], s: &str) {
    let len = text_len(s);
    header(out, id, len, 0);
    out.extend_from_slice(s.as_bytes());
    out.extend(std::iter::repeat_n(0u8, len as usize - 24 - s.len()));
}

fn links(out: &mut Vec<u8>, v: &[u64]) {
    v.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
}

/// A channel of the group: name, unit, data type (0 unsigned, 4 float, 10 byte array), byte offset, bits, and
/// whether it is the master or the structure.
struct Cn {
    name: &'static str,
    unit: &'static str,
    data_type: u8,
    byte_offset: u32,
    bits: u32,
    master: bool,
    /// The structure's members follow it (its composition).
    structure: bool,
}

/// The channels of a record with `payload` data bytes.
fn channels(payload: u32) -> Vec<Cn> {
    let c = |name, data_type, byte_offset, bits| Cn {
        name,
        unit: "",
        data_type,
        byte_offset,
        bits,
        master: false,
        structure: false,
    };
    let d = 16 + payload;
    vec![
        Cn { name: "t", unit: "s", data_type: 4, byte_offset: 0, bits: 64, master: true, structure: false },
        Cn { structure: true, ..c("CAN_DataFrame", 10, 8, 8 * (12 + payload)) },
        c("CAN_DataFrame.BusChannel", 0, 8, 8),
        c("CAN_DataFrame.ID", 0, 9, 32),
        c("CAN_DataFrame.IDE", 0, 13, 8),
        c("CAN_DataFrame.DLC", 0, 14, 8),
        c("CAN_DataFrame.DataLength", 0, 15, 8),
        c("CAN_DataFrame.DataBytes", 10, 16, 8 * payload),
        c("CAN_DataFrame.Dir", 0, d, 8),
        c("CAN_DataFrame.EDL", 0, d + 1, 8),
        c("CAN_DataFrame.BRS", 0, d + 2, 8),
        c("CAN_DataFrame.ESI", 0, d + 3, 8),
    ]
}

/// The identification block of an unfinished MDF 4.10 (its flags: the cycle count and the DT length to update).
fn identification(b: &mut Vec<u8>) {
    b.extend_from_slice(b"UnFinMF 4.10    hev-ecu ");
    b.extend_from_slice(&[0u8; 4]);
    b.extend_from_slice(&410u16.to_le_bytes());
    b.extend_from_slice(&[0u8; 30]);
    b.extend_from_slice(&(0x0001u16 | 0x0004).to_le_bytes());
    b.extend_from_slice(&0u16.to_le_bytes());
}

/// A CN block of `c`; `[next, composition, name, unit]` are the file offsets it links to.
fn channel_block(b: &mut Vec<u8>, c: &Cn, [next, composition, name, unit]: [u64; 4]) {
    header(b, b"##CN", CN_LEN, 8);
    links(b, &[next, composition, name, 0, 0, 0, unit, 0]);
    b.push(if c.master { 2 } else { 0 }); // channel type
    b.push(if c.master { 1 } else { 0 }); // sync type: time
    b.push(c.data_type);
    b.push(0); // bit offset
    b.extend_from_slice(&c.byte_offset.to_le_bytes());
    b.extend_from_slice(&c.bits.to_le_bytes());
    let flags: u32 = if c.master { 0 } else { 1 << 10 }; // a bus event's
    b.extend_from_slice(&flags.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes()); // invalidation bit position
    b.extend_from_slice(&[0xff, 0, 0, 0]); // precision, reserved, attachments
    b.extend_from_slice(&[0u8; 48]); // ranges and limits (not set)
}

/// Writes the bus log.
#[derive(Debug)]
pub struct MdfBusLog {
    file: BufWriter<File>,
    payload: usize,
    records: u64,
    dt_offset: u64,
    cycle_count_offset: u64,
    record: Vec<u8>,
}

const CN_LEN: u64 = 160;

impl MdfBusLog {
    /// Creates the file: `payload` is the data bytes every record has room for (8, or 64 for CAN FD);
    /// `comment` goes in the header.
    pub fn create(path: &Path, payload: usize, comment: &str) -> io::Result<MdfBusLog> {
        let cns = channels(payload as u32);
        let hd_comment = format!("<HDcomment><TX>{}</TX></HDcomment>", xml(comment));
        let fh_comment = "<FHcomment><TX>created</TX><tool_id>hev-soft-ecu</tool_id><tool_vendor>hev-soft-ecu project</tool_vendor><tool_version>bus log</tool_version></FHcomment>";
        let bus_name = "CAN1";
        // layout: ID, HD, FH, FH's MD, HD's MD, DG, CG, the CG's name, SI, its name, per channel a name, a unit
        // and a CN, then the DT
        let hd = 64u64;
        let fh = hd + 104;
        let fh_md = fh + 56;
        let hd_md = fh_md + text_len(fh_comment);
        let dg = hd_md + text_len(&hd_comment);
        let cg = dg + 64;
        let cg_name = cg + 104;
        let si = cg_name + text_len("CAN_DataFrame");
        let si_name = si + 56;
        let mut at = si_name + text_len(bus_name);
        let mut places = Vec::new();
        for c in &cns {
            let (name, unit) = (at, at + text_len(c.name));
            at = unit + text_len(c.unit);
            places.push((name, unit, at));
            at += CN_LEN;
        }
        let dt = at;
        let record_size = 8 + 12 + payload as u32;
        let mut b = Vec::with_capacity(dt as usize + 24);
        identification(&mut b);
        let now_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        header(&mut b, b"##HD", 104, 6);
        links(&mut b, &[dg, fh, 0, 0, 0, hd_md]);
        b.extend_from_slice(&now_ns.to_le_bytes());
        b.extend_from_slice(&[0u8; 8]); // tz, dst, time flags, time class, flags, reserved
        b.extend_from_slice(&[0u8; 16]); // start angle, start distance
        header(&mut b, b"##FH", 56, 2);
        links(&mut b, &[0, fh_md]);
        b.extend_from_slice(&now_ns.to_le_bytes());
        b.extend_from_slice(&[0u8; 8]);
        text(&mut b, b"##MD", fh_comment);
        text(&mut b, b"##MD", &hd_comment);
        // DG: dg_next, cg_first, data, md_comment; record id size 0
        header(&mut b, b"##DG", 64, 4);
        links(&mut b, &[0, cg, dt, 0]);
        b.extend_from_slice(&[0u8; 8]);
        // CG: cg_next, cn_first, tx_acq_name, si_acq_source, sr_first, md_comment
        header(&mut b, b"##CG", 104, 6);
        links(&mut b, &[0, places[0].2, cg_name, si, 0, 0]);
        b.extend_from_slice(&0u64.to_le_bytes()); // record id
        let cycle_count_offset = b.len() as u64;
        b.extend_from_slice(&0u64.to_le_bytes()); // cycle count, patched at finish
        b.extend_from_slice(&(1u16 << 1).to_le_bytes()); // flags: a bus event
        b.extend_from_slice(&(b'.' as u16).to_le_bytes()); // path separator
        b.extend_from_slice(&[0u8; 4]);
        b.extend_from_slice(&record_size.to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes()); // invalidation bytes
        text(&mut b, b"##TX", "CAN_DataFrame");
        // SI: tx_name, tx_path, md_comment; type 2 (bus), bus type 2 (CAN)
        header(&mut b, b"##SI", 56, 3);
        links(&mut b, &[si_name, 0, 0]);
        b.extend_from_slice(&[2, 2, 0, 0, 0, 0, 0, 0]);
        text(&mut b, b"##TX", bus_name);
        for (i, c) in cns.iter().enumerate() {
            let (name, unit, _) = places[i];
            text(&mut b, b"##TX", c.name);
            text(&mut b, b"##TX", c.unit);
            // the structure's members hang from its composition and end its list; the others follow each other
            let next = match i {
                0 => places[1].2,
                1 => 0,
                _ => places.get(i + 1).map(|p| p.2).unwrap_or(0),
            };
            let composition = if c.structure { places[2].2 } else { 0 };
            channel_block(&mut b, c, [next, composition, name, unit]);
        }
        debug_assert_eq!(b.len() as u64, dt);
        header(&mut b, b"##DT", 24, 0);
        let mut file = BufWriter::with_capacity(1 << 20, File::create(path)?);
        file.write_all(&b)?;
        file.flush()?;
        Ok(MdfBusLog {
            file,
            payload,
            records: 0,
            dt_offset: dt,
            cycle_count_offset,
            record: Vec::with_capacity(record_size as usize),
        })
    }

    /// Appends one frame (its data no longer than the log's payload).
    pub fn append(&mut self, f: &CanFrame<'_>) -> io::Result<()> {
        if f.data.len() > self.payload {
            let msg = format!("a frame of {} bytes, the log has room for {}", f.data.len(), self.payload);
            return Err(io::Error::new(io::ErrorKind::InvalidInput, msg));
        }
        let r = &mut self.record;
        r.clear();
        r.extend_from_slice(&f.time_s.to_le_bytes());
        r.push(1); // bus channel
        r.extend_from_slice(&f.id.to_le_bytes());
        r.push(0); // standard identifier
        r.push(crate::layout::dlc_of(f.data.len()));
        r.push(f.data.len() as u8);
        r.extend_from_slice(f.data);
        r.extend(std::iter::repeat_n(0u8, self.payload - f.data.len()));
        // received, as a logger sees it; FD frames with the bit-rate switch
        r.extend_from_slice(&[0, u8::from(f.fd), u8::from(f.fd), 0]);
        self.file.write_all(r)?;
        self.records += 1;
        Ok(())
    }

    /// Patches the DT length, the cycle count and the identification: a finished MDF 4.1. Returns the frames.
    pub fn finish(self) -> io::Result<u64> {
        let mut f = self.file.into_inner().map_err(|e| e.into_error())?;
        let record_size = 8 + 12 + self.payload as u64;
        f.seek(SeekFrom::Start(self.dt_offset + 8))?;
        f.write_all(&(24 + self.records * record_size).to_le_bytes())?;
        f.seek(SeekFrom::Start(self.cycle_count_offset))?;
        f.write_all(&self.records.to_le_bytes())?;
        f.seek(SeekFrom::Start(60))?;
        f.write_all(&0u16.to_le_bytes())?;
        f.seek(SeekFrom::Start(0))?;
        f.write_all(b"MDF     ")?;
        f.sync_all()?;
        Ok(self.records)
    }
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}
