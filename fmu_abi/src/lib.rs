//! The FMU's binary: FMI 2.0 ([`fmi2`]) and 3.0 ([`fmi3`]) co-simulation
//! functions exported with C linkage over [`fmu_export::model::Model`],
//! which does every check in safe Rust. This crate only turns the
//! importer's raw pointers into slices and strings, keeps the instance
//! behind its handle, sends the model's messages to the importer's logger,
//! and catches any panic so that no call crashes the importer.
//!
//! Every `unsafe` block rests on what the FMI standard makes the importer
//! promise: a component handle is one this library returned and has not
//! freed, array arguments point to at least the count of elements given,
//! strings are NUL-terminated, and one instance is not called from two
//! threads at once.

use std::ffi::{CStr, CString, c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

use bus::FieldType;
use fmu_export::model::{Model, Status};
use fmu_export::vars::VarType;

mod fmi2;
mod fmi3;

/// Marks a live instance (a freed or foreign pointer is refused where it can be seen).
const MAGIC: u64 = 0x6865_765f_666d_7531;

/// The instance behind an FMI component handle.
struct Instance {
    magic: u64,
    model: Model,
    /// The strings the last GetString returned (valid until the next call, as FMI allows).
    strings: Vec<CString>,
    /// Reports a panic (the model's logger is gone with the model's state by then).
    name: String,
}

/// Text as C wants it: interior NULs replaced.
fn c_text(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// A NUL-terminated string from the importer, or `None` for NULL or text that is not UTF-8.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string that lives for `'a`.
unsafe fn text<'a>(p: *const c_char) -> Option<&'a str> {
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's promise, above.
    unsafe { CStr::from_ptr(p) }.to_str().ok()
}

/// `n` elements at `p` (empty when `n` is 0, whatever `p`); `None` for NULL with `n > 0`.
///
/// # Safety
/// When `n > 0`, `p` is NULL or points to `n` initialised elements that live for `'a`.
unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        return Some(&[]);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's promise, above.
    Some(unsafe { std::slice::from_raw_parts(p, n) })
}

/// As [`slice`], writable.
///
/// # Safety
/// When `n > 0`, `p` is NULL or points to `n` elements writable for `'a`, aliased by nothing else.
unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        return Some(&mut []);
    }
    if p.is_null() {
        return None;
    }
    // SAFETY: the caller's promise, above.
    Some(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// Boxes a new instance and returns its handle.
fn into_handle(model: Model, name: &str) -> *mut c_void {
    Box::into_raw(Box::new(Instance { magic: MAGIC, model, strings: Vec::new(), name: name.to_string() })).cast()
}

/// Runs `f` on the instance behind `c`, catching a panic; the status as C wants it.
fn with(c: *mut c_void, f: impl FnOnce(&mut Instance) -> Status) -> i32 {
    if c.is_null() {
        return Status::Error as i32;
    }
    // SAFETY: FMI's promise: `c` is a handle this library's Instantiate returned and FreeInstance has not freed, and
    // nothing else uses the instance during this call. The magic number catches some broken promises.
    let inst = unsafe { &mut *c.cast::<Instance>() };
    if inst.magic != MAGIC {
        return Status::Error as i32;
    }
    let name = inst.name.clone();
    match catch_unwind(AssertUnwindSafe(|| f(inst))) {
        Ok(s) => s as i32,
        Err(_) => {
            eprintln!("{name}: internal error (a panic) in the FMU; the instance cannot go on");
            Status::Fatal as i32
        }
    }
}

/// Frees the instance behind `c` (NULL or a freed handle: nothing).
fn free(c: *mut c_void) {
    if c.is_null() {
        return;
    }
    // SAFETY: as in `with`: `c` came from `into_handle` (Box::into_raw) and is freed once, here.
    let mut inst = unsafe { Box::from_raw(c.cast::<Instance>()) };
    if inst.magic != MAGIC {
        // not ours, or freed already: leak rather than free twice
        std::mem::forget(inst);
        return;
    }
    inst.magic = 0;
}

/// A function this FMU does not support (its capability flags say so): an error with a message.
fn unsupported(c: *mut c_void, name: &str) -> i32 {
    with(c, |i| {
        i.model.refuse(&format!("{name} is not supported by this FMU (co-simulation, no FMU state, no derivatives)"))
    })
}

/// Runs the body of an Instantiate, catching a panic.
fn instantiate_guarded(f: impl FnOnce() -> *mut c_void) -> *mut c_void {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(std::ptr::null_mut())
}

const NULL_ARRAY: &str = "a NULL array with a non-zero count";

/// The storage a 3.0 integer type reads or writes: UInt32 for `u32` fields, UInt64 for the ticks.
fn integer_fits(m: &mut Model, call: &str, vrs: &[u32], want: FieldType) -> Result<(), Status> {
    for &vr in vrs {
        if let Some(v) = m.variables().get(vr as usize)
            && v.ty == VarType::Integer
            && v.field_type != Some(want)
        {
            let text = format!("{call}: {} is not of this type (it is a {:?} field)", v.name, v.field_type);
            return Err(m.refuse(&text));
        }
    }
    Ok(())
}

/// Gets numbers of one type into `out`.
///
/// # Safety
/// FMI's: `vr` holds `n` references, `out` room for `n_values` values.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn get_numbers<T>(
    c: *mut c_void,
    call: &str,
    ty: VarType,
    int: Option<FieldType>,
    vr: *const u32,
    n: usize,
    out: *mut T,
    n_values: usize,
    conv: impl Fn(f64) -> T,
) -> i32 {
    with(c, |i| {
        // SAFETY: the caller's promise.
        let (Some(vrs), Some(out)) = (unsafe { slice(vr, n) }, unsafe { slice_mut(out, n_values) }) else {
            return i.model.refuse(&format!("{call}: {NULL_ARRAY}"));
        };
        if n != n_values {
            return i.model.refuse(&format!("{call}: {n} value references for {n_values} values (all are scalars)"));
        }
        if let Some(want) = int
            && let Err(s) = integer_fits(&mut i.model, call, vrs, want)
        {
            return s;
        }
        let mut buf = vec![0.0; n];
        let s = i.model.get_numbers(call, ty, vrs, &mut buf);
        for (o, x) in out.iter_mut().zip(buf) {
            *o = conv(x);
        }
        s
    })
}

/// Sets numbers of one type from `values`.
///
/// # Safety
/// FMI's: `vr` holds `n` references, `values` `n_values` values.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn set_numbers<T: Copy>(
    c: *mut c_void,
    call: &str,
    ty: VarType,
    int: Option<FieldType>,
    vr: *const u32,
    n: usize,
    values: *const T,
    n_values: usize,
    conv: impl Fn(T) -> f64,
) -> i32 {
    with(c, |i| {
        // SAFETY: the caller's promise.
        let (Some(vrs), Some(values)) = (unsafe { slice(vr, n) }, unsafe { slice(values, n_values) }) else {
            return i.model.refuse(&format!("{call}: {NULL_ARRAY}"));
        };
        if n != n_values {
            return i.model.refuse(&format!("{call}: {n} value references for {n_values} values (all are scalars)"));
        }
        if let Some(want) = int
            && let Err(s) = integer_fits(&mut i.model, call, vrs, want)
        {
            return s;
        }
        let buf: Vec<f64> = values.iter().map(|v| conv(*v)).collect();
        i.model.set_numbers(call, ty, vrs, &buf)
    })
}

/// GetString: the strings returned live until the next call on this instance.
///
/// # Safety
/// FMI's: `vr` holds `n` references, `values` room for `n_values` pointers.
pub(crate) unsafe fn get_strings(
    c: *mut c_void,
    call: &str,
    vr: *const u32,
    n: usize,
    values: *mut *const c_char,
    n_values: usize,
) -> i32 {
    with(c, |i| {
        // SAFETY: the caller's promise.
        let (Some(vrs), Some(out)) = (unsafe { slice(vr, n) }, unsafe { slice_mut(values, n_values) }) else {
            return i.model.refuse(&format!("{call}: {NULL_ARRAY}"));
        };
        if n != n_values {
            return i.model.refuse(&format!("{call}: as many values as value references (all are scalars)"));
        }
        match i.model.get_strings(vrs) {
            Ok(s) => {
                i.strings = s.iter().map(|s| c_text(s)).collect::<Vec<CString>>();
                for (o, s) in out.iter_mut().zip(&i.strings) {
                    *o = s.as_ptr();
                }
                Status::Ok
            }
            Err(s) => s,
        }
    })
}

/// SetString.
///
/// # Safety
/// FMI's: `vr` holds `n` references, `values` `n_values` NUL-terminated strings.
pub(crate) unsafe fn set_strings(
    c: *mut c_void,
    call: &str,
    vr: *const u32,
    n: usize,
    values: *const *const c_char,
    n_values: usize,
) -> i32 {
    with(c, |i| {
        // SAFETY: the caller's promise.
        let (Some(vrs), Some(ptrs)) = (unsafe { slice(vr, n) }, unsafe { slice(values, n_values) }) else {
            return i.model.refuse(&format!("{call}: {NULL_ARRAY}"));
        };
        if n != n_values {
            return i.model.refuse(&format!("{call}: as many values as value references (all are scalars)"));
        }
        let mut texts = Vec::with_capacity(n);
        for p in ptrs {
            // SAFETY: the caller's promise: NUL-terminated strings.
            match unsafe { text(*p) } {
                Some(t) => texts.push(t),
                None => return i.model.refuse(&format!("{call}: a NULL string, or one that is not UTF-8")),
            }
        }
        i.model.set_strings(vrs, &texts)
    })
}
