//! One client: the socketcand handshake (`< hi >`, `< open BUS >`,
//! `< rawmode >`), then its frames out (a writer thread from its bounded
//! queue) and its commands in. Before raw mode a bad command is answered
//! `< error ... >`; in raw mode (where python-can reads every message as a
//! frame) it is counted and logged, and the client goes on.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, Sender, sync_channel};
use std::time::Duration;

use bus::UnitId;
use canbus::Layout;
use canbus::socketcand::{Command, Framer};
use transport::messages::FrameOverride;

use crate::{QUEUE_BATCHES, Shared, Stats};

/// Refusals logged in words per client; the rest are counted.
const SAY_AT_MOST: u32 = 5;

pub(crate) fn refuse(mut stream: TcpStream, why: &str) {
    let _ = stream.write_all(format!("< error {why} >").as_bytes());
}

/// What a client's `send` of `id` would set, or why it may not.
fn override_of(
    layout: &Layout,
    overridable: &[UnitId],
    id: u32,
    extended: bool,
    data: &[u8],
) -> Result<FrameOverride, String> {
    if extended {
        return Err(format!("0x{id:08x}: an extended identifier; the network's messages are standard (11-bit)"));
    }
    let Some(m) = layout.by_id(id) else {
        return Err(format!("0x{id:03x} is none of the network's messages (launch dbc lists them)"));
    };
    let unit = m.sender();
    if unit == UnitId::Plant {
        return Err(format!("0x{id:03x} ({}) is the plant's sensors: only a controller's frame can be sent", m.name));
    }
    if !overridable.contains(&unit) {
        return Err(format!(
            "0x{id:03x} ({}) is {}'s, which the network file does not let be overridden from CAN ([units.{}] can_override = true)",
            m.name,
            unit.name(),
            unit.name()
        ));
    }
    if data.len() != m.len {
        return Err(format!("0x{id:03x} ({}) has {} bytes, not {}", m.name, m.len, data.len()));
    }
    let mut o = FrameOverride { frame_index: m.frame as u32, can_id: id, ..FrameOverride::default() };
    for (field, v) in m.decode(data).filter(|(f, _)| *f != 0) {
        o.fields_mask |= 1 << field;
        o.values[field] = v;
    }
    Ok(o)
}

/// Sends a raw-mode client its queue until the queue is closed (the server's end) or the client is gone.
fn write_frames(mut out: TcpStream, queue: Receiver<(Arc<Vec<u8>>, u64)>, shared: &Shared) {
    // after the `< ok >` of raw mode, on its own: python-can reads the handshake's answers one read each
    std::thread::sleep(Duration::from_millis(20));
    let _ = out.set_write_timeout(Some(Duration::from_secs(5)));
    for (batch, frames) in queue {
        if out.write_all(&batch).is_err() {
            break;
        }
        Stats::add(&shared.stats.frames_sent, frames);
    }
    shared.writers.fetch_sub(1, Ordering::Relaxed);
}

/// Serves one connection until it closes or the server stops.
pub(crate) fn serve(stream: TcpStream, shared: &Arc<Shared>, overrides: &Sender<FrameOverride>) {
    let peer = stream.peer_addr().map(|a| a.to_string()).unwrap_or_else(|_| "a client".into());
    let _ = stream.set_read_timeout(Some(Duration::from_millis(100)));
    let _ = stream.set_nodelay(true);
    let Ok(mut reply) = stream.try_clone() else { return };
    if reply.write_all(b"< hi >").is_err() {
        return;
    }
    let layout = Layout::new(shared.config.bus);
    let mut framer = Framer::default();
    let (mut opened, mut raw, mut said) = (false, false, 0u32);
    let say = |what: &str, said: &mut u32| {
        *said += 1;
        if *said <= SAY_AT_MOST {
            tracing::warn!("the CAN server: {peer}: {what}");
        } else if *said == SAY_AT_MOST + 1 {
            tracing::warn!("the CAN server: {peer}: more refused (counted in the summary)");
        }
    };
    let mut buf = [0u8; 4096];
    let mut stream = stream;
    while !shared.stop.load(Ordering::Relaxed) {
        let n = match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => continue,
            Err(_) => break,
        };
        for c in framer.feed(&buf[..n]) {
            let answer = |reply: &mut TcpStream, text: &str| {
                let _ = reply.write_all(text.as_bytes());
            };
            match c {
                Command::Open(_) if !opened && !raw => {
                    opened = true;
                    answer(&mut reply, "< ok >");
                }
                Command::RawMode if opened && !raw => {
                    let (tx, rx) = sync_channel(QUEUE_BATCHES);
                    let (Ok(out), Ok(end)) = (stream.try_clone(), stream.try_clone()) else { return };
                    answer(&mut reply, "< ok >");
                    shared.writers.fetch_add(1, Ordering::Relaxed);
                    let s = shared.clone();
                    if std::thread::Builder::new()
                        .name("can-writer".into())
                        .spawn(move || write_frames(out, rx, &s))
                        .is_err()
                    {
                        shared.writers.fetch_sub(1, Ordering::Relaxed);
                        return;
                    }
                    shared.hub.lock().push((tx, end));
                    raw = true;
                }
                Command::Send { id, extended, data } if raw => {
                    match override_of(&layout, &shared.config.overridable, id, extended, &data) {
                        Ok(o) => {
                            Stats::add(&shared.stats.overrides, 1);
                            let _ = overrides.send(o);
                        }
                        Err(why) => {
                            Stats::add(&shared.stats.refused, 1);
                            say(&format!("refused: {why}"), &mut said);
                        }
                    }
                }
                other => {
                    let why = match &other {
                        Command::Unsupported(c) => {
                            Stats::add(&shared.stats.unsupported, 1);
                            format!("`{c}` is not served here (open, rawmode and send are)")
                        }
                        Command::Malformed(why) => {
                            Stats::add(&shared.stats.malformed, 1);
                            why.clone()
                        }
                        _ => {
                            Stats::add(&shared.stats.malformed, 1);
                            "out of order: the handshake is < open can0 > then < rawmode >, then < send ... >".into()
                        }
                    };
                    say(&why, &mut said);
                    if !raw {
                        answer(&mut reply, &format!("< error {} >", why.replace(['<', '>'], "'")));
                    }
                }
            }
        }
    }
}
