//! The socketcand protocol's pure part: a client's bytes cut into `< ... >`
//! messages (bounded: a message longer than [`MAX_MESSAGE`] characters, or
//! not ASCII, is malformed, never buffered without end), each parsed to a
//! [`Command`]; the server's `< frame ID SECS.USECS DATA >` lines.
//!
//! The handshake python-can's client makes: the server says `< hi >`, the
//! client `< open can0 >` (`< ok >`), `< rawmode >` (`< ok >`); then frames
//! go both ways, the client's as `< send ID LEN B0 B1 ... >` (hex).

use std::fmt::Write;

/// The longest message a client may send (a CAN FD `send` of 64 bytes is under 220).
pub const MAX_MESSAGE: usize = 256;

/// What a client asked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    Open(String),
    RawMode,
    /// A frame to put on the bus.
    Send {
        id: u32,
        extended: bool,
        data: Vec<u8>,
    },
    /// A socketcand command this server does not serve (bcmmode, isotpmode, add, ...).
    Unsupported(String),
    /// Not a command at all, and why.
    Malformed(String),
}

/// Cuts a client's bytes into messages.
#[derive(Debug, Default)]
pub struct Framer {
    buf: Vec<u8>,
    /// Inside a message that grew too long: skipped to its `>`.
    skipping: bool,
    /// In a run of bytes outside any message: skipped to the next `<`.
    stray: bool,
}

impl Framer {
    /// Feeds bytes; returns every whole message's command.
    pub fn feed(&mut self, bytes: &[u8]) -> Vec<Command> {
        let mut out = Vec::new();
        for &b in bytes {
            if self.skipping {
                if b == b'>' {
                    self.skipping = false;
                }
                continue;
            }
            if self.buf.is_empty() && b != b'<' {
                if !b.is_ascii_whitespace() && !self.stray {
                    out.push(Command::Malformed(format!("0x{b:02x} outside a message (every message is < ... >)")));
                    // the rest of this run of stray bytes is the same mistake
                    self.stray = true;
                }
                continue;
            }
            self.stray = false;
            self.buf.push(b);
            if b == b'>' {
                out.push(parse(&self.buf));
                self.buf.clear();
            } else if self.buf.len() > MAX_MESSAGE {
                out.push(Command::Malformed(format!("a message longer than {MAX_MESSAGE} characters")));
                self.buf.clear();
                self.skipping = true;
            }
        }
        out
    }
}

/// One `< ... >` message.
pub fn parse(msg: &[u8]) -> Command {
    let Ok(s) = std::str::from_utf8(msg) else { return Command::Malformed("not ASCII".into()) };
    if !s.is_ascii() {
        return Command::Malformed("not ASCII".into());
    }
    let Some(inner) = s.strip_prefix('<').and_then(|s| s.strip_suffix('>')) else {
        return Command::Malformed("not < ... >".into());
    };
    let mut words = inner.split_ascii_whitespace();
    match words.next() {
        None => Command::Malformed("an empty message".into()),
        Some("open") => match (words.next(), words.next()) {
            (Some(ch), None) => Command::Open(ch.to_string()),
            _ => Command::Malformed("open takes one bus name: < open can0 >".into()),
        },
        Some("rawmode") => Command::RawMode,
        Some("send") => send(words),
        Some(other) => Command::Unsupported(other.chars().take(32).collect()),
    }
}

fn send<'a>(mut words: impl Iterator<Item = &'a str>) -> Command {
    let usage = "send takes an identifier, a length and that many bytes, in hex: < send 123 2 AA BB >";
    let (Some(id), Some(len)) = (words.next(), words.next()) else { return Command::Malformed(usage.into()) };
    let hex = |w: &str, max: u32| u32::from_str_radix(w, 16).ok().filter(|v| *v <= max && w.len() <= 8);
    let extended = id.len() > 3;
    let Some(id) = hex(id, if extended { 0x1FFF_FFFF } else { 0x7FF }) else {
        return Command::Malformed(format!("{id:.16}: not an identifier (3 hex digits, or 8 for an extended one)"));
    };
    let Some(len) = hex(len, 64) else {
        return Command::Malformed(format!("{len:.16}: not a length of 0 to 64 (hex 40)"));
    };
    let mut data = Vec::new();
    for w in words {
        match u8::from_str_radix(w, 16) {
            Ok(b) if w.len() <= 2 => data.push(b),
            _ => return Command::Malformed(format!("{w:.16}: not a byte in hex")),
        }
    }
    if data.len() != len as usize {
        return Command::Malformed(format!("a length of {len} and {} bytes", data.len()));
    }
    Command::Send { id, extended, data }
}

/// `< frame 100 12.345678 0011AABB >`: a frame for the client (standard identifiers as 3 hex digits, which is how
/// python-can tells them from extended ones).
pub fn frame_line(out: &mut String, id: u32, time_s: f64, data: &[u8]) {
    let secs = time_s.max(0.0);
    let whole = secs.trunc() as u64;
    let micros = ((secs - secs.trunc()) * 1e6).round().min(999_999.0) as u64;
    let _ = write!(out, "< frame {id:03X} {whole}.{micros:06} ");
    for b in data {
        let _ = write!(out, "{b:02X}");
    }
    out.push_str(" >");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_handshake_and_a_send_parse() {
        let mut f = Framer::default();
        let got = f.feed(b"< open can0 >< rawmode >\n< send 2ff 2 a BB >< send 1ABCDEF0 0  >");
        assert_eq!(
            got,
            vec![
                Command::Open("can0".into()),
                Command::RawMode,
                Command::Send { id: 0x2FF, extended: false, data: vec![0x0A, 0xBB] },
                Command::Send { id: 0x1ABC_DEF0, extended: true, data: vec![] },
            ]
        );
        // a message cut across reads
        assert!(f.feed(b"< send 10").is_empty());
        assert_eq!(f.feed(b"0 1 7 >"), vec![Command::Send { id: 0x100, extended: false, data: vec![7] }]);
    }

    #[test]
    fn hostile_input_is_malformed_and_bounded() {
        let mut f = Framer::default();
        let bad = |c: &Command| matches!(c, Command::Malformed(_));
        assert!(f.feed(b"< send 800 1 00 >").iter().all(bad), "an 11-bit identifier is at most 7FF");
        assert!(f.feed(b"< send 100 2 00 >").iter().all(bad));
        assert!(f.feed(b"< send 100 41 >").iter().all(bad));
        assert!(f.feed(b"< send 100 1 1FF >").iter().all(bad));
        assert!(f.feed(b"< >").iter().all(bad));
        assert!(f.feed("< open caf\u{e9} >".as_bytes()).iter().all(bad));
        assert_eq!(f.feed(b"< bcmmode >"), vec![Command::Unsupported("bcmmode".into())]);
        // a message without end: one error, and nothing kept past the bound
        let long = vec![b'a'; 100_000];
        let mut all = f.feed(b"<");
        all.extend(f.feed(&long));
        assert_eq!(all.len(), 1);
        assert!(bad(&all[0]));
        assert!(f.buf.is_empty());
        // stray bytes: one error for the run of them; the next message parses
        let got = f.feed(b"> garbage < rawmode >");
        assert!(bad(&got[0]) && got.len() == 2 && got[1] == Command::RawMode, "{got:?}");
    }

    #[test]
    fn frames_are_written_as_python_can_reads_them() {
        let mut s = String::new();
        frame_line(&mut s, 0x100, 12.3456789, &[0, 0x11, 0xAB]);
        assert_eq!(s, "< frame 100 12.345679 0011AB >");
    }
}
