//! Reading back the files [`super::MdfWriter`] writes.

use std::fs::File;
use std::io::Read;
use std::path::Path;

use bus::FieldType;
use input::InputError;

use super::{Channel, ID_FINISHED, ID_UNFINISHED, xml_escape, xml_unescape};

/// A file [`MdfWriter`] wrote (finished or not).
#[derive(Debug, Clone)]
pub struct MdfFile {
    pub finished: bool,
    /// The header's comment (XML).
    pub comment: String,
    pub channels: Vec<Channel>,
    pub record_size: usize,
    /// The records, back to back.
    pub data: Vec<u8>,
    /// The second data group (events), if the file has one.
    pub events: Option<MdfGroup>,
}

/// A data group other than the record's: its name, channels and records.
#[derive(Debug, Clone)]
pub struct MdfGroup {
    pub name: String,
    pub channels: Vec<Channel>,
    pub record_size: usize,
    pub data: Vec<u8>,
}

impl MdfGroup {
    pub fn records(&self) -> usize {
        self.data.len() / self.record_size.max(1)
    }

    /// Channel `name`'s value in record `i`, as `f64`.
    pub fn value(&self, name: &str, i: usize) -> Option<f64> {
        let c = self.channels.iter().find(|c| c.name == name)?;
        let r = self.data.get(i * self.record_size..(i + 1) * self.record_size)?;
        Some(value_at(r, c))
    }
}

fn value_at(r: &[u8], c: &Channel) -> f64 {
    let at = c.byte_offset as usize;
    match c.kind {
        FieldType::F64 => f64::from_le_bytes(r[at..at + 8].try_into().unwrap_or([0; 8])),
        FieldType::U64 => u64::from_le_bytes(r[at..at + 8].try_into().unwrap_or([0; 8])) as f64,
        FieldType::U32 => u32::from_le_bytes(r[at..at + 4].try_into().unwrap_or([0; 4])) as f64,
    }
}

/// A channel group's layout: its name, cycle count, record size, channels.
fn group(b: &[u8], cg_at: u64) -> Result<(String, u64, usize, Vec<Channel>), InputError> {
    let cg = block(b, cg_at, b"##CG")?;
    if u64_at(cg, 24)? != 0 {
        return Err(bad(cg_at as usize, "more than one channel group"));
    }
    let name = text(b, u64_at(cg, 24 + 2 * 8)?)?;
    let cycles = u64_at(cg, 24 + 6 * 8 + 8)?;
    let record_size = u32_at(cg, 24 + 6 * 8 + 8 + 8 + 8)? as usize;
    let mut channels = Vec::new();
    let mut cn_at = u64_at(cg, 32)?;
    while cn_at != 0 {
        let cn = block(b, cn_at, b"##CN")?;
        let links = |i: usize| u64_at(cn, 24 + 8 * i);
        let d = 24 + 64;
        let ty = cn.get(d).copied().unwrap_or(0);
        let data_type = cn.get(d + 2).copied().unwrap_or(0);
        let bits = u32_at(cn, d + 8)?;
        let kind = match (data_type, bits) {
            (4, 64) => FieldType::F64,
            (0, 64) => FieldType::U64,
            (0, 32) => FieldType::U32,
            other => return Err(bad(cn_at as usize, format!("unsupported channel data type/bits {other:?}"))),
        };
        let byte_offset = u32_at(cn, d + 4)?;
        let width = if kind == FieldType::U32 { 4 } else { 8 };
        if byte_offset as u64 + width > record_size as u64 {
            return Err(bad(
                cn_at as usize,
                format!(
                    "a channel at bytes {byte_offset}..{} of a {record_size}-byte record",
                    byte_offset as u64 + width
                ),
            ));
        }
        channels.push(Channel {
            name: text(b, links(2)?)?,
            unit: text(b, links(6)?)?,
            kind,
            byte_offset,
            master: ty == 2,
        });
        if channels.len() > 100_000 {
            return Err(bad(cn_at as usize, "a channel list that does not end"));
        }
        cn_at = links(0)?;
    }
    Ok((name, cycles, record_size, channels))
}

/// Why a file could not be read: at which byte, what is wrong (the
/// file's path is added by [`MdfReader::read`]).
fn bad(at: usize, message: impl Into<String>) -> InputError {
    InputError::new(Path::new(""), message).at_byte(at as u64)
}

/// Reads the files this module writes: a data group of one channel group
/// and one DT block (and a second one of events). Other MDF files are refused with a message saying why.
#[derive(Debug)]
pub struct MdfReader;

/// `b[at..at + n]`, if the file holds it (links are the file's, any value).
fn slice(b: &[u8], at: usize, n: usize) -> Option<&[u8]> {
    b.get(at..at.checked_add(n)?)
}

fn u64_at(b: &[u8], at: usize) -> Result<u64, InputError> {
    slice(b, at, 8).map(|s| u64::from_le_bytes(s.try_into().unwrap_or([0; 8]))).ok_or_else(|| bad(at, "truncated"))
}

fn u32_at(b: &[u8], at: usize) -> Result<u32, InputError> {
    slice(b, at, 4).map(|s| u32::from_le_bytes(s.try_into().unwrap_or([0; 4]))).ok_or_else(|| bad(at, "truncated"))
}

fn block<'a>(b: &'a [u8], at: u64, id: &[u8; 4]) -> Result<&'a [u8], InputError> {
    let at = usize::try_from(at).unwrap_or(usize::MAX);
    let head = slice(b, at, 24).ok_or_else(|| {
        bad(at, format!("no block: a link points here, past the end of the file ({} bytes)", b.len()))
    })?;
    if &head[..4] != id {
        return Err(bad(
            at,
            format!(
                "expected a {} block, found {:?}",
                String::from_utf8_lossy(id),
                String::from_utf8_lossy(&head[..4])
            ),
        ));
    }
    let len = usize::try_from(u64_at(b, at + 8)?).unwrap_or(usize::MAX);
    Ok(&b[at..at.saturating_add(len.max(24)).min(b.len())])
}

fn text(b: &[u8], at: u64) -> Result<String, InputError> {
    if at == 0 {
        return Ok(String::new());
    }
    let blk = block(b, at, b"##TX").or_else(|_| block(b, at, b"##MD"))?;
    let body = &blk[24..];
    let end = body.iter().position(|&c| c == 0).unwrap_or(body.len());
    Ok(String::from_utf8_lossy(&body[..end]).into_owned())
}

impl MdfReader {
    pub fn read(path: &Path) -> Result<MdfFile, InputError> {
        let mut bytes = Vec::new();
        File::open(path).and_then(|mut f| f.read_to_end(&mut bytes)).map_err(|e| InputError::io(path, &e))?;
        MdfReader::parse(&bytes).map_err(|e| InputError { file: path.to_path_buf(), ..e })
    }

    fn parse(bytes: &[u8]) -> Result<MdfFile, InputError> {
        let b = bytes;
        if b.len() < 64 || !(&b[..8] == ID_FINISHED || &b[..8] == ID_UNFINISHED) {
            return Err(bad(0, "not an MDF 4 file"));
        }
        let finished = &b[..8] == ID_FINISHED;
        let hd = block(b, 64, b"##HD")?;
        let dg_at = u64_at(hd, 24)?;
        let comment = text(b, u64_at(hd, 24 + 5 * 8)?)?;
        let dg = block(b, dg_at, b"##DG")?;
        let next_dg = u64_at(dg, 24)?;
        let dt_at = u64_at(dg, 40)?;
        let (_, cycles, record_size, channels) = group(b, u64_at(dg, 32)?)?;
        let dt = block(b, dt_at, b"##DT")?;
        let start = dt_at as usize + 24;
        let available = b.len().saturating_sub(start);
        let mut n = if finished { (dt.len() - 24) / record_size.max(1) } else { available / record_size.max(1) };
        if finished && cycles as usize != n {
            return Err(bad(dt_at as usize, format!("cycle count {cycles} does not match the DT block's {n} records")));
        }
        n = n.min(available / record_size.max(1));
        let events = if next_dg != 0 && finished { Some(MdfReader::second(b, next_dg)?) } else { None };
        let data = b[start..start + n * record_size].to_vec();
        Ok(MdfFile { finished, comment, channels, record_size, data, events })
    }

    /// The second data group of a finished file (and no third).
    fn second(b: &[u8], dg_at: u64) -> Result<MdfGroup, InputError> {
        let dg = block(b, dg_at, b"##DG")?;
        if u64_at(dg, 24)? != 0 {
            return Err(bad(dg_at as usize, "more than two data groups"));
        }
        let (name, cycles, record_size, channels) = group(b, u64_at(dg, 32)?)?;
        let dt_at = u64_at(dg, 40)?;
        let dt = block(b, dt_at, b"##DT")?;
        let n = (dt.len() - 24) / record_size.max(1);
        if cycles as usize != n {
            return Err(bad(dt_at as usize, format!("cycle count {cycles} does not match the DT block's {n} records")));
        }
        let start = dt_at as usize + 24;
        Ok(MdfGroup { name, channels, record_size, data: b[start..start + n * record_size].to_vec() })
    }
}

impl MdfFile {
    pub fn records(&self) -> usize {
        self.data.len() / self.record_size.max(1)
    }

    /// Record `i`'s bytes.
    pub fn record(&self, i: usize) -> &[u8] {
        &self.data[i * self.record_size..(i + 1) * self.record_size]
    }

    /// A `<common_properties>` entry of the header comment.
    pub fn property(&self, name: &str) -> Option<String> {
        let open = format!("<e name=\"{}\"", xml_escape(name));
        let at = self.comment.find(&open)?;
        let rest = &self.comment[at + open.len()..];
        let body = &rest[rest.find('>')? + 1..];
        Some(xml_unescape(&body[..body.find("</e>")?]))
    }

    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }

    /// Channel `c`'s value in record `i`, as `f64`.
    pub fn value(&self, c: &Channel, i: usize) -> f64 {
        value_at(self.record(i), c)
    }
}
