//! What is fuzzed: every file the tool reads (cycle CSV, vehicle, network,
//! sweep, run and calibration files, MDF records) and the command-line
//! values that are more than a number (faults, swaps, durations). Each
//! target takes bytes and says whether they were accepted or refused; a
//! refusal must be a message naming the file (for a file), a panic is a
//! defect, and so is an accepted record whose values cannot all be read.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

/// What a target made of an input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    Accepted,
    Refused(String),
}

/// A parser under test: its name (also its corpus directory's), the file
/// extension its inputs take, its seeds and its check. `check` returns
/// `Err` for a defect other than a panic (a refusal without a message).
#[derive(Clone, Copy)]
pub struct Target {
    pub name: &'static str,
    pub ext: &'static str,
    pub seeds: fn(&Path) -> Vec<Vec<u8>>,
    pub check: fn(&[u8], &Path) -> Result<Verdict, String>,
}

impl std::fmt::Debug for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The corpus: inputs worth keeping (found by the fuzzer, or made by hand
/// for a case it should reach), replayed by `tests/corpus.rs`.
pub fn corpus_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz/corpus").join(target)
}

pub const TARGETS: [Target; 10] = [
    Target { name: "cycle", ext: "csv", seeds: cycle_seeds, check: check_cycle },
    Target { name: "vehicle", ext: "toml", seeds: vehicle_seeds, check: check_vehicle },
    Target { name: "network", ext: "toml", seeds: network_seeds, check: check_network },
    Target { name: "sweep", ext: "toml", seeds: sweep_seeds, check: check_sweep },
    Target { name: "run-file", ext: "toml", seeds: run_file_seeds, check: check_run_file },
    Target { name: "calibration", ext: "toml", seeds: calibration_seeds, check: check_calibration },
    Target { name: "mdf", ext: "mf4", seeds: mdf_seeds, check: check_mdf },
    Target { name: "fault-arg", ext: "txt", seeds: fault_seeds, check: check_fault },
    Target { name: "swap-arg", ext: "txt", seeds: swap_seeds, check: check_swap },
    Target { name: "duration-arg", ext: "txt", seeds: duration_seeds, check: check_duration },
];

/// The input as a file in `dir`, as the tool would be given it.
fn as_file(bytes: &[u8], dir: &Path, ext: &str) -> PathBuf {
    let p = dir.join(format!("input.{ext}"));
    // a new file each time: ext4 flushes a file truncated and written again
    // to the disk on close (auto_da_alloc), which made the fuzzing wait on
    // the disk for 60 % of its time
    let _ = std::fs::remove_file(&p);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// A file parser's verdict: a refusal must name the file.
fn file_verdict<T>(path: &Path, r: Result<T, input::InputError>) -> Result<Verdict, String> {
    match r {
        Ok(_) => Ok(Verdict::Accepted),
        Err(e) => {
            let m = e.to_string();
            let name = path.file_name().unwrap().to_string_lossy();
            if !m.contains(name.as_ref()) || m.trim_end().ends_with(':') {
                return Err(format!("a refusal that does not name the file or say why: `{m}`"));
            }
            Ok(Verdict::Refused(m))
        }
    }
}

/// A value's verdict: a refusal must say something.
fn value_verdict<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<Verdict, String> {
    match r.map_err(|e| e.to_string()) {
        Ok(_) => Ok(Verdict::Accepted),
        Err(m) if m.trim().len() < 8 => Err(format!("a refusal without a message: `{m}`")),
        Err(m) => Ok(Verdict::Refused(m)),
    }
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(root().join(rel)).unwrap()
}

fn cycle_seeds(_: &Path) -> Vec<Vec<u8>> {
    let udds = String::from_utf8(read("driver/cycles/udds.csv")).unwrap();
    let head: String = udds.lines().take(80).map(|l| format!("{l}\n")).collect();
    vec![
        head.into_bytes(),
        b"# a comment\ntime_s,speed_kmh\n0,0\n1,3.6\n2,7.2\n3,7.2\n4,0\n".to_vec(),
        b"speed_mps,time_s\n0,0\n1,0.5\n2,1.0\n".to_vec(),
    ]
}

fn check_cycle(b: &[u8], dir: &Path) -> Result<Verdict, String> {
    let p = as_file(b, dir, "csv");
    file_verdict(&p, driver::cycle::Cycle::load(&p))
}

fn vehicle_seeds(_: &Path) -> Vec<Vec<u8>> {
    vec![read("vehicles/seed-2013.toml"), read("vehicles/prius-2010.toml")]
}

fn check_vehicle(b: &[u8], dir: &Path) -> Result<Verdict, String> {
    let p = as_file(b, dir, "toml");
    file_verdict(&p, vehicle::Vehicle::load(&p))
}

fn network_seeds(_: &Path) -> Vec<Vec<u8>> {
    ["networks/udds.toml", "networks/udds-realtime.toml", "networks/udds-ecms.toml", "networks/udds-remote-mg2.toml"]
        .iter()
        .map(|f| read(f))
        .collect()
}

fn check_network(b: &[u8], dir: &Path) -> Result<Verdict, String> {
    let p = as_file(b, dir, "toml");
    file_verdict(&p, rig::network::Network::load(&p))
}

fn sweep_seeds(_: &Path) -> Vec<Vec<u8>> {
    let net = root().join("networks/udds.toml");
    let base = format!("network = \"{}\"\n", net.display());
    vec![
        String::from_utf8(read("networks/sweep-ecms.toml"))
            .unwrap()
            .replace("network = \"udds.toml\"", base.trim_end())
            .replace("../vehicles/", &format!("{}/vehicles/", root().display()))
            .into_bytes(),
        format!(
            "{base}combine = \"zip\"\nduration_s = 20\n[axes]\ninitial_soc_frac = [0.5, 0.6]\n\
             cycle = [\"udds\", \"hwfet\"]\n"
        )
        .into_bytes(),
        format!(
            "{base}limit = 10\n[axes]\nseed = {{ from = 1, count = 4 }}\n\
             [sample]\n\"driver.speed_kp_per_s\" = {{ uniform = [0.5, 2.0] }}\n"
        )
        .into_bytes(),
    ]
}

fn check_sweep(b: &[u8], dir: &Path) -> Result<Verdict, String> {
    let p = as_file(b, dir, "toml");
    file_verdict(&p, sweep::plan::Plan::load(&p))
}

fn run_file_seeds(dir: &Path) -> Vec<Vec<u8>> {
    let mut run = transport::run::RunFile::new(
        "hev_1_2_",
        Path::new("/tmp/hev-0/"),
        &root().join("vehicles/seed-2013.toml"),
        "udds",
        0.65,
        60_000,
        dir,
    );
    run.characteristics = Default::default();
    let p = dir.join("seed-run.toml");
    run.save(&p).unwrap();
    vec![std::fs::read(&p).unwrap()]
}

fn check_run_file(b: &[u8], dir: &Path) -> Result<Verdict, String> {
    let p = as_file(b, dir, "toml");
    file_verdict(&p, transport::run::RunFile::load(&p))
}

fn calibration_seeds(_: &Path) -> Vec<Vec<u8>> {
    vec![
        b"[[event]]\ntick = 30000\nunit = \"driver\"\nparam = \"speed_kp_per_s\"\nvalue = 1.0\n\n\
          [[event]]\ntick = 10000\nunit = \"mg1_ecu\"\nparam = \"speed_bandwidth_radps\"\nvalue = 120.0\n"
            .to_vec(),
    ]
}

fn check_calibration(b: &[u8], dir: &Path) -> Result<Verdict, String> {
    let p = as_file(b, dir, "toml");
    file_verdict(&p, input::calibration::load(&p))
}

/// Records `launch` writes: a short run with a calibration event (two data
/// groups), and the same run unfinished (its first bytes, as a killed run
/// leaves it).
fn mdf_seeds(dir: &Path) -> Vec<Vec<u8>> {
    let cal = dir.join("seed-cal.toml");
    std::fs::write(&cal, b"[[event]]\ntick = 100\nunit = \"driver\"\nparam = \"speed_kp_per_s\"\nvalue = 1.5\n")
        .unwrap();
    let out = dir.join("seed-run");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_launch"))
        .current_dir(root())
        .args(["run", "networks/udds.toml", "--in-process", "--duration", "0.3", "--raster-ms", "10", "-q"])
        .arg("--calibration")
        .arg(&cal)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "the seed record: {}", String::from_utf8_lossy(&o.stderr));
    let full = std::fs::read(out.join("record.mf4")).unwrap();
    let mut unfinished = full[..full.len() * 2 / 3].to_vec();
    unfinished[..8].copy_from_slice(b"UnFinMF ");
    vec![full, unfinished]
}

/// An accepted record must be readable throughout: every channel of every
/// record, the events, the header's properties, each row as frames.
fn check_mdf(b: &[u8], dir: &Path) -> Result<Verdict, String> {
    let p = as_file(b, dir, "mf4");
    let r = record::mdf::MdfReader::read(&p);
    if let Ok(f) = &r {
        let mut sum = 0.0;
        for i in 0..f.records() {
            for c in &f.channels {
                sum += f.value(c, i);
            }
            let _ = record::row_from_bytes(f.record(i));
        }
        if let Some(ev) = &f.events {
            for i in 0..ev.records() {
                for c in &ev.channels {
                    sum += ev.value(&c.name, i).unwrap_or(0.0);
                }
            }
        }
        let _ = (f.property("network"), f.property("vehicle"), sum);
    }
    file_verdict(&p, r)
}

fn fault_seeds(_: &Path) -> Vec<Vec<u8>> {
    ["mg2_ecu.kill_at_tick=5000", "hvc_ecu.delay_us=300", "mg1_ecu.drop_frac=0.01", "driver.stall_at_tick = 20"]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
}

/// A `--fault` value, as `launch run` takes it: parsed, set on a unit's
/// faults, the result checked.
fn check_fault(b: &[u8], _: &Path) -> Result<Verdict, String> {
    let s = String::from_utf8_lossy(b);
    value_verdict(rig::spec::parse_fault(&s).map_err(|e| e.to_string()).and_then(|(_, key, value)| {
        let f = rig::spec::with_fault(&Default::default(), &key, &value).map_err(|e| e.to_string())?;
        f.validate().map_err(|e| e.to_string())
    }))
}

fn swap_seeds(_: &Path) -> Vec<Vec<u8>> {
    vec![b"hvc_ecu=target/release/hvc_ecu_ecms".to_vec(), b" mg2_ecu = /bin/true".to_vec()]
}

fn check_swap(b: &[u8], _: &Path) -> Result<Verdict, String> {
    value_verdict(rig::spec::parse_swap(&String::from_utf8_lossy(b)))
}

fn duration_seeds(_: &Path) -> Vec<Vec<u8>> {
    vec![b"60".to_vec(), b"1e3".to_vec(), b"0.5".to_vec()]
}

fn check_duration(b: &[u8], _: &Path) -> Result<Verdict, String> {
    let s = String::from_utf8_lossy(b);
    let r = rig::spec::parse_duration(&s);
    if let Ok(v) = r
        && !(v.is_finite() && v > 0.0 && v <= driver::cycle::MAX_CYCLE_S)
    {
        return Err(format!("`{s}` accepted as {v} s"));
    }
    value_verdict(r)
}
