//! One page's WebSocket: a frame every [`PERIOD`] (its layout's envelopes,
//! displays and the run's state), and what the page asks (its view, a
//! calibration, another layout). Each page is a thread of its own: a slow
//! page's frames wait in its connection's bounded buffer, the frames due
//! meanwhile are dropped (and counted), and a page gone for
//! [`GONE_AFTER`] is closed. Nothing a page does waits on the run.

use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Deserialize;
use serde_json::json;
use tungstenite::protocol::{Role, WebSocketConfig};
use tungstenite::{Message, WebSocket};

use crate::layout::Layout;
use crate::source::lock;
use crate::state::{Desk, View};

/// A frame to each page this often.
pub const PERIOD: Duration = Duration::from_millis(100);
/// A page that has taken nothing for this long is closed.
const GONE_AFTER: Duration = Duration::from_secs(10);
/// What a page's connection may hold unsent (a few frames).
const WRITE_BUFFER: usize = 4 << 20;

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum Ask {
    /// How the page looks: live or paused at `end_tick`, zoomed, its
    /// plotters' widths (instrument index -> pixels).
    View {
        live: bool,
        #[serde(default)]
        end_tick: u64,
        #[serde(default = "one")]
        zoom: f64,
        /// (keys are texts: JSON's; an internally tagged enum cannot read them as numbers)
        #[serde(default)]
        widths: std::collections::BTreeMap<String, usize>,
    },
    Calibrate {
        id: u64,
        name: String,
        value: serde_json::Value,
    },
    Layout {
        text: String,
        #[serde(default)]
        name: String,
    },
}

fn one() -> f64 {
    1.0
}

fn is_timeout(e: &tungstenite::Error) -> bool {
    matches!(e, tungstenite::Error::Io(io) if matches!(io.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut))
}

/// A number, from a number or a text (an input field's).
fn number(v: &serde_json::Value) -> Result<f64, String> {
    match v {
        serde_json::Value::Number(n) => n.as_f64().ok_or_else(|| format!("`{n}` is not a number")),
        serde_json::Value::String(s) => s.trim().parse::<f64>().map_err(|_| format!("`{}` is not a number", s.trim())),
        other => Err(format!("`{other}` is not a number")),
    }
}

/// What the page asked, answered (`None`: nothing to answer).
fn answer(desk: &Mutex<Desk>, view: &mut View, text: &str) -> Option<serde_json::Value> {
    let ask: Ask = match serde_json::from_str(text) {
        Ok(a) => a,
        Err(e) => return Some(json!({"type": "error", "reason": format!("the desk did not understand: {e}")})),
    };
    match ask {
        Ask::View { live, end_tick, zoom, widths } => {
            view.live = live;
            view.end_tick = end_tick;
            view.zoom = if zoom.is_finite() { zoom.clamp(1.0, 1e5) } else { 1.0 };
            view.widths = widths.into_iter().filter_map(|(k, w)| Some((k.parse::<usize>().ok()?, w))).collect();
            None
        }
        Ask::Calibrate { id, name, value } => {
            let done = number(&value).and_then(|v| lock(desk).calibrate(&name, v));
            Some(match done {
                Ok(()) => json!({"type": "calibration", "id": id, "ok": true, "name": name}),
                Err(reason) => json!({"type": "calibration", "id": id, "ok": false, "name": name, "reason": reason}),
            })
        }
        Ask::Layout { text, name } => {
            let mut d = lock(desk);
            let name = if name.is_empty() { "(loaded)".to_string() } else { name };
            Some(match Layout::parse(&text, &name, &d.characteristics) {
                Ok(l) => {
                    d.keep_layout(&l);
                    view.layout = l.clone();
                    json!({"type": "layout", "ok": true, "layout": l})
                }
                Err(e) => json!({"type": "layout", "ok": false, "reason": e.to_string()}),
            })
        }
    }
}

fn send(ws: &mut WebSocket<TcpStream>, v: &serde_json::Value) -> Result<(), tungstenite::Error> {
    ws.send(Message::text(v.to_string()))
}

/// Serves one page until it goes or `stop` is set.
pub fn serve(stream: TcpStream, desk: Arc<Mutex<Desk>>, stop: Arc<AtomicBool>) {
    let _ = stream.set_read_timeout(Some(Duration::from_millis(25)));
    let _ = stream.set_write_timeout(Some(Duration::from_millis(50)));
    let _ = stream.set_nodelay(true);
    let cfg = WebSocketConfig::default().max_write_buffer_size(WRITE_BUFFER).max_message_size(Some(1 << 20));
    let mut ws = WebSocket::from_raw_socket(stream, Role::Server, Some(cfg));
    let (mut view, hello) = {
        let mut d = lock(&desk);
        d.stats.sessions += 1;
        let hello = json!({"type": "hello", "layout": d.layout, "mode": d.mode, "characteristics": d.characteristics});
        (View::new(d.layout.clone()), hello)
    };
    let mut pending = send(&mut ws, &hello).is_err();
    let mut next = Instant::now();
    let mut last_taken = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(t)) => {
                if let Some(a) = answer(&desk, &mut view, t.as_str()) {
                    pending |= send(&mut ws, &a).is_err();
                }
            }
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(e) if is_timeout(&e) => {}
            Err(_) => break,
        }
        if pending {
            match ws.flush() {
                Ok(()) => (pending, last_taken) = (false, Instant::now()),
                Err(e) if is_timeout(&e) => {}
                Err(_) => break,
            }
        }
        if pending && last_taken.elapsed() > GONE_AFTER {
            break;
        }
        let now = Instant::now();
        if now < next {
            continue;
        }
        next += PERIOD;
        if pending {
            // the page has not taken the last frame: this one is dropped
            lock(&desk).stats.frames_dropped += 1;
            continue;
        }
        let frame = lock(&desk).frame(&view);
        let Ok(head) = serde_json::to_string(&frame) else { break };
        let sent = ws.write(Message::text(head)).and_then(|_| ws.send(Message::binary(frame.envelopes())));
        match sent {
            Ok(()) => last_taken = Instant::now(),
            Err(e) if is_timeout(&e) => pending = true,
            Err(_) => break,
        }
        lock(&desk).stats.frames_sent += 1;
        if now > next + PERIOD {
            next = now + PERIOD;
        }
    }
    let _ = ws.close(None);
    let _ = ws.flush();
}
