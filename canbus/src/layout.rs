//! The frames as CAN messages: fixed identifiers, one frame's fields packed
//! in order, Intel (little-endian) byte order, after a 16-bit tick counter.
//!
//! Identifiers (11-bit, standard): frame `f` of [`bus::FRAMES`] (sensors 0,
//! driver 1, hvc 2, engine 3, mg1 4, mg2 5) owns `0x100 * (f + 1)` and up,
//! its `n`-th message `0x100 * (f + 1) + n`. A frame longer than a
//! message's payload (8 bytes; 64 with CAN FD) goes as several messages,
//! each with the counter. The sender is the frame's unit (the sensors: the
//! plant); every other unit receives it, as on our bus every unit sees
//! every frame.

use bus::{FRAMES, UnitId};

use crate::signals::{Scaling, TICK, scaling};

/// Classic CAN or CAN FD.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bus {
    Classic,
    Fd,
}

impl Bus {
    /// The most payload bytes a message carries.
    pub fn max_payload(self) -> usize {
        match self {
            Bus::Classic => 8,
            Bus::Fd => 64,
        }
    }

    /// The payload length a message of `used` bytes is sent with: CAN FD's lengths are 0-8, 12, 16, 20, 24, 32,
    /// 48 and 64 bytes.
    pub fn length_for(self, used: usize) -> usize {
        match self {
            Bus::Classic => 8,
            Bus::Fd => [8, 12, 16, 20, 24, 32, 48, 64].into_iter().find(|&n| n >= used).unwrap_or(64),
        }
    }
}

/// The DLC code of a payload of `len` bytes (CAN FD's codes 9-15 above 8).
pub fn dlc_of(len: usize) -> u8 {
    match len {
        0..=8 => len as u8,
        9..=12 => 9,
        13..=16 => 10,
        17..=20 => 11,
        21..=24 => 12,
        25..=32 => 13,
        33..=48 => 14,
        _ => 15,
    }
}

/// One signal of a message.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// The field's name (`tick` for the counter).
    pub name: &'static str,
    /// Its index in the frame's fields (`tick` is field 0 of every frame).
    pub field: usize,
    /// The first bit, counting from bit 0 of byte 0 (Intel order).
    pub start_bit: u32,
    pub scaling: Scaling,
    /// The field's unit.
    pub unit: &'static str,
}

/// One message: a part of a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// The 11-bit identifier.
    pub id: u32,
    /// `Sensors_1`, `Hvc_2`, ...
    pub name: String,
    /// The frame (index of [`bus::FRAMES`]) it carries a part of.
    pub frame: usize,
    /// Payload bytes.
    pub len: usize,
    pub signals: Vec<Signal>,
}

impl Message {
    /// The unit that sends it.
    pub fn sender(&self) -> UnitId {
        UnitId::ALL[self.frame]
    }
}

/// Every frame's messages, in identifier order.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub bus: Bus,
    pub messages: Vec<Message>,
}

fn title(frame: &str) -> String {
    let mut c = frame.chars();
    c.next().map(|f| f.to_ascii_uppercase().to_string() + c.as_str()).unwrap_or_default()
}

impl Layout {
    pub fn new(bus: Bus) -> Layout {
        let room = 8 * bus.max_payload() as u32;
        let mut messages = Vec::new();
        for (f, (frame, fields)) in FRAMES.iter().enumerate() {
            let mut parts: Vec<Vec<Signal>> = Vec::new();
            let mut used = room;
            for (i, field) in fields.iter().enumerate().skip(1) {
                // a field no rule covers cannot be built (a test holds every field to a rule)
                let Some(s) = scaling(field.name, field.ty) else { continue };
                if used + s.bits > room {
                    let counter = Signal { name: "tick", field: 0, start_bit: 0, scaling: TICK, unit: "1" };
                    parts.push(vec![counter]);
                    used = TICK.bits;
                }
                if let Some(p) = parts.last_mut() {
                    p.push(Signal { name: field.name, field: i, start_bit: used, scaling: s, unit: field.unit() });
                }
                used += s.bits;
            }
            for (n, signals) in parts.into_iter().enumerate() {
                let bits = signals.last().map(|s| s.start_bit + s.scaling.bits).unwrap_or(0);
                messages.push(Message {
                    id: 0x100 * (f as u32 + 1) + n as u32,
                    name: format!("{}_{}", title(frame), n + 1),
                    frame: f,
                    len: bus.length_for(bits.div_ceil(8) as usize),
                    signals,
                });
            }
        }
        Layout { bus, messages }
    }

    pub fn by_id(&self, id: u32) -> Option<&Message> {
        self.messages.iter().find(|m| m.id == id)
    }

    /// Every message of frame `frame`.
    pub fn of_frame(&self, frame: usize) -> impl Iterator<Item = &Message> {
        self.messages.iter().filter(move |m| m.frame == frame)
    }
}

/// Puts `raw`'s low `bits` at bit `start` of `data` (Intel order).
pub fn put_bits(data: &mut [u8], start: u32, bits: u32, raw: u64) {
    for b in 0..bits {
        let at = (start + b) as usize;
        let (byte, bit) = (at / 8, at % 8);
        if let Some(d) = data.get_mut(byte) {
            if raw >> b & 1 == 1 {
                *d |= 1 << bit;
            } else {
                *d &= !(1 << bit);
            }
        }
    }
}

/// The `bits` at bit `start` of `data` (Intel order); bits past the data read as 0.
pub fn get_bits(data: &[u8], start: u32, bits: u32) -> u64 {
    let mut raw = 0u64;
    for b in 0..bits {
        let at = (start + b) as usize;
        if data.get(at / 8).is_some_and(|d| d >> (at % 8) & 1 == 1) {
            raw |= 1 << b;
        }
    }
    raw
}

impl Message {
    /// The payload for a frame's values (as [`bus::Frame::write_values`] gives them): the counter, then every
    /// signal's raw value. Returns how many values had to be clamped.
    pub fn encode(&self, values: &[f64], out: &mut [u8]) -> usize {
        out.iter_mut().for_each(|b| *b = 0);
        let mut clamped = 0;
        for s in &self.signals {
            let v = values.get(s.field).copied().unwrap_or(0.0);
            let raw = if s.field == 0 {
                // the tick, modulo the counter's range
                (v as u64) & s.scaling.raw_max()
            } else {
                let (raw, c) = s.scaling.raw(v);
                clamped += usize::from(c);
                raw
            };
            put_bits(out, s.start_bit, s.scaling.bits, raw);
        }
        clamped
    }

    /// Each signal's physical value in `data`, as `(field index, value)`.
    pub fn decode<'a>(&'a self, data: &'a [u8]) -> impl Iterator<Item = (usize, f64)> + 'a {
        self.signals.iter().map(|s| (s.field, s.scaling.physical(get_bits(data, s.start_bit, s.scaling.bits))))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::Frame;

    #[test]
    fn every_field_is_in_one_message_and_every_message_fits_its_payload() {
        for bus in [Bus::Classic, Bus::Fd] {
            let l = Layout::new(bus);
            for (f, (_, fields)) in FRAMES.iter().enumerate() {
                for (i, _) in fields.iter().enumerate().skip(1) {
                    let n = l.of_frame(f).filter(|m| m.signals.iter().any(|s| s.field == i)).count();
                    assert_eq!(n, 1, "{bus:?} frame {f} field {i}");
                }
            }
            let mut ids: Vec<u32> = l.messages.iter().map(|m| m.id).collect();
            ids.dedup();
            assert_eq!(ids.len(), l.messages.len(), "identifiers are unique and in order");
            for m in &l.messages {
                assert!(m.id < 0x800, "11 bits");
                assert_eq!(m.signals[0].name, "tick");
                let end = m.signals.iter().map(|s| s.start_bit + s.scaling.bits).max().unwrap_or(0);
                assert!(end as usize <= 8 * m.len && m.len <= bus.max_payload(), "{}", m.name);
                // no two signals share a bit
                for w in m.signals.windows(2) {
                    assert!(w[0].start_bit + w[0].scaling.bits <= w[1].start_bit, "{}", m.name);
                }
            }
        }
        // CAN FD needs fewer messages: the sensors' 38 fields in 2 against 13
        let classic = Layout::new(Bus::Classic);
        let fd = Layout::new(Bus::Fd);
        assert!(fd.of_frame(0).count() < classic.of_frame(0).count());
        assert_eq!(fd.messages.iter().map(|m| m.frame).collect::<std::collections::BTreeSet<_>>().len(), 6);
    }

    #[test]
    fn a_frame_round_trips_within_each_signals_resolution() {
        let s = bus::Sensors {
            tick: 70_001,
            vehicle_speed_mps: 12.3456,
            mg2_speed_radps: -1_234.567_8,
            battery_soc_frac: 0.61234,
            clutch_engaged_flag: 1,
            fault_bits: 0x101,
            net_lost_units_bits: 0b10_0000,
            ..Default::default()
        };
        let mut v = vec![0.0; bus::Sensors::FIELDS.len()];
        s.write_values(&mut v);
        for bus in [Bus::Classic, Bus::Fd] {
            let l = Layout::new(bus);
            let mut got = vec![f64::NAN; v.len()];
            for m in l.of_frame(0) {
                let mut data = vec![0u8; m.len];
                assert_eq!(m.encode(&v, &mut data), 0);
                for (i, x) in m.decode(&data) {
                    got[i] = x;
                }
            }
            assert_eq!(got[0], (70_001 % 65_536) as f64);
            for (i, f) in bus::Sensors::FIELDS.iter().enumerate().skip(1) {
                let step = scaling(f.name, f.ty).unwrap().factor;
                assert!((got[i] - v[i]).abs() <= 0.5 * step * (1.0 + 1e-9), "{}: {} vs {}", f.name, got[i], v[i]);
            }
            assert_eq!(got[bus::Sensors::FIELDS.iter().position(|f| f.name == "fault_bits").unwrap()], 257.0);
        }
    }

    #[test]
    fn bits_go_where_intel_order_puts_them() {
        let mut d = [0u8; 4];
        put_bits(&mut d, 4, 12, 0xABC);
        assert_eq!(d, [0xC0, 0xAB, 0, 0]);
        assert_eq!(get_bits(&d, 4, 12), 0xABC);
        assert_eq!(get_bits(&d, 30, 8), 0, "past the end reads 0");
        assert_eq!((dlc_of(8), dlc_of(12), dlc_of(64)), (8, 9, 15));
        assert_eq!(Bus::Fd.length_for(13), 16);
    }
}
