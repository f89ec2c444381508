//! Controllers no one here wrote in Rust, as units of real networks: MG2's
//! controller as a C library (`cc` against `launch bindings c`'s header),
//! as an FMI 2.0 FMU built by pythonfmu from Python, and as an FMI 3.0 FMU
//! built from C source with fmpy's template and cmake. Each is a port of
//! the Rust unit that computes in the same order, so each run's record is
//! the Rust unit's, bit for bit; then calibration, swaps, and every bad
//! input and run-time fault with the message it must show.
//!
//! The sources are in `launch/tests/foreign/`; what they build goes to
//! `<target>/<profile>/foreign-fixtures/` (built once per test binary).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use record::mdf::{MdfFile, MdfReader};

use crate::common;
use common::{launch, scratch, text};

/// MG2's parameters for the C library (the seed vehicle's, as
/// `vehicles/seed-2013.toml` gives them).
const MG2_PARAMS: &str = "params = { pole_pairs_count = 4, pm_flux_linkage_wb = 0.050, d_inductance_h = 0.00015, \
     q_inductance_h = 0.00030, max_current_a = 520.0, max_torque_nm = 140.0, max_power_w = 43000.0, max_speed_rpm = 8700.0 }";

/// The C-source FMU's variables are C identifiers: mapped to the fields.
const C_FMU_MAP: &str = r#"
[units.mg2_ecu.fmu_map]
mg2_speed_radps = "sensors.mg2_speed_radps"
mg2_phase_a_current_a = "sensors.mg2_phase_a_current_a"
mg2_phase_b_current_a = "sensors.mg2_phase_b_current_a"
mg2_phase_c_current_a = "sensors.mg2_phase_c_current_a"
mg2_rotor_angle_rad = "sensors.mg2_rotor_angle_rad"
dc_bus_voltage_v = "sensors.dc_bus_voltage_v"
fault_bits = "sensors.fault_bits"
mg2_torque_req_nm = "hvc.mg2_torque_req_nm"
d_current_ref_a = "mg2.d_current_ref_a"
q_current_ref_a = "mg2.q_current_ref_a"
torque_cmd_nm = "mg2.torque_cmd_nm"
d_current_meas_a = "mg2.d_current_meas_a"
q_current_meas_a = "mg2.q_current_meas_a"
torque_est_nm = "mg2.torque_est_nm"
speed_target_radps = "mg2.speed_target_radps"
torque_limit_nm = "mg2.torque_limit_nm"
control_mode_enum = "mg2.control_mode_enum"
derate_flag = "mg2.derate_flag"
"#;

fn sources() -> PathBuf {
    common::root().join("launch/tests/foreign")
}

fn fixtures() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_BIN_EXE_launch")).parent().unwrap().join("foreign-fixtures");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The tests' venv's tool (pythonfmu, fmpy's cmake): `scripts/test` makes
/// the venv with them; a plain `cargo test` adds them if missing (PyPI).
pub(crate) fn venv_bin(name: &str) -> PathBuf {
    static READY: OnceLock<PathBuf> = OnceLock::new();
    let py = READY.get_or_init(|| {
        let py = common::python_with_asammdf();
        let has = Command::new(&py).args(["-c", "import pythonfmu, fmpy, cmake, iceoryx2"]).output();
        if !has.is_ok_and(|o| o.status.success()) {
            let pip = py.parent().unwrap().join("pip");
            let specs = ["pythonfmu==0.7.0", "fmpy==0.3.32", "cmake", "iceoryx2==0.10.0"];
            run_ok(
                Command::new(pip).args(["install", "-q"]).args(specs),
                "installing pythonfmu, fmpy, cmake, iceoryx2",
            );
        }
        py
    });
    py.parent().unwrap().join(name)
}

fn run_ok(c: &mut Command, what: &str) {
    let o = c.output().unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(o.status.success(), "{what}: {}", text(&o));
}

/// `launch bindings c` and `python`, into the fixtures.
fn bindings() -> &'static Path {
    static B: OnceLock<PathBuf> = OnceLock::new();
    B.get_or_init(|| {
        let d = fixtures().join("bindings");
        for lang in ["c", "python"] {
            let o = launch(&["bindings", lang, "--out", d.to_str().unwrap()]);
            assert!(o.status.success(), "{}", text(&o));
        }
        d
    })
}

/// Compiles C `source` into the shared library `out` with the contract's
/// header and `defines`.
fn cc(source: &Path, out: &Path, defines: &[&str]) -> PathBuf {
    let mut c = Command::new("cc");
    c.args(["-std=c11", "-O2", "-ffp-contract=off", "-Wall", "-Werror", "-fPIC", "-shared"])
        .arg("-I")
        .arg(bindings())
        .arg("-I")
        .arg(sources())
        .args(defines)
        .arg(source)
        .arg("-o")
        .arg(out)
        .arg("-lm");
    run_ok(&mut c, &format!("cc {}", source.display()));
    out.to_path_buf()
}

/// MG2's C library (`defines`: a faulty build's).
fn c_library(name: &str, defines: &[&str]) -> PathBuf {
    cc(&sources().join("mg2_lib.c"), &fixtures().join(name), defines)
}

fn libmg2() -> &'static Path {
    static L: OnceLock<PathBuf> = OnceLock::new();
    L.get_or_init(|| c_library("libmg2.so", &[]))
}

/// The pythonfmu FMU (FMI 2.0) of `mg2_pi.py`.
fn pythonfmu_fmu() -> &'static Path {
    static F: OnceLock<PathBuf> = OnceLock::new();
    F.get_or_init(|| {
        let d = fixtures().join("pythonfmu");
        std::fs::create_dir_all(&d).unwrap();
        run_ok(
            Command::new(venv_bin("pythonfmu"))
                .args(["build", "-f"])
                .arg(sources().join("mg2_pi.py"))
                // its project file: the controller it wraps
                .arg(sources().join("mg2_core.py"))
                .arg("-d")
                .arg(&d),
            "pythonfmu build",
        );
        d.join("Mg2Pi.fmu")
    })
}

/// The C-source FMU (FMI 3.0) fmpy's template and cmake build.
fn c_source_fmu() -> &'static Path {
    static F: OnceLock<PathBuf> = OnceLock::new();
    F.get_or_init(|| {
        let out = fixtures().join("Mg2C.fmu");
        let bin = venv_bin("python");
        let path = format!("{}:{}", bin.parent().unwrap().display(), std::env::var("PATH").unwrap_or_default());
        run_ok(
            Command::new(&bin).arg(sources().join("make_c_fmu.py")).arg(&out).env("PATH", path),
            "make_c_fmu.py (fmpy's template, cmake)",
        );
        out
    })
}

fn mdf(dir: &Path) -> MdfFile {
    MdfReader::read(&dir.join("record.mf4")).unwrap()
}

/// Where two records differ: `None` if bit for bit the same.
fn difference(a: &MdfFile, b: &MdfFile) -> Option<String> {
    if a.records() != b.records() {
        return Some(format!("{} records against {}", a.records(), b.records()));
    }
    let i = (0..a.records()).find(|&i| a.record(i) != b.record(i))?;
    let ch: Vec<&str> = a
        .channels
        .iter()
        .filter(|c| a.value(c, i).to_bits() != b.value(c, i).to_bits())
        .map(|c| c.name.as_str())
        .collect();
    Some(format!("first at record {i}, in {ch:?}"))
}

/// A network of the seed vehicle over UDDS, every tick recorded.
fn network(dir: &Path, name: &str, duration_s: u32, units: &str) -> PathBuf {
    common::network_file(
        dir,
        name,
        &format!("cycle = \"udds\"\ninitial_soc_frac = 0.65\nraster_ms = 1\nduration_s = {duration_s}\n{units}"),
    )
}

fn run(net: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["run", net.to_str().unwrap(), "-q", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    launch(&args)
}

/// The Rust units' record of `duration_s` (in one process: the network's,
/// bit for bit, as `network.rs` checks).
fn rust_record(dir: &Path, duration_s: u32, extra: &[&str]) -> MdfFile {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let net = network(dir, &format!("rust{n}.toml"), duration_s, "");
    let out = dir.join(format!("rust{n}"));
    let mut args = vec!["--in-process"];
    args.extend_from_slice(extra);
    let o = run(&net, &out, &args);
    assert!(o.status.success(), "{}", text(&o));
    mdf(&out)
}

#[test]
fn a_c_library_port_of_mg2_records_what_the_rust_unit_records_bit_for_bit() {
    let _g = common::shared();
    let s = scratch("foreign", "clib");
    let lib = libmg2();
    let net =
        network(&s, "lib.toml", 120, &format!("[units.mg2_ecu]\nlibrary = \"{}\"\n{MG2_PARAMS}\n", lib.display()));
    let o = run(&net, &s.join("lib"), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let sum = common::summary(&s.join("lib"));
    assert_eq!(sum.trace_violation_ticks, 0);
    // the unit announced the library as its build
    let rust = rust_record(&s, 120, &[]);
    assert_eq!(difference(&mdf(&s.join("lib")), &rust), None);
}

#[test]
fn an_fmi3_fmu_from_c_source_with_fmpy_maps_its_variables_and_records_bit_for_bit() {
    let _g = common::shared();
    let s = scratch("foreign", "cfmu");
    let fmu = c_source_fmu();
    let net = network(&s, "cfmu.toml", 120, &format!("[units.mg2_ecu]\nfmu = \"{}\"\n{C_FMU_MAP}", fmu.display()));
    let o = run(&net, &s.join("cfmu"), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let log = std::fs::read_to_string(s.join("cfmu/logs/mg2_ecu.log")).unwrap();
    assert!(log.contains("(Mg2C "), "announces the model and its token: {log}");
    let rust = rust_record(&s, 120, &[]);
    assert_eq!(difference(&mdf(&s.join("cfmu")), &rust), None);
}

#[test]
#[ignore = "long tier, scripts/test runs it: a pythonfmu FMU over the whole UDDS, twice (about 6 min of CPU)"]
fn a_pythonfmu_fmu_follows_udds_and_its_record_repeats_bit_for_bit() {
    let _g = common::shared();
    let s = scratch("foreign", "pythonfmu");
    let fmu = pythonfmu_fmu();
    // the whole cycle at the default raster, then a stretch at every tick twice
    let full = common::network_file(
        &s,
        "full.toml",
        &format!("cycle = \"udds\"\ninitial_soc_frac = 0.65\n[units.mg2_ecu]\nfmu = \"{}\"\n", fmu.display()),
    );
    let o = run(&full, &s.join("full"), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let sum = common::summary(&s.join("full"));
    assert_eq!(sum.trace_violation_ticks, 0, "UDDS followed within the EPA band");
    assert!(sum.ticks >= 1_369_000, "{}", sum.ticks);
    let net = network(&s, "py.toml", 120, &format!("[units.mg2_ecu]\nfmu = \"{}\"\n", fmu.display()));
    for out in ["a", "b"] {
        let o = run(&net, &s.join(out), &[]);
        assert!(o.status.success(), "{}", text(&o));
    }
    assert_eq!(difference(&mdf(&s.join("a")), &mdf(&s.join("b"))), None, "run to run");
    // and, computing in the Rust unit's order, the Rust unit's record
    assert_eq!(difference(&mdf(&s.join("a")), &rust_record(&s, 120, &[])), None, "against the Rust unit");
}

#[test]
fn an_fmu_parameter_is_a_characteristic_calibrated_at_its_tick_as_the_rust_units() {
    let _g = common::shared();
    let s = scratch("foreign", "fmucal");
    let fmu = c_source_fmu();
    let units = format!("[units.mg2_ecu]\nfmu = \"{}\"\n{C_FMU_MAP}", fmu.display());
    let net = network(&s, "cal.toml", 30, &units);
    // the A2L lists it, with the FMU's start value
    let a2l = s.join("cal.a2l");
    let o = launch(&["a2l", net.to_str().unwrap(), "--out", a2l.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let a = std::fs::read_to_string(&a2l).unwrap();
    assert!(a.contains("mg2_ecu.torque_trim_gain_per_s"), "the FMU's tunable parameter is a characteristic");
    // the same calibration event for the FMU and for the Rust unit: the same record
    let events = s.join("events.toml");
    std::fs::write(
        &events,
        "[[event]]\ntick = 9000\nunit = \"mg2_ecu\"\nparam = \"torque_trim_gain_per_s\"\nvalue = 120.0\n",
    )
    .unwrap();
    let e = events.to_str().unwrap();
    let o = run(&net, &s.join("fmu"), &["--calibration", e]);
    assert!(o.status.success(), "{}", text(&o));
    let rust = rust_record(&s, 30, &["--calibration", e]);
    assert_eq!(difference(&mdf(&s.join("fmu")), &rust), None);
    // and it made a difference, from its tick on (once the trim runs, as the car moves)
    let plain = rust_record(&s, 30, &[]);
    let first = (0..rust.records()).find(|&i| rust.record(i) != plain.record(i));
    assert!(first.is_some_and(|i| i >= 9000), "first difference at {first:?}");
    // a parameter of the network file is set before initialisation: the gain from tick 0
    let with = format!(
        "[units.mg2_ecu]\nfmu = \"{}\"\nparams = {{ torque_trim_gain_per_s = 120.0 }}\n{C_FMU_MAP}",
        fmu.display()
    );
    let net = network(&s, "param.toml", 30, &with);
    let o = run(&net, &s.join("param"), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let o = launch(&["a2l", net.to_str().unwrap(), "--out", a2l.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(difference(&mdf(&s.join("param")), &plain).is_some());
}

#[test]
fn compare_swaps_the_rust_mg2_for_an_fmu_and_prints_the_table() {
    let _g = common::shared();
    let s = scratch("foreign", "compare");
    let fmu = c_source_fmu();
    let net = network(&s, "cmp.toml", 20, &format!("[units.mg2_ecu]\n{C_FMU_MAP}"));
    let swap = format!("mg2_ecu={}", fmu.display());
    let o =
        launch(&["compare", net.to_str().unwrap(), "--swap", &swap, "-q", "--out", s.join("cmp").to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let out = text(&o);
    assert!(out.contains("fuel") && out.contains("Mg2C"), "the usual table, the FMU named: {out}");
    let j = common::json(&s.join("cmp/compare.json"));
    assert!(j.to_string().contains("fuel"), "{j}");
}

/// A zip of `files` (name, contents) at `path`.
fn zip(path: &Path, files: &[(&str, &[u8])]) {
    let dir = path.with_extension("d");
    let _ = std::fs::remove_dir_all(&dir);
    for (name, body) in files {
        let p = dir.join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(&p, body).unwrap();
    }
    let names: Vec<&str> = files.iter().map(|(n, _)| *n).collect();
    let py = common::python_with_asammdf();
    let script = "import sys, zipfile\nz = zipfile.ZipFile(sys.argv[1], 'w')\nfor n in sys.argv[3:]: z.write(sys.argv[2] + '/' + n, n)\nz.close()";
    run_ok(Command::new(py).args(["-c", script]).arg(path).arg(&dir).args(names), "zipping");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The pythonfmu FMU's description with `edit` applied, as a new FMU (its
/// binary and resources kept).
fn edited_fmu(dir: &Path, name: &str, edit: impl Fn(String) -> String) -> PathBuf {
    let out = dir.join(name);
    let py = common::python_with_asammdf();
    let script = "import sys, zipfile\nsrc, dst = zipfile.ZipFile(sys.argv[1]), zipfile.ZipFile(sys.argv[2], 'w')\n\
                  for i in src.infolist():\n    d = src.read(i.filename)\n    if i.filename == 'modelDescription.xml': d = open(sys.argv[3], 'rb').read()\n    dst.writestr(i, d)\ndst.close()";
    let xml = dir.join(format!("{name}.xml"));
    let read =
        "import sys, zipfile\nsys.stdout.write(zipfile.ZipFile(sys.argv[1]).read('modelDescription.xml').decode())";
    let o = Command::new(&py).args(["-c", read]).arg(pythonfmu_fmu()).output().unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let original = String::from_utf8(o.stdout).unwrap();
    let edited = edit(original.clone());
    assert_ne!(edited, original, "{name}: the edit changed nothing");
    std::fs::write(&xml, edited).unwrap();
    run_ok(Command::new(py).args(["-c", script]).arg(pythonfmu_fmu()).arg(&out).arg(&xml), "editing the FMU");
    out
}

/// Runs `net` expecting it refused before tick 0: the launcher's status and
/// what it printed.
fn refused(net: &Path, out: &Path) -> (i32, String) {
    let o = run(net, out, &[]);
    assert!(!o.status.success(), "{}", text(&o));
    (o.status.code().unwrap_or(-1), text(&o))
}

fn fmu_net(dir: &Path, name: &str, fmu: &Path) -> PathBuf {
    network(dir, name, 5, &format!("[units.mg2_ecu]\nfmu = \"{}\"\n", fmu.display()))
}

#[test]
fn fmus_that_cannot_be_hosted_are_refused_before_tick_0_naming_the_file_and_what_is_wrong() {
    let _g = common::shared();
    let s = scratch("foreign", "badfmu");
    let v2 = |body: &str| {
        format!(
            r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="{{1}}"><CoSimulation modelIdentifier="m"/><ModelVariables>{body}</ModelVariables></fmiModelDescription>"#
        )
    };
    let not_zip = s.join("text.fmu");
    std::fs::write(&not_zip, "hello").unwrap();
    let no_desc = s.join("nodesc.fmu");
    zip(&no_desc, &[("readme.txt", b"x")]);
    let bad_xml = s.join("badxml.fmu");
    zip(&bad_xml, &[("modelDescription.xml", b"<fmiModelDescription fmiVersion=\"2.0\"")]);
    let v1 = s.join("v1.fmu");
    zip(&v1, &[("modelDescription.xml", br#"<fmiModelDescription fmiVersion="1.0" modelName="M" guid="g"/>"#)]);
    let me = s.join("me.fmu");
    let me_xml = r#"<fmiModelDescription fmiVersion="2.0" modelName="M" guid="g"><ModelExchange modelIdentifier="m"/><ModelVariables/></fmiModelDescription>"#;
    zip(&me, &[("modelDescription.xml", me_xml.as_bytes())]);
    let win = s.join("win.fmu");
    zip(&win, &[("modelDescription.xml", v2("").as_bytes()), ("binaries/win64/m.dll", b"MZ")]);
    let source_only = s.join("src.fmu");
    zip(&source_only, &[("modelDescription.xml", v2("").as_bytes()), ("sources/m.c", b"int x;")]);
    // the pythonfmu FMU's description, one thing wrong in each
    let after = |x: &str, name: &str, old: &str, new: &str| {
        let i = x.find(&format!("name=\"{name}\"")).unwrap();
        let j = i + x[i..].find(old).unwrap();
        format!("{}{new}{}", &x[..j], &x[j + old.len()..])
    };
    let rpm = edited_fmu(&s, "rpm.fmu", |x| after(&x, "sensors.mg2_speed_radps", "<Real ", "<Real unit=\"rpm\" "));
    let int_out = edited_fmu(&s, "int.fmu", |x| after(&x, "mg2.torque_cmd_nm", "<Real/>", "<Integer/>"));
    let input_out = edited_fmu(&s, "causality.fmu", |x| {
        after(&x, "mg2.derate_flag", "causality=\"output\"", "causality=\"input\"")
    });
    let cases: Vec<(&Path, &str)> = vec![
        (&not_zip, "not an FMU: it is not a zip archive"),
        (&no_desc, "not an FMU: the archive has no modelDescription.xml"),
        (&bad_xml, "modelDescription.xml does not parse"),
        (&v1, "fmiVersion \"1.0\" is not supported: the unit host runs FMI 2.0 and FMI 3.0 co-simulation FMUs"),
        (&me, "a model-exchange-only FMU"),
        (&win, "no binary for this platform: the FMU has no binaries/linux64/m.so (it has binaries for win64)"),
        (&source_only, "it has no binaries at all: a source-only FMU must be built first"),
        (&rpm, "variable `sensors.mg2_speed_radps` is in rpm, but sensors.mg2_speed_radps is in rad/s"),
        (&int_out, "variable `mg2.torque_cmd_nm` is an Integer, but mg2.torque_cmd_nm is a f64 field: it needs a Real"),
        (&input_out, "mg2.derate_flag is not produced"),
    ];
    for (i, (fmu, want)) in cases.iter().enumerate() {
        let net = fmu_net(&s, &format!("bad{i}.toml"), fmu);
        let (code, out) = refused(&net, &s.join(format!("out{i}")));
        assert_eq!(code, 2, "{}: bad input: {out}", fmu.display());
        assert!(out.contains(want), "{}: wanted `{want}` in: {out}", fmu.display());
        assert!(out.contains(&fmu.display().to_string()), "names the file: {out}");
        assert!(!s.join(format!("out{i}/record.mf4")).exists(), "refused before anything started");
    }
    // the map's and the parameters' mistakes
    let net = network(
        &s,
        "map.toml",
        5,
        &format!("[units.mg2_ecu]\nfmu = \"{}\"\nfmu_map = {{ nope = \"sensors.tick\" }}\n", pythonfmu_fmu().display()),
    );
    let (_, out) = refused(&net, &s.join("map"));
    assert!(out.contains("fmu_map: the FMU has no variable `nope`"), "{out}");
    let net = network(
        &s,
        "par.toml",
        5,
        &format!("[units.mg2_ecu]\nfmu = \"{}\"\nparams = {{ kp = 1.0 }}\n", pythonfmu_fmu().display()),
    );
    let (_, out) = refused(&net, &s.join("par"));
    assert!(out.contains("params: `kp` is not a parameter of the FMU (it has pole_pairs_count"), "{out}");
}

/// A C source file, compiled against the contract into `dir/name`.
fn c_lib_from(dir: &Path, name: &str, body: &str) -> PathBuf {
    let src = dir.join(format!("{name}.c"));
    let mut f = std::fs::File::create(&src).unwrap();
    writeln!(f, "#include <stddef.h>\n#include \"hev_contract.h\"\n{body}").unwrap();
    cc(&src, &dir.join(name), &[])
}

fn lib_net(dir: &Path, name: &str, lib: &Path, params: &str) -> PathBuf {
    network(dir, name, 5, &format!("[units.mg2_ecu]\nlibrary = \"{}\"\n{params}\n", lib.display()))
}

#[test]
fn libraries_that_cannot_be_hosted_end_the_unit_with_status_2_before_tick_0() {
    let _g = common::shared();
    let s = scratch("foreign", "badlib");
    let no_step = c_lib_from(
        &s,
        "libnostep.so",
        "HEV_EXPORT_INTERFACE_HASH(mg2_ecu);\nvoid *hev_mg2_ecu_init(const hev_param *p, size_t n, char *e, size_t l) { (void)p; (void)n; (void)e; (void)l; return (void *)1; }",
    );
    let other_unit = c_lib_from(
        &s,
        "libmg1.so",
        "HEV_EXPORT_INTERFACE_HASH(mg1_ecu);\nint hev_mg1_ecu_step(void *h, const hev_inputs *i, hev_mg1_cmd *o) { (void)h; (void)i; (void)o; return 0; }",
    );
    let other_hash = c_lib_from(&s, "libold.so", "const uint64_t hev_mg2_ecu_interface_hash = 42;");
    let not_lib = s.join("libtext.so");
    std::fs::write(&not_lib, "not an ELF file").unwrap();
    let cases: Vec<(PathBuf, &str, &str)> = vec![
        (no_step, "", "has no `hev_mg2_ecu_step`"),
        (other_unit, "", "has no `hev_mg2_ecu_interface_hash` (it has mg1_ecu's entry points: built for that unit?)"),
        (other_hash, "", "built against another interface (hash 0x000000000000002a"),
        (not_lib, "", "cannot load it"),
        (
            libmg2().to_path_buf(),
            "params = { max_torque_nm = -140.0 }",
            "hev_mg2_ecu_init refused its parameters: parameter `max_torque_nm` = -140: must be above 0",
        ),
    ];
    for (i, (lib, params, want)) in cases.iter().enumerate() {
        let net = lib_net(&s, &format!("lib{i}.toml"), lib, params);
        let (_, out) = refused(&net, &s.join(format!("out{i}")));
        assert!(out.contains("exited with status 2 before it announced itself"), "{out}");
        assert!(out.contains(want), "{}: wanted `{want}` in: {out}", lib.display());
        assert!(out.contains(&lib.display().to_string()), "names the library: {out}");
    }
}

#[test]
fn a_foreign_unit_that_fails_crashes_or_hangs_ends_a_lockstep_run_naming_it_and_keeps_the_record() {
    let _g = common::shared();
    let s = scratch("foreign", "faults");
    let at = 1500;
    let cases: Vec<(PathBuf, &str, Vec<&str>)> = vec![
        (
            c_library("libmg2_error.so", &["-DTEST_FAULT_AT_TICK=1500", "-DTEST_FAULT=1"]),
            MG2_PARAMS,
            vec!["hev_mg2_ecu_step returned 3 at tick 1500", "libmg2_error.so"],
        ),
        (
            c_library("libmg2_crash.so", &["-DTEST_FAULT_AT_TICK=1500", "-DTEST_FAULT=2"]),
            MG2_PARAMS,
            vec!["SIGSEGV", "libmg2_crash.so", "mg2_lib: test fault 2 at tick 1500"],
        ),
        // the plant, which waits for its frame, names it
        (
            c_library("libmg2_hang.so", &["-DTEST_FAULT_AT_TICK=1500", "-DTEST_FAULT=3"]),
            MG2_PARAMS,
            vec!["no frame of tick 1500 from mg2_ecu"],
        ),
    ];
    for (i, (lib, params, wants)) in cases.iter().enumerate() {
        let net = network(
            &s,
            &format!("f{i}.toml"),
            5,
            &format!("[timeouts]\nstall_s = 2.0\n[units.mg2_ecu]\nlibrary = \"{}\"\n{params}\n", lib.display()),
        );
        let out = s.join(format!("out{i}"));
        let t0 = std::time::Instant::now();
        let (code, said) = refused(&net, &out);
        assert_eq!(code, 1, "a failure while running: {said}");
        for w in wants {
            assert!(said.contains(w), "{}: wanted `{w}` in: {said}", lib.display());
        }
        assert!(t0.elapsed().as_secs() < 60, "ended at once");
        // nothing recorded is lost: every tick up to the fault is in the record
        let m = mdf(&out);
        assert!(m.records() >= at, "{} records", m.records());
    }
    // an FMU whose doStep fails: its log's last lines come with it
    let net = network(
        &s,
        "fmu.toml",
        5,
        &format!(
            "[units.mg2_ecu]\nfmu = \"{}\"\nparams = {{ fail_at_tick_count = 1500 }}\n",
            pythonfmu_fmu().display()
        ),
    );
    let (code, said) = refused(&net, &s.join("fmu"));
    assert_eq!(code, 1, "{said}");
    for w in [
        "fmi2DoStep returned Discard at tick 1500",
        "Mg2Pi.fmu",
        "torque request out of its table at t = 1.500 s (test fault)",
    ] {
        assert!(said.contains(w), "wanted `{w}` in: {said}");
    }
    assert!(mdf(&s.join("fmu")).records() >= at);
}

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn in_real_time_a_crashing_library_unit_is_lost_and_restarted_as_a_rust_unit_is() {
    let _g = common::alone();
    let s = scratch("foreign", "rtcrash");
    let lib = c_library("libmg2_rtcrash.so", &["-DTEST_FAULT_AT_TICK=3000", "-DTEST_FAULT=2"]);
    let net = network(
        &s,
        "rt.toml",
        6,
        &format!(
            "mode = \"realtime\"\n[wait]\nspin_us = 100\n[units.mg2_ecu]\nlibrary = \"{}\"\nrestart = \"on-failure\"\n{MG2_PARAMS}\n",
            lib.display()
        ),
    );
    let out = s.join("rt");
    let o = run(&net, &out, &[]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("SIGSEGV") && t.contains("restarted mg2_ecu as pid"), "{t}");
    let sum = common::summary(&out);
    let rt = sum.realtime.as_ref().unwrap();
    let ticks = |event: &str| {
        rt.events.iter().filter(|e| e.unit == "mg2_ecu" && e.event == event).map(|e| e.tick).collect::<Vec<_>>()
    };
    let (lost, back) = (ticks("lost"), ticks("rejoined"));
    assert_eq!(lost.len(), 1, "{rt:?}");
    assert!((3000..=3020).contains(&lost[0]), "lost at {}", lost[0]);
    assert!(back.len() == 1 && back[0] > lost[0], "{rt:?}");
    // the restarted process is the unit host with the same library
    assert_eq!(sum.processes.iter().filter(|p| p.unit == "mg2_ecu").count(), 2, "{:?}", sum.processes);
    assert_eq!(mdf(&out).records(), 6000, "every tick recorded");
}

#[test]
#[ignore = "long tier, scripts/test runs it: real time, on the machine alone"]
fn a_library_is_hot_swapped_for_the_rust_mg2_during_a_real_time_run() {
    let _g = common::alone();
    let s = scratch("foreign", "hot");
    let lib = libmg2();
    let net = network(&s, "hot.toml", 8, "mode = \"realtime\"\n[wait]\nspin_us = 100\n");
    let out = s.join("o");
    let run = common::launch_cmd()
        .args(["run", net.to_str().unwrap(), "--out", out.to_str().unwrap(), "-q"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut run = common::Guard(run);
    let swap = format!("mg2_ecu={}", lib.display());
    let t0 = std::time::Instant::now();
    let o = loop {
        std::thread::sleep(std::time::Duration::from_millis(200));
        assert!(run.try_wait().unwrap().is_none(), "the run ended before the swap");
        assert!(t0.elapsed().as_secs() < 20, "the run did not start");
        if !out.join("run.toml").exists() {
            continue;
        }
        let o = launch(&["swap", out.to_str().unwrap(), &swap]);
        if !text(&o).contains("not reached tick 0") || t0.elapsed().as_secs() > 5 {
            break o;
        }
    };
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("announced itself as mg2_ecu with this network's interface"), "{t}");
    let status = common::wait_child(&mut run, std::time::Duration::from_secs(60));
    assert!(status.success());
    let sum = common::summary(&out);
    let rt = sum.realtime.as_ref().unwrap();
    assert!(rt.events.iter().any(|e| e.unit == "mg2_ecu" && e.event == "handover"), "{rt:?}");
    assert!(!rt.events.iter().any(|e| e.event == "lost"), "{rt:?}");
    let builds: Vec<&str> = sum.processes.iter().filter(|p| p.unit == "mg2_ecu").map(|p| p.build.as_str()).collect();
    assert_eq!(builds, ["mg2_ecu 0.1.0", "library libmg2.so"]);
    assert_eq!(mdf(&out).records(), 8000);
}

#[test]
fn a_python_unit_over_iceoryx2_records_what_the_rust_unit_records_bit_for_bit() {
    let _g = common::shared();
    let s = scratch("foreign", "pyunit");
    venv_bin("python");
    let script = sources().join("mg2_unit.py");
    let net = network(&s, "py.toml", 60, &format!("[units.mg2_ecu]\npython = \"{}\"\n", script.display()));
    let o = run(&net, &s.join("py"), &[]);
    assert!(o.status.success(), "{}", text(&o));
    let sum = common::summary(&s.join("py"));
    let p = sum.processes.iter().find(|p| p.unit == "mg2_ecu").unwrap();
    assert_eq!(p.build, "mg2_unit.py (Python)");
    assert_eq!(difference(&mdf(&s.join("py")), &rust_record(&s, 60, &[])), None);
    // the module the unit imported is this build's: its frames' layout as the Rust side's
    let m = std::fs::read_to_string(s.join("py/python/hev_contract.py")).unwrap();
    assert!(m.contains(&format!("INTERFACE_HASH = {:#018x}", bus::INTERFACE_HASH)));
    assert_eq!(foreign::bindings::ROSTER_SIZE, std::mem::size_of::<transport::messages::Roster>());
}

#[test]
fn a_python_unit_that_does_not_import_or_raises_is_named_with_its_script() {
    let _g = common::shared();
    let s = scratch("foreign", "pybad");
    venv_bin("python");
    let broken = s.join("broken.py");
    std::fs::write(&broken, "import hev_contract\nimport no_such_module_here\n").unwrap();
    let net = network(&s, "b.toml", 5, &format!("[units.mg2_ecu]\npython = \"{}\"\n", broken.display()));
    let (_, said) = refused(&net, &s.join("b"));
    assert!(said.contains("exited with status 2 before it announced itself"), "{said}");
    assert!(
        said.contains("broken.py fails to import: ModuleNotFoundError: No module named 'no_such_module_here'"),
        "{said}"
    );
    let wrong = s.join("wrong.py");
    std::fs::write(&wrong, "from hev_contract import Unit\nclass D(Unit):\n    UNIT = 'driver'\n").unwrap();
    let net = network(&s, "w.toml", 5, &format!("[units.mg2_ecu]\npython = \"{}\"\n", wrong.display()));
    let (_, said) = refused(&net, &s.join("w"));
    assert!(said.contains("has no Unit subclass with UNIT = 'mg2_ecu' (it has D (UNIT = 'driver'))"), "{said}");
    // one that raises at a tick: the run ends, naming it and its traceback
    let script = sources().join("mg2_unit.py");
    let net = network(
        &s,
        "r.toml",
        5,
        &format!("[units.mg2_ecu]\npython = \"{}\"\nparams = {{ fail_at_tick_count = 1500 }}\n", script.display()),
    );
    let (code, said) = refused(&net, &s.join("r"));
    assert_eq!(code, 1, "{said}");
    for w in
        ["mg2_unit.py raised at tick 1500", "ValueError: torque table lookup out of range at tick 1500 (test fault)"]
    {
        assert!(said.contains(w), "wanted `{w}` in: {said}");
    }
    assert!(mdf(&s.join("r")).records() >= 1500);
}
