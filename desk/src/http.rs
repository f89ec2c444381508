//! The desk's HTTP: a request's head, the token and Origin checks, the
//! page's files and the WebSocket upgrade. One request a connection
//! (`Connection: close`), on plain `std::net`: a desk has a handful of
//! pages, each a thread.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// The most bytes a request's head may have.
const MAX_HEAD: usize = 16 * 1024;
const MAX_HEADERS: usize = 48;

/// The page's files, built in.
pub const INDEX_HTML: &str = include_str!("../page/index.html");
pub const DESK_JS: &str = include_str!("../page/desk.js");
pub const DESK_CSS: &str = include_str!("../page/desk.css");

/// A request's head: what the desk looks at.
#[derive(Debug, Default)]
pub struct Request {
    pub method: String,
    pub path: String,
    pub query: String,
    pub headers: Vec<(String, String)>,
}

impl Request {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }

    /// A query parameter's value (`?token=...`).
    pub fn param(&self, name: &str) -> Option<&str> {
        self.query.split('&').filter_map(|kv| kv.split_once('=')).find(|(k, _)| *k == name).map(|(_, v)| v)
    }

    /// The token it carries: `?token=`, or `Authorization: Bearer`.
    pub fn token(&self) -> Option<&str> {
        self.param("token")
            .or_else(|| self.header("authorization").and_then(|v| v.strip_prefix("Bearer ")).map(str::trim))
    }

    /// Whether it asks for a WebSocket.
    pub fn is_upgrade(&self) -> bool {
        self.header("upgrade").is_some_and(|v| v.eq_ignore_ascii_case("websocket"))
    }

    /// A browser's WebSocket from a page of another site: its Origin is
    /// not this server's (`http://` + the Host it asked). A client that
    /// sends no Origin is not a browser page (a browser always sends one).
    pub fn foreign_origin(&self) -> bool {
        match (self.header("origin"), self.header("host")) {
            (None, _) => false,
            (Some(o), Some(h)) => !(o.eq_ignore_ascii_case(&format!("http://{h}"))),
            (Some(_), None) => true,
        }
    }
}

/// Reads a request's head (up to its blank line).
pub fn read_request(s: &mut TcpStream) -> Result<Request, String> {
    s.set_read_timeout(Some(Duration::from_secs(5))).map_err(|e| e.to_string())?;
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 2048];
    loop {
        let n = s.read(&mut chunk).map_err(|e| format!("reading the request: {e}"))?;
        if n == 0 {
            return Err("the connection closed before its request".into());
        }
        buf.extend_from_slice(&chunk[..n]);
        if buf.windows(4).any(|w| w == b"\r\n\r\n") {
            break;
        }
        if buf.len() > MAX_HEAD {
            return Err("a request head over 16 KiB".into());
        }
    }
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut req = httparse::Request::new(&mut headers);
    match req.parse(&buf) {
        Ok(httparse::Status::Complete(_)) => {}
        Ok(httparse::Status::Partial) => return Err("an incomplete request".into()),
        Err(e) => return Err(format!("a malformed request: {e}")),
    }
    let target = req.path.unwrap_or("/");
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    Ok(Request {
        method: req.method.unwrap_or("").to_string(),
        path: path.to_string(),
        query: query.to_string(),
        headers: req
            .headers
            .iter()
            .map(|h| (h.name.to_string(), String::from_utf8_lossy(h.value).into_owned()))
            .collect(),
    })
}

/// Writes a whole response and ends the connection.
pub fn respond(s: &mut TcpStream, status: &str, content_type: &str, body: &[u8]) {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nCache-Control: no-store\r\n\
         X-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        body.len()
    );
    let _ = s.set_write_timeout(Some(Duration::from_secs(5)));
    let _ = s.write_all(head.as_bytes()).and_then(|_| s.write_all(body)).and_then(|_| s.flush());
}

/// A text response.
pub fn text(s: &mut TcpStream, status: &str, body: &str) {
    respond(s, status, "text/plain; charset=utf-8", body.as_bytes());
}

/// Accepts the WebSocket upgrade (RFC 6455's handshake).
pub fn accept_upgrade(s: &mut TcpStream, req: &Request) -> Result<(), String> {
    let key = req.header("sec-websocket-key").ok_or("a WebSocket upgrade without Sec-WebSocket-Key")?;
    if req.header("sec-websocket-version") != Some("13") {
        return Err("a WebSocket upgrade of a version other than 13".into());
    }
    let accept = tungstenite::handshake::derive_accept_key(key.trim().as_bytes());
    let head = format!(
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: {accept}\r\n\r\n"
    );
    s.write_all(head.as_bytes()).and_then(|_| s.flush()).map_err(|e| format!("answering the upgrade: {e}"))
}

/// Compares two tokens in time independent of where they differ.
pub fn same_token(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

/// A fresh random token (128 bits from the kernel, as hex).
pub fn new_token() -> Result<String, String> {
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut b))
        .map_err(|e| format!("reading /dev/urandom for the desk's token: {e}"))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn req(headers: &[(&str, &str)], query: &str) -> Request {
        Request {
            method: "GET".into(),
            path: "/ws".into(),
            query: query.into(),
            headers: headers.iter().map(|(a, b)| (a.to_string(), b.to_string())).collect(),
        }
    }

    #[test]
    fn origins_and_tokens() {
        let host = ("Host", "10.0.0.2:8765");
        assert!(!req(&[host, ("Origin", "http://10.0.0.2:8765")], "").foreign_origin());
        assert!(req(&[host, ("Origin", "http://evil.example")], "").foreign_origin());
        assert!(req(&[host, ("Origin", "null")], "").foreign_origin());
        assert!(!req(&[host], "").foreign_origin());
        assert_eq!(req(&[], "a=1&token=abc").token(), Some("abc"));
        assert_eq!(req(&[("Authorization", "Bearer xyz")], "").token(), Some("xyz"));
        assert!(same_token("abc", "abc") && !same_token("abc", "abd") && !same_token("abc", "ab"));
        let t = new_token().unwrap();
        assert_eq!(t.len(), 32);
        assert_ne!(t, new_token().unwrap());
    }
}
