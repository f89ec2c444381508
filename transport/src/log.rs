//! The logs of the units and the launcher: `tracing`, to stderr (a unit's
//! stderr is its log file under the run's `logs/`), one line per event,
//! `<process>: <message>`, with `warning: ` or `error: ` before those.
//!
//! What each level is for:
//!
//! | level | for |
//! |---|---|
//! | error | why this process stops with a failure |
//! | warn | something went wrong and the run goes on: a unit lost or refused, a fault injected, a late process stopped, a setting the OS refused |
//! | info | what happened to the run: a unit restarted, announced, handed over, rejoined, replaced |
//! | debug | details for diagnosing: connections, roster publications, clean-up |
//! | trace | per tick; nothing in the 1 kHz loop logs unless a change happens |
//!
//! `HEV_LOG` sets the level (`error`, `warn`, `info`, `debug`, `trace` or
//! `off`; default `info`). A command's own result (the summary, the
//! message a failed command exits with) is its output, not a log line.

use std::fmt;

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::format::Writer;
use tracing_subscriber::fmt::{FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::registry::LookupSpan;

/// The variable that sets the level.
pub const LEVEL_ENV: &str = "HEV_LOG";

struct Line {
    process: &'static str,
}

impl<S, N> FormatEvent<S, N> for Line
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(&self, ctx: &FmtContext<'_, S, N>, mut w: Writer<'_>, event: &Event<'_>) -> fmt::Result {
        // zenoh's chatter (its sessions opening and closing) only when diagnosing
        let m = event.metadata();
        if *m.level() > Level::WARN && m.target().starts_with("zenoh") && level() < Level::DEBUG {
            return Ok(());
        }
        write!(w, "{}: ", self.process)?;
        match *event.metadata().level() {
            Level::ERROR => w.write_str("error: ")?,
            Level::WARN => w.write_str("warning: ")?,
            _ => {}
        }
        if m.target().starts_with("zenoh_link_tls") && *m.level() == Level::WARN {
            // a refused TLS handshake: zenoh's text, said for what it is here
            let mut text = String::new();
            ctx.field_format().format_fields(Writer::new(&mut text), event)?;
            let why = text.trim_end_matches(". Hint: increase the system open file limit.");
            if why.len() < text.len() {
                return writeln!(w, "refused a TLS client before reading anything from it: {why}");
            }
            w.write_str(&text)?;
            return writeln!(w);
        }
        ctx.field_format().format_fields(w.by_ref(), event)?;
        writeln!(w)
    }
}

/// The level `HEV_LOG` asks for (`info` when unset or not a level).
pub fn level() -> tracing_subscriber::filter::LevelFilter {
    use tracing_subscriber::filter::LevelFilter;
    match std::env::var(LEVEL_ENV).map(|v| v.to_ascii_lowercase()).as_deref() {
        Ok("off") => LevelFilter::OFF,
        Ok("error") => LevelFilter::ERROR,
        Ok("warn") => LevelFilter::WARN,
        Ok("debug") => LevelFilter::DEBUG,
        Ok("trace") => LevelFilter::TRACE,
        _ => LevelFilter::INFO,
    }
}

/// Standard error that never fails: a unit's stderr is its log file, and a
/// full disk must not end the unit (or hide why it ended) by a panic on a
/// log line. What cannot be written is lost; the run goes on or reports
/// its end another way (the plant: on its stdout pipe to the launcher).
#[derive(Debug, Clone, Copy)]
pub struct LossyStderr;

impl std::io::Write for LossyStderr {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let _ = std::io::stderr().write_all(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let _ = std::io::stderr().flush();
        Ok(())
    }
}

/// Sends this process's log lines to stderr, named `process`. Once per
/// process; a second call changes nothing.
pub fn init(process: &'static str) {
    let _ = tracing_subscriber::fmt()
        .with_writer(|| LossyStderr)
        .with_max_level(level())
        .with_ansi(false)
        .event_format(Line { process })
        .try_init();
    // iceoryx2 logs to stderr at Info; the units report what matters themselves
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
}
