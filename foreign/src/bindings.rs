//! What other toolchains build against, written from the contract itself
//! (the frames' fields, offsets and sizes, the interface hash): a C header
//! (`launch bindings c`) and a Python module (`launch bindings python`).
//! Nothing is written by hand, so a binding cannot drift from the build
//! that wrote it: the C header asserts every size and offset, and a
//! library exports the hash it was compiled with.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use bus::{FieldType, INTERFACE_HASH, UnitId};

use crate::bind::FRAMES;

/// The C header's file name.
pub const C_HEADER: &str = "hev_contract.h";
/// The Python module's file name.
pub const PYTHON_MODULE: &str = "hev_contract.py";

/// The frames with their Rust type names, in bus order.
const TYPE_NAMES: [&str; 6] = [
    <bus::Sensors as bus::Frame>::TYPE_NAME,
    <bus::DriverCmd as bus::Frame>::TYPE_NAME,
    <bus::HvcCmd as bus::Frame>::TYPE_NAME,
    <bus::EngineCmd as bus::Frame>::TYPE_NAME,
    <bus::Mg1Cmd as bus::Frame>::TYPE_NAME,
    <bus::Mg2Cmd as bus::Frame>::TYPE_NAME,
];

const SIZES: [usize; 6] = [
    std::mem::size_of::<bus::Sensors>(),
    std::mem::size_of::<bus::DriverCmd>(),
    std::mem::size_of::<bus::HvcCmd>(),
    std::mem::size_of::<bus::EngineCmd>(),
    std::mem::size_of::<bus::Mg1Cmd>(),
    std::mem::size_of::<bus::Mg2Cmd>(),
];

/// `bus::DriverCmd` → `driver_cmd`.
fn snake(type_name: &str) -> String {
    let short = type_name.rsplit("::").next().unwrap_or(type_name);
    let mut out = String::new();
    for (i, c) in short.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// The C struct name of frame `i` (`hev_mg2_cmd`).
pub fn c_struct(i: usize) -> String {
    format!("hev_{}", snake(TYPE_NAMES[i]))
}

fn c_type(t: FieldType) -> &'static str {
    match t {
        FieldType::F64 => "double",
        FieldType::U64 => "uint64_t",
        FieldType::U32 => "uint32_t",
    }
}

/// The C header of the contract.
pub fn c_header() -> String {
    let mut h = String::new();
    let _ = writeln!(
        h,
        "/* {C_HEADER}: the network's contract for a controller written in C.\n\
         * Written by `launch bindings c` from the build it came with; do not edit.\n\
         *\n\
         * Every frame is a struct with the layout the network uses (the asserts\n\
         * below check each size and offset). A unit library for the unit UNIT\n\
         * (driver, hvc_ecu, engine_ecu, mg1_ecu, mg2_ecu) defines:\n\
         *\n\
         *   HEV_EXPORT_INTERFACE_HASH(UNIT);\n\
         *   void *hev_UNIT_init(const hev_param *params, size_t n_params, char *error, size_t error_len);\n\
         *   int hev_UNIT_step(void *handle, const hev_inputs *inputs, <its frame> *output);\n\
         *   void hev_UNIT_free(void *handle);\n\
         *\n\
         * init gets the network file's [units.UNIT.params] (name, value); it\n\
         * returns NULL, with why in `error`, if it cannot use them. step runs once\n\
         * per tick k: `inputs` hold Sensors(k) and every controller's frame of\n\
         * tick k-1; it writes the unit's frame of tick k (the host sets its tick)\n\
         * and returns 0, or anything else to end the unit (the run names it).\n\
         */\n\
         #ifndef HEV_CONTRACT_H\n#define HEV_CONTRACT_H\n\n#include <stddef.h>\n#include <stdint.h>\n\n\
         #ifdef __cplusplus\n#define HEV_STATIC_ASSERT(c, m) static_assert(c, m)\nextern \"C\" {{\n#else\n\
         #define HEV_STATIC_ASSERT(c, m) _Static_assert(c, m)\n#endif\n"
    );
    let _ = writeln!(h, "/* the interface hash of this contract: a library exports it, the unit host checks it */");
    let _ = writeln!(h, "#define HEV_INTERFACE_HASH UINT64_C({INTERFACE_HASH:#018x})");
    let _ = writeln!(h, "/* the network's step */\n#define HEV_TICK_S 0.001\n");
    for (i, (name, fields)) in FRAMES.iter().enumerate() {
        let s = c_struct(i);
        let _ = writeln!(h, "/* {} (`{name}.FIELD` in records, A2L and FMUs) */", TYPE_NAMES[i]);
        let _ = writeln!(h, "typedef struct {s} {{");
        for f in *fields {
            let _ = writeln!(h, "    {} {}; /* {} */", c_type(f.ty), f.name, f.unit());
        }
        let _ = writeln!(h, "}} {s};");
        let _ = writeln!(h, "HEV_STATIC_ASSERT(sizeof({s}) == {}, \"{s}: not the network's layout\");", SIZES[i]);
        for f in *fields {
            let _ = writeln!(
                h,
                "HEV_STATIC_ASSERT(offsetof({s}, {}) == {}, \"{s}.{}: not the network's layout\");",
                f.name, f.offset, f.name
            );
        }
        h.push('\n');
    }
    let _ = writeln!(h, "/* what a controller reads for tick k: Sensors(k) and the controllers' frames of k-1 */");
    let _ = writeln!(h, "typedef struct hev_inputs {{");
    for (i, (name, _)) in FRAMES.iter().enumerate() {
        let _ = writeln!(h, "    const {} *{name};", c_struct(i));
    }
    let _ = writeln!(h, "}} hev_inputs;\n");
    let _ = writeln!(h, "/* one of the network file's [units.UNIT.params] */");
    let _ = writeln!(h, "typedef struct hev_param {{\n    const char *name;\n    double value;\n}} hev_param;\n");
    let _ = writeln!(
        h,
        "#define HEV_EXPORT_INTERFACE_HASH(unit) const uint64_t hev_##unit##_interface_hash = HEV_INTERFACE_HASH\n"
    );
    for u in UnitId::CONTROLLERS {
        let n = u.name();
        let s = c_struct(u.index());
        let _ = writeln!(h, "/* {n} */");
        let _ = writeln!(h, "extern const uint64_t hev_{n}_interface_hash;");
        let _ =
            writeln!(h, "void *hev_{n}_init(const hev_param *params, size_t n_params, char *error, size_t error_len);");
        let _ = writeln!(h, "int hev_{n}_step(void *handle, const hev_inputs *inputs, {s} *output);");
        let _ = writeln!(h, "void hev_{n}_free(void *handle);\n");
    }
    let _ = writeln!(h, "#ifdef __cplusplus\n}}\n#endif\n#endif /* HEV_CONTRACT_H */");
    h
}

/// Writes the C header into `dir` (made if missing); returns its path.
pub fn write_c(dir: &Path) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let p = dir.join(C_HEADER);
    std::fs::write(&p, c_header())?;
    Ok(p)
}

fn py_type(t: FieldType) -> &'static str {
    match t {
        FieldType::F64 => "ctypes.c_double",
        FieldType::U64 => "ctypes.c_uint64",
        FieldType::U32 => "ctypes.c_uint32",
    }
}

/// The Python class name of frame `i` (`Mg2Cmd`).
fn py_class(i: usize) -> &'static str {
    TYPE_NAMES[i].rsplit("::").next().unwrap_or(TYPE_NAMES[i])
}

/// The frames as `ctypes` structures, each with the type name iceoryx2
/// matches against the Rust side's.
fn python_frames() -> String {
    let mut p = String::new();
    for (i, (name, fields)) in FRAMES.iter().enumerate() {
        let _ = writeln!(p, "class {}(ctypes.Structure):", py_class(i));
        let _ = writeln!(p, "    \"\"\"{} (`{name}.FIELD`); {} bytes.\"\"\"\n", TYPE_NAMES[i], SIZES[i]);
        let _ = writeln!(p, "    NAME = \"{name}\"");
        let _ = writeln!(p, "    _fields_ = [");
        for f in *fields {
            let _ = writeln!(p, "        (\"{}\", {}),  # {}", f.name, py_type(f.ty), f.unit());
        }
        let _ = writeln!(p, "    ]\n");
        let _ = writeln!(p, "    @staticmethod\n    def type_name():\n        return \"{}\"\n\n", TYPE_NAMES[i]);
        let _ = writeln!(
            p,
            "assert ctypes.sizeof({}) == {}, \"{}: not the network's layout\"\n\n",
            py_class(i),
            SIZES[i],
            py_class(i)
        );
    }
    p
}

/// The Python module of the contract.
pub fn python_module() -> String {
    let mut p = String::new();
    let _ = writeln!(
        p,
        "\"\"\"{PYTHON_MODULE}: the network's contract for a controller written in Python.\n\n\
         Written by `launch bindings python` from the build it came with; do not edit.\n\"\"\"\n\n\
         import ctypes\nimport os\nimport sys\n\n\
         #: the interface hash of this contract (a unit announces it)\n\
         INTERFACE_HASH = {INTERFACE_HASH:#018x}\n\
         #: the network's step\n\
         TICK_S = 0.001\n\
         #: one hash per frame, in frame order (a unit announces them)\n\
         FRAME_HASHES = [{}]\n\n",
        bus::FRAME_HASHES.iter().map(|h| format!("{h:#018x}")).collect::<Vec<_>>().join(", ")
    );
    p.push_str(&python_frames());
    p.push_str(PYTHON_RUNTIME);
    let _ = writeln!(
        p,
        "\nassert ctypes.sizeof(BusFrames) == {}, \"BusFrames: not the network's layout\"\n\
         assert ctypes.sizeof(Announce) == {}, \"Announce: not the network's layout\"\n\
         assert ctypes.sizeof(Roster) == {}, \"Roster: not the network's layout\"\n\n",
        std::mem::size_of::<bus::BusFrames>(),
        std::mem::size_of::<bus::Announce>(),
        ROSTER_SIZE
    );
    p.push_str(PYTHON_MAIN);
    p
}

/// `bus::Roster.v1` (the transport's): since_tick [u64; 6], pid and prev_pid [u32; 6].
pub const ROSTER_SIZE: usize = 6 * 8 + 2 * 6 * 4;

/// Running the module as a script: a Python unit's process.
const PYTHON_MAIN: &str = include_str!("../py/main.py");

/// The Python runtime: the bus row, the announcement, the roster, the
/// `Unit` base class and the loop that runs one over iceoryx2's binding.
const PYTHON_RUNTIME: &str = include_str!("../py/runtime.py");

/// Writes the Python module into `dir` (made if missing); returns its path.
pub fn write_python(dir: &Path) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let p = dir.join(PYTHON_MODULE);
    std::fs::write(&p, python_module())?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn struct_names_follow_the_rust_types() {
        assert_eq!(c_struct(0), "hev_sensors");
        assert_eq!(c_struct(1), "hev_driver_cmd");
        assert_eq!(c_struct(5), "hev_mg2_cmd");
    }

    #[test]
    fn the_header_asserts_every_offset() {
        let h = c_header();
        let fields: usize = FRAMES.iter().map(|(_, f)| f.len()).sum();
        assert_eq!(h.matches("offsetof(").count(), fields);
        assert!(h.contains(&format!("{INTERFACE_HASH:#018x}")));
        assert!(h.contains("int hev_mg2_ecu_step(void *handle, const hev_inputs *inputs, hev_mg2_cmd *output);"));
    }
}
