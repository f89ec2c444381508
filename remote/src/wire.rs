//! What crosses the link, byte by byte. Per tick, no serialization
//! framework: a tag byte, then the frame's fields as `write_values` gives
//! them, each an `f64` little-endian (integers are exact in `f64`; the bits
//! of every float go across unchanged, so a remote unit sees exactly what a
//! local one would). The rare control messages (the start request and its
//! reply) are postcard.
//!
//! Two channels per remote unit, each one publisher, so each keeps its order:
//! down (plant's host -> unit's host: calibrations, bus frames, the roster,
//! the end, a stop) and up (the unit's frame, its announcements, its stderr,
//! its exit).

use bus::CalEvent;
use bus::{Announce, BusFrames, DriverCmd, EngineCmd, Frame, HvcCmd, Mg1Cmd, Mg2Cmd, Sensors};
use serde::{Deserialize, Serialize};
use transport::messages::Roster;

/// The version of this encoding and of the agent's protocol: a launcher and
/// an agent of other versions refuse each other.
pub const WIRE_VERSION: u32 = 1;

/// Plant's host -> unit's host.
#[derive(Debug, Clone, PartialEq)]
pub enum Down {
    Bus(Box<BusFrames>),
    Cal(CalEvent),
    Roster(Roster),
    /// The run is over (the plant's end event).
    End,
    /// The launcher stops the unit (SIGTERM, then SIGKILL after the grace).
    Stop,
}

/// Unit's host -> plant's host.
#[derive(Debug, Clone)]
pub enum Up<F> {
    Frame(F),
    Announce(Box<Announce>),
    /// A line of the unit's stderr.
    Log(String),
    /// The unit's process ended: its exit code, or the signal that ended it.
    Exit {
        code: Option<i32>,
        signal: Option<i32>,
    },
}

const BUS: u8 = 1;
const CAL: u8 = 2;
const ROSTER: u8 = 3;
const END: u8 = 4;
const STOP: u8 = 5;
const FRAME: u8 = 11;
const ANNOUNCE: u8 = 12;
const LOG: u8 = 13;
const EXIT: u8 = 14;

fn put_frame<F: Frame>(f: &F, out: &mut Vec<u8>) {
    let mut v = [0.0; bus::MAX_FIELDS];
    f.write_values(&mut v);
    for x in &v[..F::FIELDS.len()] {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// Reads a frame off the front of `b`; `None` if too short.
fn take_frame<F: Frame>(b: &mut &[u8]) -> Option<F> {
    let n = F::FIELDS.len();
    if b.len() < 8 * n {
        return None;
    }
    let mut v = [0.0; bus::MAX_FIELDS];
    for (i, c) in b[..8 * n].chunks_exact(8).enumerate() {
        v[i] = f64::from_le_bytes(c.try_into().ok()?);
    }
    *b = &b[8 * n..];
    F::from_values(&v[..n])
}

fn take<const N: usize>(b: &mut &[u8]) -> Option<[u8; N]> {
    let (head, rest) = b.split_first_chunk::<N>()?;
    *b = rest;
    Some(*head)
}

fn take_u64(b: &mut &[u8]) -> Option<u64> {
    take::<8>(b).map(u64::from_le_bytes)
}

fn take_u32(b: &mut &[u8]) -> Option<u32> {
    take::<4>(b).map(u32::from_le_bytes)
}

fn take_i32(b: &mut &[u8]) -> Option<i32> {
    take::<4>(b).map(i32::from_le_bytes)
}

fn put_announce(a: &Announce, out: &mut Vec<u8>) {
    out.extend_from_slice(&a.interface_hash.to_le_bytes());
    for h in a.frame_hashes {
        out.extend_from_slice(&h.to_le_bytes());
    }
    for x in [a.pid, a.unit, a.binary_len, a.build_len, a.state, a.reserved] {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.extend_from_slice(&a.binary);
    out.extend_from_slice(&a.build);
}

fn take_announce(b: &mut &[u8]) -> Option<Announce> {
    let interface_hash = take_u64(b)?;
    let mut frame_hashes = [0; 6];
    for h in &mut frame_hashes {
        *h = take_u64(b)?;
    }
    let mut u = [0u32; 6];
    for x in &mut u {
        *x = take_u32(b)?;
    }
    let binary = take::<256>(b)?;
    let build = take::<64>(b)?;
    let [pid, unit, binary_len, build_len, state, reserved] = u;
    Some(Announce { interface_hash, frame_hashes, pid, unit, binary_len, build_len, state, reserved, binary, build })
}

/// A message that is not what this build sends: its tag and length.
fn malformed(what: &str, b: &[u8]) -> WireError {
    WireError(format!(
        "a malformed {what} message ({} bytes, tag {}): the other side is of another build (wire version {WIRE_VERSION} here)",
        b.len(),
        b.first().copied().unwrap_or(0)
    ))
}

impl Down {
    /// The message's bytes, in a buffer of their own (the link takes it).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(1024);
        self.encode(&mut out);
        out
    }

    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        match self {
            Down::Bus(f) => {
                out.push(BUS);
                put_frame(&f.sensors, out);
                put_frame(&f.driver, out);
                put_frame(&f.hvc, out);
                put_frame(&f.engine, out);
                put_frame(&f.mg1, out);
                put_frame(&f.mg2, out);
            }
            Down::Cal(e) => {
                out.push(CAL);
                out.extend_from_slice(&e.tick.to_le_bytes());
                out.extend_from_slice(&e.name_hash.to_le_bytes());
                out.extend_from_slice(&e.value.to_le_bytes());
                out.extend_from_slice(&e.unit.to_le_bytes());
                out.extend_from_slice(&e.param.to_le_bytes());
            }
            Down::Roster(r) => {
                out.push(ROSTER);
                r.since_tick.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
                r.pid.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
                r.prev_pid.iter().for_each(|x| out.extend_from_slice(&x.to_le_bytes()));
            }
            Down::End => out.push(END),
            Down::Stop => out.push(STOP),
        }
    }

    pub fn decode(bytes: &[u8]) -> Result<Down, WireError> {
        let bad = || malformed("down", bytes);
        let (&tag, mut b) = bytes.split_first().ok_or_else(bad)?;
        let m = match tag {
            BUS => (|| {
                Some(Down::Bus(Box::new(BusFrames {
                    sensors: take_frame::<Sensors>(&mut b)?,
                    driver: take_frame::<DriverCmd>(&mut b)?,
                    hvc: take_frame::<HvcCmd>(&mut b)?,
                    engine: take_frame::<EngineCmd>(&mut b)?,
                    mg1: take_frame::<Mg1Cmd>(&mut b)?,
                    mg2: take_frame::<Mg2Cmd>(&mut b)?,
                })))
            })(),
            CAL => (|| {
                let (tick, name_hash, value) =
                    (take_u64(&mut b)?, take_u64(&mut b)?, f64::from_bits(take_u64(&mut b)?));
                Some(Down::Cal(CalEvent { tick, name_hash, value, unit: take_u32(&mut b)?, param: take_u32(&mut b)? }))
            })(),
            ROSTER => (|| {
                let mut r = Roster::default();
                for x in &mut r.since_tick {
                    *x = take_u64(&mut b)?;
                }
                for x in r.pid.iter_mut().chain(r.prev_pid.iter_mut()) {
                    *x = take_u32(&mut b)?;
                }
                Some(Down::Roster(r))
            })(),
            END => Some(Down::End),
            STOP => Some(Down::Stop),
            _ => None,
        };
        match m {
            Some(m) if b.is_empty() => Ok(m),
            _ => Err(bad()),
        }
    }
}

impl<F: Frame> Up<F> {
    /// The message's bytes, in a buffer of their own (the link takes it).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(512);
        self.encode(&mut out);
        out
    }

    pub fn encode(&self, out: &mut Vec<u8>) {
        out.clear();
        match self {
            Up::Frame(f) => {
                out.push(FRAME);
                put_frame(f, out);
            }
            Up::Announce(a) => {
                out.push(ANNOUNCE);
                put_announce(a, out);
            }
            Up::Log(line) => {
                out.push(LOG);
                out.extend_from_slice(line.as_bytes());
            }
            Up::Exit { code, signal } => {
                out.push(EXIT);
                for v in [code, signal] {
                    out.push(u8::from(v.is_some()));
                    out.extend_from_slice(&v.unwrap_or(0).to_le_bytes());
                }
            }
        }
    }

    pub fn decode(bytes: &[u8]) -> Result<Up<F>, WireError> {
        let bad = || malformed("up", bytes);
        let (&tag, mut b) = bytes.split_first().ok_or_else(bad)?;
        let m = match tag {
            FRAME => take_frame::<F>(&mut b).map(Up::Frame),
            ANNOUNCE => take_announce(&mut b).map(|a| Up::Announce(Box::new(a))),
            LOG => {
                let line = String::from_utf8_lossy(b).into_owned();
                b = &[];
                Some(Up::Log(line))
            }
            EXIT => (|| {
                let mut v = [None; 2];
                for x in &mut v {
                    let some = take::<1>(&mut b)?[0] == 1;
                    let n = take_i32(&mut b)?;
                    *x = some.then_some(n);
                }
                Some(Up::Exit { code: v[0], signal: v[1] })
            })(),
            _ => None,
        };
        match m {
            Some(m) if b.is_empty() => Ok(m),
            _ => Err(bad()),
        }
    }
}

/// The launcher's request to an agent: start `binary` (a file of its units
/// dir) as `unit` of the run `prefix`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartRequest {
    pub wire_version: u32,
    /// The launcher's network's [`bus::INTERFACE_HASH`].
    pub interface_hash: u64,
    pub prefix: String,
    pub unit: String,
    /// A file name (or a path relative to the agent's units dir).
    pub binary: String,
    pub args: Vec<String>,
    /// The run file as the launcher wrote it (the agent rewrites its paths).
    pub run_toml: String,
    /// The vehicle file's text, and the cycle CSV's when it is not built in.
    pub vehicle_toml: String,
    pub cycle_csv: Option<String>,
    /// Started during the run (a restart): the unit speaks once named.
    pub restart: bool,
}

/// Why an agent refused: bad input (exit 2) or another build (exit 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Refusal {
    Input,
    Interface,
}

/// The agent's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StartReply {
    /// Started: the unit's PID on its host, the binary it runs.
    Started {
        pid: u32,
        binary: String,
    },
    Refused {
        why: Refusal,
        message: String,
    },
}

pub fn to_bytes<T: Serialize>(v: &T) -> Vec<u8> {
    postcard::to_stdvec(v).unwrap_or_default()
}

/// Bytes on the link that are not a message of this build.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct WireError(pub String);

impl From<WireError> for String {
    fn from(e: WireError) -> String {
        e.0
    }
}

pub fn from_bytes<'a, T: Deserialize<'a>>(b: &'a [u8], what: &str) -> Result<T, WireError> {
    postcard::from_bytes(b)
        .map_err(|e| WireError(format!("a malformed {what} ({} bytes: {e}): of another build?", b.len())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_goes_across_unchanged() {
        let mut f = BusFrames::default();
        f.sensors.tick = 123_456;
        f.sensors.vehicle_speed_mps = 12.345_678_9;
        f.mg2.torque_cmd_nm = -f64::MIN_POSITIVE;
        f.hvc.tick = 123_455;
        let mut buf = Vec::new();
        let roster = Roster { since_tick: [1, 2, 3, 4, 5, u64::MAX], pid: [7; 6], prev_pid: [9, 8, 7, 6, 5, 4] };
        let cal = CalEvent { tick: 77, name_hash: 0xdead_beef, value: 0.1 + 0.2, unit: 5, param: 0 };
        for m in [Down::Bus(Box::new(f)), Down::Cal(cal), Down::Roster(roster), Down::End, Down::Stop] {
            m.encode(&mut buf);
            assert_eq!(Down::decode(&buf), Ok(m.clone()));
            // a byte short or long is refused, not misread
            assert!(Down::decode(&buf[..buf.len() - 1]).is_err() || buf.len() == 1);
            buf.push(0);
            assert!(Down::decode(&buf).is_err());
        }
        let Down::Bus(back) = Down::decode(&{
            Down::Bus(Box::new(f)).encode(&mut buf);
            buf.clone()
        })
        .unwrap() else {
            panic!("not a bus frame")
        };
        assert_eq!(back.mg2.torque_cmd_nm.to_bits(), f.mg2.torque_cmd_nm.to_bits());
        let a = Announce::new(bus::UnitId::Mg2Ecu, 4242, "/units/mg2_ecu", "mg2_ecu 0.1.0");
        let ups: [Up<Mg2Cmd>; 5] = [
            Up::Frame(f.mg2),
            Up::Announce(Box::new(a)),
            Up::Log("mg2_ecu: hello".into()),
            Up::Exit { code: Some(3), signal: None },
            Up::Exit { code: None, signal: Some(9) },
        ];
        for m in ups {
            m.encode(&mut buf);
            let back = Up::<Mg2Cmd>::decode(&buf).unwrap();
            match (&m, &back) {
                (Up::Announce(x), Up::Announce(y)) => {
                    assert_eq!(
                        (x.pid, x.interface_hash, x.build(), x.binary()),
                        (y.pid, y.interface_hash, y.build(), y.binary())
                    )
                }
                _ => assert_eq!(format!("{m:?}"), format!("{back:?}")),
            }
        }
        assert!(Up::<Mg2Cmd>::decode(&[99, 1, 2]).unwrap_err().to_string().contains("another build"));
        assert!(Down::decode(&[]).is_err());
    }

    #[test]
    fn a_start_request_round_trips_and_garbage_is_refused() {
        let r = StartRequest {
            wire_version: WIRE_VERSION,
            interface_hash: bus::INTERFACE_HASH,
            prefix: "hev_1_0_1_".into(),
            unit: "mg2_ecu".into(),
            binary: "mg2_ecu".into(),
            args: vec![],
            run_toml: "x = 1".into(),
            vehicle_toml: String::new(),
            cycle_csv: None,
            restart: false,
        };
        assert_eq!(from_bytes::<StartRequest>(&to_bytes(&r), "request"), Ok(r));
        assert!(
            from_bytes::<StartRequest>(&[1, 2, 3], "start request").unwrap_err().to_string().contains("start request")
        );
    }
}
