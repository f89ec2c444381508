//! Helpers the integration tests share.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::sync::{Mutex, RwLock, RwLockReadGuard, RwLockWriteGuard};
use std::time::{Duration, Instant};

pub mod golden;

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A test-only build of a unit (`test_builds`: `mg2_ecu_other_interface`,
/// `driver_other_gain`), built on demand in this workspace's target
/// directory with the tests' own profile: only the crates its feature
/// changes are compiled again (`scripts/test` builds both first).
pub fn alt_build(bin: &str) -> PathBuf {
    static BUILD: Mutex<()> = Mutex::new(());
    let _g = BUILD.lock().unwrap_or_else(|e| e.into_inner());
    let feature = match bin {
        "mg2_ecu_other_interface" => "other-interface",
        "driver_other_gain" => "other-gain",
        other => panic!("no test build {other}"),
    };
    let dir = PathBuf::from(env!("CARGO_BIN_EXE_launch")).parent().unwrap().to_path_buf();
    let profile = match dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => "dev".to_string(),
        Some(p) => p.to_string(),
        None => "dev".to_string(),
    };
    let built = dir.join(bin);
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(root())
        .args(["build", "-q", "-p", "test_builds", "--features", feature, "--bin", bin, "--profile", &profile])
        .output()
        .unwrap();
    assert!(out.status.success(), "building {bin}: {}", String::from_utf8_lossy(&out.stderr));
    built.canonicalize().unwrap()
}

/// The workspace's build of a unit binary (`cargo test --workspace` builds
/// them next to `launch`).
pub fn unit_binary(name: &str) -> PathBuf {
    let launch = PathBuf::from(env!("CARGO_BIN_EXE_launch"));
    let p = launch.parent().unwrap().join(name);
    assert!(p.exists(), "{} is not built: run `cargo test --workspace` (it builds every unit)", p.display());
    p
}

/// Files and directories named with a run's prefix in `/dev/shm` and (at
/// any depth) under the launcher's iceoryx2 root.
pub fn leftovers(prefix: &str) -> Vec<PathBuf> {
    leftovers_in(prefix, &iox_root())
}

/// [`leftovers`] with the iceoryx2 root `root`.
pub fn leftovers_in(prefix: &str, root: &Path) -> Vec<PathBuf> {
    fn walk(d: &Path, prefix: &str, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).into_iter().flatten().filter_map(|e| e.ok()) {
            let p = e.path();
            if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(p.clone());
            }
            if p.is_dir() && d != Path::new("/dev/shm") {
                walk(&p, prefix, out);
            }
        }
    }
    let mut out = Vec::new();
    walk(Path::new("/dev/shm"), prefix, &mut out);
    walk(root, prefix, &mut out);
    out
}

/// The tests of this binary run side by side (each network in its own
/// iceoryx2 root: nothing of one reaches another), but for those that need
/// the machine to themselves: real time on 2 cores, "within 2 s", the
/// second host (one network namespace for the machine). Every test holds
/// one side of this gate for its run.
static GATE: RwLock<()> = RwLock::new(());

/// A test that may run beside others.
pub fn shared() -> RwLockReadGuard<'static, ()> {
    GATE.read().unwrap_or_else(|e| e.into_inner())
}

/// A test that needs the machine to itself (its timing, or a fixture of the whole machine).
pub fn alone() -> RwLockWriteGuard<'static, ()> {
    GATE.write().unwrap_or_else(|e| e.into_inner())
}

/// This test's iceoryx2 root: one per test (by its thread's name, which
/// libtest gives each test), short enough for iceoryx2's socket paths. Every
/// `launch` a test starts through [`launch_cmd`] runs its networks there
/// (`HEV_IOX_ROOT`), so tests side by side never touch each other's files.
pub fn iox_root() -> PathBuf {
    let name = std::thread::current().name().unwrap_or("main").to_string();
    let h = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    PathBuf::from(format!("/tmp/hevt-{}-{:08x}", std::process::id(), h as u32))
}

/// `launch` in the workspace root, with this test's iceoryx2 root.
pub fn launch_cmd() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_launch"));
    c.current_dir(root()).env(rig::iox_root::ROOT_ENV, iox_root());
    c
}

/// How long the long tiers run: `HEV_TEST_SCALE` (default 0.1; `.ci/run`
/// sets 1, the counts the hardening asked for: the soak's minute, the 50
/// killed runs; the fuzz harness reads it too, 100,000 inputs a target at 1).
pub fn scale() -> f64 {
    std::env::var("HEV_TEST_SCALE").ok().and_then(|s| s.parse::<f64>().ok()).filter(|s| *s > 0.0).unwrap_or(0.1)
}

/// `full` scaled by [`scale`], at least `least`.
pub fn scaled(full: u64, least: u64) -> u64 {
    ((full as f64 * scale()).round() as u64).max(least)
}

/// A run in this process that goes on until it is stopped: UDDS held at
/// its end for a day of ticks (its record allowed to grow past the limit).
pub const ENDLESS_IN_PROCESS: [&str; 9] =
    ["run", "networks/udds.toml", "--in-process", "--duration", "100000", "--hold-end", "--max-record-gb", "10", "-q"];

/// Runs this crate's `launch` in the workspace root (with this test's iceoryx2 root).
pub fn launch(args: &[&str]) -> Output {
    launch_cmd().args(args).output().unwrap()
}

/// What a run printed, stdout then stderr.
pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A test's own directory, `<tmp>/launch-<tag>-<pid>-<name>`: made empty,
/// and removed when the test is done with it, failed or not; kept (and
/// named) only when the test fails and `KEEP_SCRATCH=1` asks for a look.
#[derive(Debug)]
pub struct Scratch(PathBuf);

/// Whether a scratch directory stays: its test failed and `KEEP_SCRATCH=1`.
pub fn keeps_scratch(failed: bool, keep_scratch: Option<&str>) -> bool {
    failed && keep_scratch == Some("1")
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let failed = std::thread::panicking();
        if keeps_scratch(failed, std::env::var("KEEP_SCRATCH").ok().as_deref()) {
            eprintln!("kept {} (the test failed; KEEP_SCRATCH=1)", self.0.display());
            return;
        }
        let _ = std::fs::remove_dir_all(&self.0);
        if failed {
            eprintln!("removed {} (KEEP_SCRATCH=1 keeps a failed test's scratch)", self.0.display());
        }
    }
}

pub fn scratch(tag: &str, name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("launch-{tag}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    Scratch(d)
}

/// A run directory's summary.json.
pub fn summary(dir: &Path) -> record::Summary {
    record::summary::read_json(dir).unwrap()
}

/// A JSON file.
pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Writes `dir/name`, a network of the seed vehicle (by absolute path)
/// with `body` after the vehicle line; returns its path.
pub fn network_file(dir: &Path, name: &str, body: &str) -> PathBuf {
    let path = dir.join(name);
    let vehicle = root().join("vehicles/seed-2013.toml");
    std::fs::write(&path, format!("vehicle = \"{}\"\n{body}", vehicle.display())).unwrap();
    path
}

/// PIDs of the processes whose command line names `needle`.
pub fn pids_with(needle: &str) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().filter_map(|e| e.ok()) {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else { continue };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else { continue };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(needle) {
            out.push((pid, cmd));
        }
    }
    out
}

pub fn wait_for(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !f() {
        assert!(t0.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn kill(pid: u32, sig: nix::sys::signal::Signal) {
    let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(pid as i32), sig);
}

pub fn wait_child(child: &mut Child, timeout: Duration) -> std::process::ExitStatus {
    let t0 = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(t0.elapsed() < timeout, "the launcher did not end within {timeout:?}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A child that is killed (SIGKILL, by its PID) if the test ends before
/// it does: a failed assertion leaves no run behind.
#[derive(Debug)]
pub struct Guard(pub Child);

impl std::ops::Deref for Guard {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Guard {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// A Python with asammdf: `HEV_PYTHON`, else `.venv/bin/python` (created if
/// missing, which needs PyPI; `.ci/run` creates it first).
pub fn python_with_asammdf() -> PathBuf {
    if let Ok(p) = std::env::var("HEV_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = root().join(".venv");
    let py = venv.join("bin/python");
    let has = |py: &Path| {
        Command::new(py).args(["-c", "import asammdf"]).output().map(|o| o.status.success()).unwrap_or(false)
    };
    if !has(&py) {
        let st = Command::new("python3").arg("-m").arg("venv").arg(&venv).status().unwrap();
        assert!(st.success(), "creating {}", venv.display());
        let st = Command::new(venv.join("bin/pip")).args(["install", "-q", "asammdf>=8,<9"]).status().unwrap();
        assert!(st.success(), "installing asammdf into {}", venv.display());
    }
    py
}

/// `scripts/two-hosts ARGS` (as root), its agent starting the units of this
/// test build.
pub fn two_hosts(args: &[&str]) -> Output {
    let build = Path::new(env!("CARGO_BIN_EXE_launch")).parent().unwrap().to_path_buf();
    Command::new(root().join("scripts/two-hosts")).env("HEV_BUILD_DIR", build).args(args).output().unwrap()
}

/// The tests' venv's Python (pyxcp, asammdf, ...: `scripts/test` makes it).
pub fn venv_python() -> PathBuf {
    root().join(".venv/bin/python")
}

/// The iceoryx2 prefix of the run in `dir` (its run file's).
pub fn prefix_of(dir: &Path) -> String {
    transport::run::RunFile::load(&dir.join("run.toml")).unwrap().iceoryx_prefix
}
