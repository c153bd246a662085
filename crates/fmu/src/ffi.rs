//! The FMI 2.0 Co-Simulation C interface (FMI 2.0.4, chapters 2 and 4), by
//! hand: every function of `fmi2Functions.h` is exported. Each instance is a
//! boxed [`Component`] behind `fmi2Component`; nothing is global. Every entry
//! point catches panics and returns `fmi2Fatal` with the panic's message through
//! the host's logger; an instance that had a fatal error answers `fmi2Fatal` to
//! everything but `fmi2FreeInstance`.
//!
//! Not supported, each returning `fmi2Error` with the reason logged: model
//! exchange, directional derivatives, input and output derivatives
//! (`canInterpolateInputs = false`, `MaxOutputDerivativeOrder = 0`),
//! asynchronous steps (`fmi2CancelStep`, the pending status), and for the
//! controller FMU the FMU state.
//!
//! The logger is a C variadic function; messages are passed as the format with
//! no arguments, `%` doubled.

#![allow(non_snake_case, non_camel_case_types, clippy::missing_safety_doc)]

use crate::instance::{Fail, Instance, R, Saved, Status};
use std::ffi::{CStr, CString, c_char, c_int, c_uint, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

/// `fmi2Component`.
pub type fmi2Component = *mut c_void;
/// `fmi2ComponentEnvironment`.
pub type fmi2ComponentEnvironment = *mut c_void;
/// `fmi2FMUstate`.
pub type fmi2FMUstate = *mut c_void;
/// `fmi2ValueReference`.
pub type fmi2ValueReference = c_uint;
/// `fmi2Real`.
pub type fmi2Real = f64;
/// `fmi2Integer`.
pub type fmi2Integer = c_int;
/// `fmi2Boolean`.
pub type fmi2Boolean = c_int;
/// `fmi2String`.
pub type fmi2String = *const c_char;
/// `fmi2Byte`.
pub type fmi2Byte = c_char;
/// `fmi2Status`.
pub type fmi2Status = c_int;

/// `fmi2CallbackLogger`.
pub type fmi2CallbackLogger = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);

/// `fmi2CallbackFunctions`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct fmi2CallbackFunctions {
    /// The logger.
    pub logger: Option<fmi2CallbackLogger>,
    /// `calloc`-like (not used: memory is Rust's).
    pub allocateMemory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// `free`-like (not used).
    pub freeMemory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// For asynchronous steps (not used).
    pub stepFinished: Option<unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2Status)>,
    /// Passed back to the logger.
    pub componentEnvironment: fmi2ComponentEnvironment,
}

const OK: fmi2Status = 0;
const ERROR: fmi2Status = 3;
const FATAL: fmi2Status = 4;

/// The log categories (also in `modelDescription.xml`).
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    (
        "logStatusError",
        "fmi2Error and fmi2Fatal: what was wrong and where",
    ),
    ("logStatusDiscard", "fmi2Discard: the bike fell"),
    ("logAll", "every call"),
];

/// One instance behind `fmi2Component`.
pub struct Component {
    /// The instance.
    pub inst: Instance,
    logger: Option<fmi2CallbackLogger>,
    env: fmi2ComponentEnvironment,
    logging_on: bool,
    name: CString,
    strings: Vec<CString>,
    fatal: bool,
}

fn log_raw(
    logger: Option<fmi2CallbackLogger>,
    env: fmi2ComponentEnvironment,
    name: &CStr,
    status: Status,
    message: &str,
) {
    let Some(f) = logger else { return };
    let category = match status {
        Status::Discard => c"logStatusDiscard",
        Status::Error | Status::Fatal => c"logStatusError",
        _ => c"logAll",
    };
    let text = CString::new(message.replace('%', "%%").replace('\0', " ")).unwrap_or_default();
    // SAFETY: the host's logger with NUL-terminated strings that live through the call.
    unsafe {
        f(
            env,
            name.as_ptr(),
            status as c_int,
            category.as_ptr(),
            text.as_ptr(),
        )
    };
}

impl Component {
    fn log(&self, status: Status, message: &str) {
        if status == Status::Ok && !self.logging_on {
            return;
        }
        log_raw(self.logger, self.env, &self.name, status, message);
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic".to_string()
    }
}

/// Run `f` on the component: its failure logged and returned as a status, a
/// panic turned into `fmi2Fatal`.
unsafe fn with(
    c: fmi2Component,
    what: &str,
    f: impl FnOnce(&mut Component) -> R<()>,
) -> fmi2Status {
    if c.is_null() {
        return ERROR;
    }
    let p = c.cast::<Component>();
    // SAFETY: a non-null fmi2Component is a Box<Component> from fmi2Instantiate.
    if unsafe { (*p).fatal } {
        return FATAL;
    }
    let r = catch_unwind(AssertUnwindSafe(|| f(unsafe { &mut *p })));
    let comp = unsafe { &mut *p };
    match r {
        Ok(Ok(())) => {
            if comp.logging_on {
                comp.log(Status::Ok, &format!("{what}: ok"));
            }
            OK
        }
        Ok(Err(Fail { status, message })) => {
            comp.log(status, &format!("{what}: {message}"));
            status as c_int
        }
        Err(panic) => {
            comp.fatal = true;
            comp.log(
                Status::Fatal,
                &format!(
                    "{what}: internal error (panic: {}); the instance is unusable",
                    panic_text(&*panic)
                ),
            );
            FATAL
        }
    }
}

fn slice<'a, T>(p: *const T, n: usize, what: &str) -> R<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Fail::error(format!(
            "{what} is a null pointer with {n} entries"
        )));
    }
    // SAFETY: the host passes n valid entries (FMI 2.0 calling convention).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

fn slice_mut<'a, T>(p: *mut T, n: usize, what: &str) -> R<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Fail::error(format!(
            "{what} is a null pointer with {n} entries"
        )));
    }
    // SAFETY: as `slice`.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

fn c_str<'a>(p: fmi2String, what: &str) -> R<&'a str> {
    if p.is_null() {
        return Err(Fail::error(format!("{what} is a null pointer")));
    }
    // SAFETY: a NUL-terminated string from the host.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| Fail::error(format!("{what} is not UTF-8")))
}

/// The directory of a `file:` URI (`file:///a/b`, `file:/a/b`, percent
/// escapes decoded), or a plain path.
pub fn uri_to_path(uri: &str) -> R<PathBuf> {
    let rest = if let Some(r) = uri.strip_prefix("file://") {
        // file://host/path: only the local host.
        let r = r.strip_prefix("localhost").unwrap_or(r);
        if !r.starts_with('/') {
            return Err(Fail::error(format!(
                "resource location `{uri}` is not a local file URI"
            )));
        }
        r
    } else if let Some(r) = uri.strip_prefix("file:") {
        r
    } else if uri.contains("://") {
        return Err(Fail::error(format!(
            "resource location `{uri}` is not a file: URI"
        )));
    } else {
        uri
    };
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let hex = std::str::from_utf8(&bytes[i + 1..i + 3]).ok();
            if let Some(v) = hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                out.push(v);
                i += 3;
                continue;
            }
        }
        out.push(bytes[i]);
        i += 1;
    }
    let s = String::from_utf8(out)
        .map_err(|_| Fail::error(format!("resource location `{uri}` is not UTF-8")))?;
    Ok(PathBuf::from(s))
}

/// FMI 2.0 `fmi2GetTypesPlatform`: the platform of the FMU's types: `"default"`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// FMI 2.0 `fmi2GetVersion`: the FMI version implemented: `"2.0"`.
#[unsafe(no_mangle)]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

/// FMI 2.0 `fmi2Instantiate`: a new instance: its configuration read from the resources, its GUID checked; null on failure, the reason logged.
///
/// # Safety
/// The host passes C strings (or null) and callbacks as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: c_int,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let callbacks = if functions.is_null() {
        None
    } else {
        // SAFETY: the host's callback struct.
        Some(unsafe { *functions })
    };
    let logger = callbacks.and_then(|c| c.logger);
    let env = callbacks.map_or(std::ptr::null_mut(), |c| c.componentEnvironment);
    let name = if instanceName.is_null() {
        c"motodyn".to_owned()
    } else {
        // SAFETY: a NUL-terminated string from the host.
        unsafe { CStr::from_ptr(instanceName) }.to_owned()
    };
    let made = catch_unwind(AssertUnwindSafe(|| -> R<Instance> {
        if fmuType != 1 {
            return Err(Fail::error(format!(
                "fmuType {fmuType}: this FMU is for co-simulation only (fmi2CoSimulation = 1)"
            )));
        }
        let guid = c_str(fmuGUID, "fmuGUID")?;
        let uri = c_str(fmuResourceLocation, "fmuResourceLocation")?;
        let dir = uri_to_path(uri)?;
        Instance::new(&name.to_string_lossy(), guid, &dir)
    }));
    match made {
        Ok(Ok(inst)) => {
            let comp = Component {
                inst,
                logger,
                env,
                logging_on: loggingOn != 0,
                name,
                strings: Vec::new(),
                fatal: false,
            };
            comp.log(Status::Ok, "fmi2Instantiate: ok");
            Box::into_raw(Box::new(comp)).cast()
        }
        Ok(Err(f)) => {
            log_raw(
                logger,
                env,
                &name,
                Status::Error,
                &format!("fmi2Instantiate: {}", f.message),
            );
            std::ptr::null_mut()
        }
        Err(p) => {
            log_raw(
                logger,
                env,
                &name,
                Status::Fatal,
                &format!(
                    "fmi2Instantiate: internal error (panic: {})",
                    panic_text(&*p)
                ),
            );
            std::ptr::null_mut()
        }
    }
}

/// FMI 2.0 `fmi2FreeInstance`: frees an instance made by [`fmi2Instantiate`] (null is ignored).
///
/// # Safety
/// `c` is null or an instance not yet freed.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    // SAFETY: a Box<Component> from fmi2Instantiate, freed once by the host.
    let _ = catch_unwind(AssertUnwindSafe(|| {
        drop(unsafe { Box::from_raw(c.cast::<Component>()) })
    }));
}

/// FMI 2.0 `fmi2SetDebugLogging`: turns logging on or off, for all categories or the ones named.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetDebugLogging", |comp| {
            for &p in slice(categories, nCategories, "categories")? {
                let cat = c_str(p, "a category")?;
                if !LOG_CATEGORIES.iter().any(|(n, _)| *n == cat) {
                    return Err(Fail::error(format!(
                        "unknown log category `{cat}` (known: logStatusError, logStatusDiscard, logAll)"
                    )));
                }
            }
            comp.logging_on = loggingOn != 0;
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SetupExperiment`: the start time (the tolerance and stop time are not used: `rtol` and `atol` are parameters).
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _toleranceDefined: fmi2Boolean,
    _tolerance: fmi2Real,
    startTime: fmi2Real,
    _stopTimeDefined: fmi2Boolean,
    _stopTime: fmi2Real,
) -> fmi2Status {
    unsafe { with(c, "fmi2SetupExperiment", |comp| comp.inst.setup(startTime)) }
}

/// FMI 2.0 `fmi2EnterInitializationMode`: enters initialization: parameters and start values may still be set.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        with(c, "fmi2EnterInitializationMode", |comp| {
            comp.inst.enter_init()
        })
    }
}

/// FMI 2.0 `fmi2ExitInitializationMode`: leaves initialization: the instance is built from its parameters.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        with(c, "fmi2ExitInitializationMode", |comp| {
            comp.inst.exit_init()
        })
    }
}

/// FMI 2.0 `fmi2Terminate`: ends the simulation; values stay readable.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, "fmi2Terminate", |comp| comp.inst.terminate()) }
}

/// FMI 2.0 `fmi2Reset`: back to the state after instantiation.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, "fmi2Reset", |comp| comp.inst.reset()) }
}

/// FMI 2.0 `fmi2GetReal`: real variables by value reference.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetReal", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            comp.inst.get_reals(vrs, out)
        })
    }
}

/// FMI 2.0 `fmi2GetInteger`: integer variables by value reference.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetInteger", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            comp.inst.get_integers(vrs, out)
        })
    }
}

/// FMI 2.0 `fmi2GetBoolean`: boolean variables by value reference.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetBoolean", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            let mut b = vec![false; nvr];
            comp.inst.get_booleans(vrs, &mut b)?;
            for (o, v) in out.iter_mut().zip(b) {
                *o = c_int::from(v);
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2GetString`: string variables by value reference (valid until the next call).
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetString", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            // The strings live until the next fmi2GetString on this instance.
            comp.strings.clear();
            for &r in vrs {
                let s = comp.inst.get_string(r)?;
                comp.strings.push(CString::new(s).unwrap_or_default());
            }
            for (o, s) in out.iter_mut().zip(&comp.strings) {
                *o = s.as_ptr();
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SetReal`: sets real inputs and parameters by value reference.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetReal", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let vals = slice(value, nvr, "value")?;
            for (&r, &v) in vrs.iter().zip(vals) {
                comp.inst.set_real(r, v)?;
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SetInteger`: sets integer variables by value reference.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetInteger", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let vals = slice(value, nvr, "value")?;
            for (&r, &v) in vrs.iter().zip(vals) {
                comp.inst.set_integer(r, v)?;
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SetBoolean`: sets boolean variables by value reference.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetBoolean", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let vals = slice(value, nvr, "value")?;
            for (&r, &v) in vrs.iter().zip(vals) {
                comp.inst.set_boolean(r, v != 0)?;
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SetString`: sets string parameters by value reference.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetString", |comp| {
            let vrs = slice(vr, nvr, "vr")?;
            let vals = slice(value, nvr, "value")?;
            for (&r, &v) in vrs.iter().zip(vals) {
                let s = c_str(v, "a string value")?;
                comp.inst.set_string(r, s)?;
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2GetFMUstate`: saves the instance's state (plants only).
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetFMUstate(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetFMUstate", |comp| {
            if state.is_null() {
                return Err(Fail::error("FMUstate is a null pointer"));
            }
            let saved = comp.inst.save()?;
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(saved)).cast();
            } else {
                *(*state).cast::<Saved>() = saved;
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SetFMUstate`: restores a state saved by [`fmi2GetFMUstate`].
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetFMUstate", |comp| {
            if state.is_null() {
                return Err(Fail::error("FMUstate is a null pointer"));
            }
            let saved = &*state.cast::<Saved>();
            comp.inst.restore(saved)
        })
    }
}

/// FMI 2.0 `fmi2FreeFMUstate`: frees a saved state.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2FreeFMUstate", |_| {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw((*state).cast::<Saved>()));
                *state = std::ptr::null_mut();
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SerializedFMUstateSize`: the size in bytes of a saved state serialized.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SerializedFMUstateSize", |_| {
            if state.is_null() || size.is_null() {
                return Err(Fail::error("FMUstate or size is a null pointer"));
            }
            *size = (*state.cast::<Saved>()).to_bytes().len();
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2SerializeFMUstate`: serializes a saved state into the host's buffer.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SerializeFMUstate", |_| {
            if state.is_null() {
                return Err(Fail::error("FMUstate is a null pointer"));
            }
            let b = (*state.cast::<Saved>()).to_bytes();
            if size < b.len() {
                return Err(Fail::error(format!(
                    "the buffer has {size} bytes, the state {} (fmi2SerializedFMUstateSize)",
                    b.len()
                )));
            }
            let out = slice_mut(bytes.cast::<u8>(), b.len(), "serializedState")?;
            out.copy_from_slice(&b);
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2DeSerializeFMUstate`: a saved state from bytes written by [`fmi2SerializeFMUstate`].
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2DeSerializeFMUstate", |comp| {
            if state.is_null() {
                return Err(Fail::error("FMUstate is a null pointer"));
            }
            let b = slice(bytes.cast::<u8>(), size, "serializedState")?;
            let saved = Saved::from_bytes(b)?;
            // Of this instance's kind?
            let mine = comp.inst.save()?;
            if std::mem::discriminant(&mine) != std::mem::discriminant(&saved) {
                return Err(Fail::error(
                    "the serialized FMU state is of another kind of FMU",
                ));
            }
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(saved)).cast();
            } else {
                *(*state).cast::<Saved>() = saved;
            }
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2GetDirectionalDerivative`: not supported: `fmi2Error`, the reason logged.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetDirectionalDerivative", |_| {
            Err(Fail::error(
                "not supported (providesDirectionalDerivative = false)",
            ))
        })
    }
}

/// FMI 2.0 `fmi2SetRealInputDerivatives`: not supported: `fmi2Error`, the reason logged.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetRealInputDerivatives", |_| {
            Err(Fail::error(
                "not supported (canInterpolateInputs = false: inputs are held over a step)",
            ))
        })
    }
}

/// FMI 2.0 `fmi2GetRealOutputDerivatives`: not supported: `fmi2Error`, the reason logged.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetRealOutputDerivatives", |_| {
            Err(Fail::error("not supported (MaxOutputDerivativeOrder = 0)"))
        })
    }
}

/// FMI 2.0 `fmi2DoStep`: one communication step with the inputs held; a fall ends it early with `fmi2Discard`.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2DoStep", |comp| {
            comp.inst
                .do_step(currentCommunicationPoint, communicationStepSize)
        })
    }
}

/// FMI 2.0 `fmi2CancelStep`: not supported (steps are synchronous): `fmi2Error`.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe {
        with(c, "fmi2CancelStep", |_| {
            Err(Fail::error(
                "not supported: fmi2DoStep never returns fmi2Pending",
            ))
        })
    }
}

const LAST_SUCCESSFUL_TIME: c_int = 2;
const TERMINATED: c_int = 3;

/// FMI 2.0 `fmi2GetStatus`: status queries: only for asynchronous steps, which are not supported.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    _s: c_int,
    _value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetStatus", |_| {
            Err(Fail::error(
                "not supported: steps are never asynchronous (no fmi2DoStepStatus or fmi2PendingStatus)",
            ))
        })
    }
}

/// FMI 2.0 `fmi2GetRealStatus`: `fmi2LastSuccessfulTime`: the time the last step reached (the fall's after a discard).
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetRealStatus", |comp| {
            if s != LAST_SUCCESSFUL_TIME {
                return Err(Fail::error(format!(
                    "status kind {s}: only fmi2LastSuccessfulTime (2) is a Real status"
                )));
            }
            if value.is_null() {
                return Err(Fail::error("value is a null pointer"));
            }
            *value = comp.inst.time();
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2GetIntegerStatus`: status queries: only for asynchronous steps, which are not supported.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetIntegerStatus", |_| {
            Err(Fail::error(format!(
                "status kind {s}: there is no Integer status"
            )))
        })
    }
}

/// FMI 2.0 `fmi2GetBooleanStatus`: `fmi2Terminated`, true once the bike has fallen.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: c_int,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetBooleanStatus", |comp| {
            if s != TERMINATED {
                return Err(Fail::error(format!(
                    "status kind {s}: only fmi2Terminated (3) is a Boolean status"
                )));
            }
            if value.is_null() {
                return Err(Fail::error("value is a null pointer"));
            }
            *value = c_int::from(comp.inst.fallen());
            Ok(())
        })
    }
}

/// FMI 2.0 `fmi2GetStringStatus`: status queries: only for asynchronous steps, which are not supported.
///
/// # Safety
/// `c` is an instance from [`fmi2Instantiate`] (null is refused), and the
/// pointers and lengths are as FMI 2.0 specifies.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: c_int,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetStringStatus", |_| {
            Err(Fail::error(format!(
                "status kind {s}: there is no String status (no asynchronous steps)"
            )))
        })
    }
}

/// The model-exchange functions of FMI 2.0: exported (a host may look them
/// up), each an `fmi2Error` with the reason logged.
macro_rules! model_exchange_only {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {
        $(
            /// A model-exchange function: `fmi2Error`, "co-simulation only".
            ///
            /// # Safety
            /// `c` is an instance from [`fmi2Instantiate`] or null.
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $name(c: fmi2Component $(, $arg: $ty)*) -> fmi2Status {
                $(let _ = $arg;)*
                unsafe {
                    with(c, stringify!($name), |_| {
                        Err(Fail::error("not supported: this FMU is for co-simulation only (no model exchange)"))
                    })
                }
            }
        )*
    };
}

model_exchange_only! {
    fmi2EnterEventMode();
    fmi2NewDiscreteStates(info: *mut c_void);
    fmi2EnterContinuousTimeMode();
    fmi2CompletedIntegratorStep(no_set_prior: fmi2Boolean, enter_event_mode: *mut fmi2Boolean, terminate: *mut fmi2Boolean);
    fmi2SetTime(time: fmi2Real);
    fmi2SetContinuousStates(x: *const fmi2Real, nx: usize);
    fmi2GetDerivatives(derivatives: *mut fmi2Real, nx: usize);
    fmi2GetEventIndicators(indicators: *mut fmi2Real, ni: usize);
    fmi2GetContinuousStates(x: *mut fmi2Real, nx: usize);
    fmi2GetNominalsOfContinuousStates(x_nominal: *mut fmi2Real, nx: usize);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::package::{Request, contents, stage};
    use motodyn_model::ModelKind;
    use std::sync::Mutex;

    type Log = Mutex<Vec<(c_int, String)>>;
    type HostLogger =
        unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

    unsafe extern "C" fn logger(
        env: *mut c_void,
        _name: *const c_char,
        status: c_int,
        _category: *const c_char,
        message: *const c_char,
    ) {
        let log = unsafe { &*env.cast::<Log>() };
        let text = unsafe { CStr::from_ptr(message) }
            .to_string_lossy()
            .into_owned();
        log.lock().unwrap().push((status, text));
    }

    /// A panic inside an entry point is `fmi2Fatal` with its message logged,
    /// and the instance answers `fmi2Fatal` from then on.
    #[test]
    fn a_panic_is_fatal_with_its_message_and_stays_fatal() {
        let req = Request {
            identifier: "panics".into(),
            model: ModelKind::S,
            scenario: None,
            controller: None,
            choice: crate::ControllerChoice::Mpc,
            params: None,
            files: Vec::new(),
        };
        let c = contents(req).unwrap();
        let dir = std::env::temp_dir().join(format!("motodyn-fmu-panic-{}", std::process::id()));
        stage(&c, &dir).unwrap();
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let f: HostLogger = logger;
        let comp = Box::new(Component {
            inst: Instance::new("panics", &c.config.guid, &dir).unwrap(),
            // SAFETY: a fixed-argument logger called without variadic arguments.
            logger: Some(unsafe { std::mem::transmute::<HostLogger, fmi2CallbackLogger>(f) }),
            env: std::ptr::from_ref(&*log).cast_mut().cast(),
            logging_on: false,
            name: c"panics".to_owned(),
            strings: Vec::new(),
            fatal: false,
        });
        let p: fmi2Component = Box::into_raw(comp).cast();
        let st = unsafe { with(p, "fmi2DoStep", |_| panic!("an index out of range")) };
        assert_eq!(st, FATAL);
        let last = log.lock().unwrap().last().cloned().unwrap();
        assert_eq!(last.0, FATAL);
        assert!(
            last.1.contains("fmi2DoStep") && last.1.contains("an index out of range"),
            "{}",
            last.1
        );
        assert_eq!(unsafe { fmi2EnterInitializationMode(p) }, FATAL);
        unsafe { fmi2FreeInstance(p) };
        let _ = std::fs::remove_dir_all(&dir);
    }
}
