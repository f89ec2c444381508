//! A process the launcher started: in its own process group (so stopping it
//! stops whatever it started, a wrapper script's children too), its stderr
//! in its log file; stopped by signalling that group, and only that group.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;

use crate::failure::Failure;

/// How long a process gets between SIGTERM and SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(2);
/// Lines of a failed process's stderr to show.
pub const TAIL_LINES: usize = 12;

/// How a unit's process is started: the run's first, or during the run (a
/// restart of a lost unit, or a swap). A process started during the run
/// speaks only once the launcher's roster names it, and injects no one-shot
/// faults (they were the first process's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    First,
    Restart,
    Swap,
}

/// What to start.
#[derive(Debug)]
pub struct Spawn<'a> {
    /// What the process is, in messages ("mg2_ecu", "the ping-pong peer").
    pub name: &'a str,
    pub binary: &'a Path,
    pub args: Vec<String>,
    /// Its stderr goes here (created); `None`: this process's stderr.
    pub log: Option<&'a Path>,
    pub stdout: Stdio,
    pub env: Vec<(&'static str, String)>,
}

impl<'a> Spawn<'a> {
    /// A unit of a run: `BINARY [ARGS] --run RUN_FILE`, stderr into `log`.
    pub fn unit(
        name: &'a str,
        binary: &'a Path,
        args: &[String],
        run_file: &Path,
        log: &'a Path,
        start: Start,
    ) -> Self {
        let mut args = args.to_vec();
        args.extend(["--run".to_string(), run_file.display().to_string()]);
        let during = if start == Start::First { "0" } else { "1" };
        Spawn {
            name,
            binary,
            args,
            log: Some(log),
            stdout: Stdio::null(),
            env: vec![(unit_main::RESTART_ENV, during.to_string())],
        }
    }
}

/// A started process.
#[derive(Debug)]
pub struct Child {
    name: String,
    binary: PathBuf,
    log: Option<PathBuf>,
    child: std::process::Child,
    status: Option<ExitStatus>,
    started: Instant,
    /// What it said on stdout as `error: ...`.
    said: Arc<Mutex<Vec<String>>>,
}

impl Child {
    pub fn spawn(s: Spawn<'_>) -> Result<Child, Failure> {
        let stderr = match s.log {
            Some(p) => Stdio::from(File::create(p).with_context(|| format!("creating {}", p.display()))?),
            None => Stdio::inherit(),
        };
        let child = Command::new(s.binary)
            .envs(s.env.iter().map(|(k, v)| (*k, v.as_str())))
            .process_group(0)
            .args(&s.args)
            .stdin(Stdio::null())
            .stdout(s.stdout)
            .stderr(stderr)
            .spawn()
            .map_err(|e| Failure::Input(format!("{}: cannot start {}: {e}", s.name, s.binary.display())))?;
        Ok(Child {
            name: s.name.to_string(),
            binary: s.binary.to_path_buf(),
            log: s.log.map(Path::to_path_buf),
            child,
            status: None,
            started: Instant::now(),
            said: Arc::default(),
        })
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn binary(&self) -> &Path {
        &self.binary
    }

    pub fn log(&self) -> Option<&Path> {
        self.log.as_deref()
    }

    /// How long ago it was started.
    pub fn age(&self) -> Duration {
        self.started.elapsed()
    }

    /// Its exit status, once it has ended (reaped).
    pub fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// Its exit status as last polled.
    pub fn status(&self) -> Option<ExitStatus> {
        self.status
    }

    /// Its exit status, waiting up to `limit` for it to end.
    pub fn wait_for(&mut self, limit: Duration) -> Option<ExitStatus> {
        let t = Instant::now();
        while self.poll().is_none() && t.elapsed() < limit {
            std::thread::sleep(Duration::from_millis(5));
        }
        self.status
    }

    /// Its stdout, line by line (when started with `Stdio::piped()`); the
    /// lines that say `error: ...` are kept for [`Child::failure`] too (a
    /// unit whose log is on a full disk can still say why it ended).
    pub fn stdout_lines(&mut self) -> Option<mpsc::Receiver<String>> {
        let out = self.child.stdout.take()?;
        let (tx, rx) = mpsc::channel();
        let said = Arc::clone(&self.said);
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if let Some(e) = line.strip_prefix("error: ") {
                    said.lock().unwrap_or_else(|e| e.into_inner()).push(e.to_string());
                }
                // (after `ready` nobody listens: the errors are still kept)
                let _ = tx.send(line);
            }
        });
        Some(rx)
    }

    fn signal_group(&self, s: Signal) {
        // also when the process itself is gone: what it started may not be
        let _ = kill(Pid::from_raw(-(self.pid() as i32)), s);
    }

    /// Ends its process group at once (SIGKILL) and reaps it.
    pub fn kill(&mut self) {
        self.signal_group(Signal::SIGKILL);
        if self.poll().is_none() {
            self.status = self.child.wait().ok();
        }
    }

    /// Asks its process group to end (SIGTERM), then ends it (SIGKILL)
    /// after [`STOP_GRACE`].
    pub fn stop(&mut self) {
        stop_all([self]);
    }

    /// The last `n` non-empty lines of its log.
    pub fn tail(&self, n: usize) -> Vec<String> {
        self.log.as_deref().map(|l| tail(l, n)).unwrap_or_default()
    }

    /// "; last lines of its stderr (LOG):" and them, each an indented line;
    /// empty when the log is (or there is none).
    pub fn stderr_tail(&self) -> String {
        let (Some(log), lines) = (&self.log, self.tail(TAIL_LINES)) else {
            return String::new();
        };
        if lines.is_empty() {
            return String::new();
        }
        let mut s = format!("; last lines of its stderr ({}):", log.display());
        for l in lines {
            s.push_str("\n    ");
            s.push_str(&l);
        }
        s
    }

    /// "mg2_ecu (pid 7, /x/mg2_ecu) exited with status 1 WHEN; last lines of its stderr (...):".
    pub fn failure(&self, status: &ExitStatus, when: &str) -> String {
        let msg = format!("{} (pid {}, {}) {} {when}", self.name, self.pid(), self.binary.display(), describe(status));
        let said = self.said.lock().unwrap_or_else(|e| e.into_inner()).join("; ");
        match (&self.log, self.stderr_tail()) {
            (Some(_), t) if t.is_empty() && !said.is_empty() => format!("{msg}: {said}"),
            (Some(_), t) if t.is_empty() => msg + "; its stderr is empty",
            (_, t) => msg + &t,
        }
    }
}

/// Sends SIGTERM to every child's process group, waits up to
/// [`STOP_GRACE`] for them, then SIGKILLs the groups still there.
pub fn stop_all<'a>(children: impl IntoIterator<Item = &'a mut Child>) {
    let mut children: Vec<&mut Child> = children.into_iter().collect();
    for c in children.iter() {
        c.signal_group(Signal::SIGTERM);
    }
    let t0 = Instant::now();
    while t0.elapsed() < STOP_GRACE && children.iter_mut().any(|c| c.poll().is_none()) {
        std::thread::sleep(Duration::from_millis(10));
    }
    for c in children.iter_mut() {
        c.kill();
    }
}

/// "exited with status 3", "was killed by signal 9 (SIGKILL)".
pub fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(s)) => {
            let name = Signal::try_from(s).map(|s| s.as_str().to_string()).unwrap_or_else(|_| format!("signal {s}"));
            format!("was killed by signal {s} ({name})")
        }
        _ => "ended".to_string(),
    }
}

/// The last `n` non-empty lines of a log.
pub fn tail(path: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].iter().map(|s| s.to_string()).collect()
}
