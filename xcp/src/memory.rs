//! The network as XCP memory: where each frame field, each characteristic
//! and each text is (the A2L says the same, from the same functions), and
//! the image a master reads, the latest tick's frames.
//!
//! | address | what |
//! |---|---|
//! | `0x0001_0000 * (1 + f) + offset` | frame `f` (sensors, driver, hvc, engine, mg1, mg2): its `#[repr(C)]` layout, little-endian |
//! | `0x0010_0000 + 8 i` | characteristic `i` of the run file, an `f64` (writing it is a calibration request) |
//! | `0x0020_0000` | the GET_ID text (the A2L's name) |
//! | `0x0020_1000 + 0x40 e` | event channel `e`'s name |

use std::sync::mpsc::{SyncSender, TrySendError};

use bus::{BusFrames, FieldInfo, Frame};

use bus::calibration::{CalEvent, CalTable, Characteristic};

use crate::proto::{EVENTS, Memory, err};

const FRAME_STRIDE: u32 = 0x0001_0000;
const CHAR_BASE: u32 = 0x0010_0000;
const ID_BASE: u32 = 0x0020_0000;
const EVENT_NAME_BASE: u32 = 0x0020_1000;

/// The frames as XCP sees them: name, fields, size, in address order.
pub const FRAMES: [(&str, &[FieldInfo], usize); 6] = [
    (bus::Sensors::NAME, bus::Sensors::FIELDS, bus::Sensors::SIZE),
    (bus::DriverCmd::NAME, bus::DriverCmd::FIELDS, bus::DriverCmd::SIZE),
    (bus::HvcCmd::NAME, bus::HvcCmd::FIELDS, bus::HvcCmd::SIZE),
    (bus::EngineCmd::NAME, bus::EngineCmd::FIELDS, bus::EngineCmd::SIZE),
    (bus::Mg1Cmd::NAME, bus::Mg1Cmd::FIELDS, bus::Mg1Cmd::SIZE),
    (bus::Mg2Cmd::NAME, bus::Mg2Cmd::FIELDS, bus::Mg2Cmd::SIZE),
];

/// The address of field `field` of frame `frame` (its index in [`FRAMES`]).
pub fn measurement_address(frame: usize, field: &FieldInfo) -> u32 {
    FRAME_STRIDE * (1 + frame as u32) + field.offset as u32
}

/// The address of the run's characteristic `i`.
pub fn characteristic_address(i: usize) -> u32 {
    CHAR_BASE + 8 * i as u32
}

/// Where the GET_ID text is.
pub fn id_address() -> u32 {
    ID_BASE
}

/// Where event channel `e`'s name is.
pub fn event_name_address(e: usize) -> u32 {
    EVENT_NAME_BASE + 0x40 * e as u32
}

/// The slave's memory: the latest tick's frames, the characteristics'
/// values (as last written), and the texts.
#[derive(Debug)]
pub struct NetMemory {
    /// The frames' bytes, back to back (`BusFrames::write_le`).
    image: Vec<u8>,
    table: CalTable,
    values: Vec<f64>,
    id: Vec<u8>,
    calibrations: SyncSender<CalEvent>,
}

impl NetMemory {
    pub fn new(id: &str, characteristics: Vec<Characteristic>, calibrations: SyncSender<CalEvent>) -> NetMemory {
        let values = characteristics.iter().map(|c| c.value).collect();
        NetMemory {
            image: vec![0; BusFrames::LE_SIZE],
            table: CalTable::new(characteristics),
            values,
            id: id.as_bytes().to_vec(),
            calibrations,
        }
    }

    pub fn id_len(&self) -> u32 {
        self.id.len() as u32
    }

    /// The frames of the latest tick, into the image (what uploads read
    /// and a DAQ samples).
    pub fn set_row(&mut self, row: &BusFrames) {
        row.write_le(&mut self.image);
    }

    fn text(&self, addr: u32) -> Option<&[u8]> {
        if addr >= ID_BASE && addr < ID_BASE + self.id.len() as u32 {
            return Some(&self.id[(addr - ID_BASE) as usize..]);
        }
        (0..EVENTS.len()).find_map(|e| {
            let base = event_name_address(e);
            let name = EVENTS[e].name.as_bytes();
            (addr >= base && addr < base + name.len() as u32).then(|| &name[(addr - base) as usize..])
        })
    }
}

impl Memory for NetMemory {
    fn read(&self, ext: u8, addr: u32, out: &mut [u8]) -> Result<(), u8> {
        let n = out.len() as u32;
        if ext != 0 {
            return Err(err::OUT_OF_RANGE);
        }
        let frame = (addr / FRAME_STRIDE).wrapping_sub(1) as usize;
        if frame < FRAMES.len() {
            let at = self.locate(ext, addr, out.len()).ok_or(err::OUT_OF_RANGE)?;
            out.copy_from_slice(&self.image[at..at + out.len()]);
            return Ok(());
        }
        if addr >= CHAR_BASE && addr < CHAR_BASE + 8 * self.values.len() as u32 {
            // the values back to back, read in place (a DAQ may sample them every tick)
            let at = (addr - CHAR_BASE) as usize;
            if at + out.len() > 8 * self.values.len() {
                return Err(err::OUT_OF_RANGE);
            }
            for (i, b) in out.iter_mut().enumerate() {
                *b = self.values[(at + i) / 8].to_le_bytes()[(at + i) % 8];
            }
            return Ok(());
        }
        let text = self.text(addr).ok_or(err::OUT_OF_RANGE)?;
        out.copy_from_slice(text.get(..n as usize).ok_or(err::OUT_OF_RANGE)?);
        Ok(())
    }

    fn locate(&self, ext: u8, addr: u32, size: usize) -> Option<usize> {
        let frame = (addr / FRAME_STRIDE).wrapping_sub(1) as usize;
        let at = (addr % FRAME_STRIDE) as usize;
        (ext == 0 && frame < FRAMES.len() && at + size <= FRAMES[frame].2).then(|| bus::FRAME_LE_OFFSETS[frame] + at)
    }

    fn image(&self) -> &[u8] {
        &self.image
    }

    /// Only a characteristic, whole: its new value, checked against its
    /// range, becomes a calibration event for the next tick boundary.
    fn write(&mut self, ext: u8, addr: u32, data: &[u8]) -> Result<(), u8> {
        if ext != 0 || addr < CHAR_BASE || addr >= CHAR_BASE + 8 * self.values.len() as u32 {
            return Err(err::WRITE_PROTECTED);
        }
        let Ok(bytes) = <[u8; 8]>::try_from(data) else {
            return Err(err::OUT_OF_RANGE);
        };
        if !(addr - CHAR_BASE).is_multiple_of(8) {
            return Err(err::OUT_OF_RANGE);
        }
        let i = ((addr - CHAR_BASE) / 8) as usize;
        let value = f64::from_le_bytes(bytes);
        let c = &self.table.items[i];
        let event = self.table.checked(c, value, 0).map_err(|m| {
            tracing::warn!("XCP: refused {m}");
            err::OUT_OF_RANGE
        })?;
        // the plant stamps it with the tick it applies it at
        // a bounded queue: a master that writes faster than the ticks apply is told to wait
        self.calibrations.try_send(event).map_err(|e| match e {
            TrySendError::Full(_) => err::CMD_BUSY,
            TrySendError::Disconnected(_) => err::WRITE_PROTECTED,
        })?;
        tracing::info!("XCP: {} = {value} (from the next tick)", c.full_name());
        self.values[i] = value;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::proto::{RES, Slave};

    fn ask(s: &mut Slave, m: &mut NetMemory, p: &[u8]) {
        let mut out = Vec::new();
        s.command(p, m, &mut out);
        assert_eq!(out.first(), Some(&RES), "{p:02x?} -> {out:02x?}");
    }

    /// One list of `entries` (size, address: one ODT's worth), set up and started as the bench's master does.
    fn daq(s: &mut Slave, m: &mut NetMemory, entries: &[(u8, u32)]) {
        ask(s, m, &[0xDD, 0]); // START_STOP_SYNCH: stop all
        for p in crate::master::daq_commands(entries) {
            ask(s, m, &p);
        }
    }

    /// What a DTO of `entries` holds at `tick`, read entry by entry.
    fn expected(m: &NetMemory, tick: u64, entries: &[(u8, u32)]) -> Vec<u8> {
        let mut dto = vec![0];
        dto.extend_from_slice(&(tick as u32).to_le_bytes());
        for &(size, addr) in entries {
            let mut b = vec![0; size as usize];
            if m.read(0, addr, &mut b).is_err() {
                b.fill(0);
            }
            dto.extend_from_slice(&b);
        }
        dto
    }

    #[test]
    fn a_compiled_daq_samples_what_reading_each_entry_reads() {
        let (tx, _rx) = std::sync::mpsc::sync_channel(1);
        let mut m = NetMemory::new("rig", Vec::new(), tx);
        let mut s = Slave::new(id_address(), m.id_len(), event_name_address);
        ask(&mut s, &mut m, &[0xFF, 0]);
        // gaps, across frames, one again, the id text, nothing there, neighbours (one copy), backwards
        let mut entries = crate::master::signals(40);
        entries.extend([(8, measurement_address(0, &bus::Sensors::FIELDS[1])), (2, id_address()), (4, 0x0050_0000)]);
        let every_field = crate::master::signals(1000);
        entries.extend(every_field.iter().take(6));
        entries.extend(every_field.iter().rev().take(5));
        daq(&mut s, &mut m, &entries);
        let mut row = BusFrames::default();
        let mut buf = Vec::new();
        for tick in 0..5u64 {
            row.sensors.tick = tick;
            row.sensors.vehicle_speed_mps = 1.5 * tick as f64;
            row.mg2.torque_cmd_nm = -(tick as f64);
            m.set_row(&row);
            let mut dtos = Vec::new();
            s.sample(tick, &m, &mut buf, &mut |d| dtos.push(d.to_vec()));
            assert_eq!(dtos, [expected(&m, tick, &entries)], "tick {tick}");
        }
        // a new configuration is compiled anew
        let fewer = &entries[3..9];
        daq(&mut s, &mut m, fewer);
        let mut dtos = Vec::new();
        s.sample(9, &m, &mut buf, &mut |d| dtos.push(d.to_vec()));
        assert_eq!(dtos, [expected(&m, 9, fewer)]);
    }
}
