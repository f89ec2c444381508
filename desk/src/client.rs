//! A page without a browser: what `launch bench network --web` measures
//! the desk with. It connects as a page does, asks for frames `width`
//! columns wide on every plotter, and takes them until told to stop.

use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use serde_json::json;
use tungstenite::Message;

use crate::layout::Layout;

/// The bench's layout: plotters of `n` frame fields (the sensors' first
/// ones after the tick), four a plotter.
pub fn bench_layout(n: usize) -> Result<Layout, crate::LayoutError> {
    let names: Vec<String> =
        <bus::Sensors as bus::Frame>::FIELDS.iter().skip(1).take(n).map(|f| format!("sensors.{}", f.name)).collect();
    let mut text = String::from("title = \"bench\"\ncolumns = 2\n");
    for chunk in names.chunks(4) {
        let quoted: Vec<String> = chunk.iter().map(|n| format!("\"{n}\"")).collect();
        text.push_str(&format!("[[instrument]]\nkind = \"plotter\"\nsignals = [{}]\n", quoted.join(", ")));
    }
    Layout::parse(&text, "(the bench's)", &[])
}

/// What a page took.
#[derive(Debug, Clone, Copy, Default)]
pub struct Taken {
    pub frames: u64,
    pub bytes: u64,
}

/// Watches the desk at `addr` as a page `width` pixels wide per plotter, until `stop`.
pub fn watch(addr: SocketAddr, width: usize, stop: &AtomicBool) -> Result<Taken, String> {
    let stream = TcpStream::connect(addr).map_err(|e| format!("connecting to the desk at {addr}: {e}"))?;
    let (mut ws, _) = tungstenite::client(format!("ws://{addr}/ws"), stream.try_clone().map_err(|e| e.to_string())?)
        .map_err(|e| format!("the desk's WebSocket: {e}"))?;
    stream.set_read_timeout(Some(Duration::from_millis(100))).map_err(|e| e.to_string())?;
    let mut taken = Taken::default();
    let mut asked = false;
    while !stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(t)) => {
                taken.bytes += t.len() as u64;
                let v: serde_json::Value = serde_json::from_str(t.as_str()).map_err(|e| e.to_string())?;
                match v["type"].as_str() {
                    Some("frame") => taken.frames += 1,
                    Some("hello") if !asked => {
                        let none = Vec::new();
                        let widths: serde_json::Map<String, serde_json::Value> = v["layout"]["instruments"]
                            .as_array()
                            .unwrap_or(&none)
                            .iter()
                            .enumerate()
                            .filter(|(_, i)| i["kind"] == "plotter")
                            .map(|(i, _)| (i.to_string(), json!(width)))
                            .collect();
                        let view = json!({"type": "view", "live": true, "widths": widths});
                        ws.send(Message::text(view.to_string())).map_err(|e| e.to_string())?;
                        asked = true;
                    }
                    _ => {}
                }
            }
            Ok(Message::Binary(b)) => taken.bytes += b.len() as u64,
            Ok(Message::Close(_)) => break,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => break,
            Err(e) => return Err(format!("the desk's WebSocket: {e}")),
        }
    }
    let _ = ws.close(None);
    Ok(taken)
}
