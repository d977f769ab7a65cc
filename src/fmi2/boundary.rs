// ~820 lines: every raw-pointer conversion of the ABI (each FMI function's argument checks), the panic boundary, the C logger and the FMU-state boxes, so that `unsafe` stays in one file besides the export table.
//! The C boundary: the only place that touches raw pointers. Every exported function
//! (`exports.rs`) calls one function here, which
//! 1. checks the instance pointer (null, and a magic number against foreign pointers),
//! 2. turns (pointer, length) pairs into slices after checking null and alignment (null is
//!    accepted for length 0),
//! 3. runs the safe [`Instance`] code inside `catch_unwind`: a panic becomes `fmi2Fatal`, one
//!    log line with the panic message, and the instance is unusable except for
//!    `fmi2FreeInstance` (pattern of rustls-ffi's panic boundary),
//! 4. owns the FMU-state boxes handed out as `fmi2FMUstate`.
//!
//! The C logger is called with the format `"%s"` and the message as its one argument, so a `%`
//! in a message is safe with printf-style loggers; `componentEnvironment` is passed back as it
//! came. Instance name and callback struct are copied at instantiation (they belong to the
//! caller).

use super::instance::Instance;
use super::logging::LogSink;
use super::machine::{Fail, FmiResult, Func, Status};
use super::state::Snapshot;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;

/// fmi2Component.
pub type Fmi2Component = *mut c_void;
/// fmi2FMUstate.
pub type Fmi2FmuState = *mut c_void;
/// fmi2String.
pub type Fmi2String = *const c_char;
/// fmi2Boolean.
pub type Fmi2Boolean = c_int;
/// fmi2ValueReference.
pub type Fmi2ValueReference = u32;

/// fmi2CallbackLogger (variadic: called with `"%s"` and one string).
pub type Fmi2CallbackLogger = unsafe extern "C" fn(
    component_environment: *mut c_void,
    instance_name: Fmi2String,
    status: c_int,
    category: Fmi2String,
    message: Fmi2String,
    ...
);

/// fmi2CallbackFunctions, as the environment passes it (copied by value).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct Fmi2CallbackFunctions {
    /// Logger (may be null: then the instance logs nowhere).
    pub logger: Option<Fmi2CallbackLogger>,
    /// Unused (canNotUseMemoryManagementFunctions = true).
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    /// Unused.
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    /// Unused (steps are synchronous).
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    /// Passed back to the logger unchanged.
    pub component_environment: *mut c_void,
}

const COMPONENT_MAGIC: u64 = 0x5047_4550_2d49_4e53; // "PGEP-INS"
const STATE_MAGIC: u64 = 0x5047_4550_2d53_5441; // "PGEP-STA"

/// What an `fmi2Component` points to.
struct Component {
    magic: u64,
    inst: Instance,
}

/// What an `fmi2FMUstate` points to.
struct StateBox {
    magic: u64,
    snap: Snapshot,
    /// Serialized bytes, cached between fmi2SerializedFMUstateSize and fmi2SerializeFMUstate.
    bytes: Option<Vec<u8>>,
}

/// Forwards messages to the environment's logger.
struct CLogger {
    logger: Option<Fmi2CallbackLogger>,
    env: *mut c_void,
    name: CString,
}

fn to_cstring(s: &str) -> CString {
    CString::new(s.replace('\0', "\\0")).unwrap_or_default()
}

impl LogSink for CLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(f) = self.logger {
            let cat = to_cstring(category);
            let msg = to_cstring(message);
            // SAFETY: the logger is the environment's callback; all strings are valid and
            // NUL-terminated for the duration of the call, and "%s" consumes exactly `msg`.
            unsafe {
                f(
                    self.env,
                    self.name.as_ptr(),
                    status as c_int,
                    cat.as_ptr(),
                    c"%s".as_ptr(),
                    msg.as_ptr(),
                )
            };
        }
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "panic with a non-string payload".into()
    }
}

/// The instance behind `c`, or None for null or foreign pointers.
///
/// # Safety
/// `c` is null or a pointer returned by [`instantiate`] and not yet freed.
unsafe fn component<'a>(c: Fmi2Component) -> Option<&'a mut Component> {
    if c.is_null() || !(c as *const Component).is_aligned() {
        return None;
    }
    // SAFETY: per the contract, a non-null `c` came from Box::into_raw(Box<Component>).
    let comp = unsafe { &mut *(c as *mut Component) };
    (comp.magic == COMPONENT_MAGIC).then_some(comp)
}

/// Runs `body` for FMI function `f` on the instance `c` with the state machine check and the
/// panic boundary.
///
/// # Safety
/// `c` is null or a live component; `body` upholds the safety of what it dereferences.
pub unsafe fn with_instance(
    c: Fmi2Component,
    f: Func,
    body: impl FnOnce(&mut Instance) -> FmiResult,
) -> Status {
    // SAFETY: forwarded contract.
    let Some(comp) = (unsafe { component(c) }) else {
        return Status::Error;
    };
    match catch_unwind(AssertUnwindSafe(|| comp.inst.run(f, body))) {
        Ok(s) => s,
        Err(p) => {
            let msg = panic_text(&*p);
            // SAFETY: as above; the borrow inside the closure ended with the unwind.
            if let Some(comp) = unsafe { component(c) } {
                let _ = catch_unwind(AssertUnwindSafe(|| comp.inst.fatal(f, &msg)));
            }
            Status::Fatal
        }
    }
}

/// A slice from a C array; null is fine for `n == 0`.
///
/// # Safety
/// For `n > 0`, `p` points to `n` readable `T`s that live for `'a`.
pub unsafe fn in_slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], Fail> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(Fail::error(format!("{what} is NULL with n = {n}")));
    }
    if !p.is_aligned() || n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(Fail::error(format!(
            "{what} is misaligned or too long (n = {n})"
        )));
    }
    // SAFETY: non-null, aligned, and the caller guarantees n readable elements.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// A mutable slice from a C array; null is fine for `n == 0`.
///
/// # Safety
/// For `n > 0`, `p` points to `n` writable `T`s that live for `'a`, not aliased.
pub unsafe fn out_slice<'a, T>(p: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Fail> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(Fail::error(format!("{what} is NULL with n = {n}")));
    }
    if !p.is_aligned() || n > isize::MAX as usize / std::mem::size_of::<T>().max(1) {
        return Err(Fail::error(format!(
            "{what} is misaligned or too long (n = {n})"
        )));
    }
    // SAFETY: non-null, aligned, and the caller guarantees n writable elements.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// Checks an out pointer for one value: null or misaligned is an error.
fn check_out<T>(p: *mut T, what: &str) -> Result<(), Fail> {
    if p.is_null() || !p.is_aligned() {
        return Err(Fail::error(format!("{what} is NULL or misaligned")));
    }
    Ok(())
}

/// Writes one value through an out pointer (checked by [`check_out`] first).
///
/// # Safety
/// `p` is null or valid for a write of `T`.
unsafe fn write_out<T>(p: *mut T, v: T, what: &str) -> Result<(), Fail> {
    check_out(p, what)?;
    // SAFETY: checked non-null and aligned; the caller guarantees validity.
    unsafe { p.write(v) };
    Ok(())
}

/// A C string as UTF-8 (None for null).
///
/// # Safety
/// `s` is null or a NUL-terminated string.
unsafe fn opt_str<'a>(s: Fmi2String) -> Option<std::borrow::Cow<'a, str>> {
    if s.is_null() {
        None
    } else {
        // SAFETY: non-null NUL-terminated string per the contract.
        Some(unsafe { CStr::from_ptr(s) }.to_string_lossy())
    }
}

/// The FMU state behind `s`.
///
/// # Safety
/// `s` is null or a pointer handed out by this module and not yet freed.
unsafe fn state_box<'a>(s: Fmi2FmuState) -> Result<&'a mut StateBox, Fail> {
    if s.is_null() || !(s as *const StateBox).is_aligned() {
        return Err(Fail::error(
            "FMUstate is NULL or not an FMU state of this FMU",
        ));
    }
    // SAFETY: per the contract it came from Box::into_raw(Box<StateBox>).
    let b = unsafe { &mut *(s as *mut StateBox) };
    if b.magic != STATE_MAGIC {
        return Err(Fail::error(
            "FMUstate is not an FMU state of this FMU (or was freed)",
        ));
    }
    Ok(b)
}

// ---------------------------------------------------------------------- instantiation

/// fmi2Instantiate.
///
/// # Safety
/// Pointers are null or valid C strings / a valid callback struct.
pub unsafe fn instantiate(
    instance_name: Fmi2String,
    fmu_type: c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() || !functions.is_aligned() {
            return ptr::null_mut();
        }
        // SAFETY: non-null and aligned; the environment passes a valid struct. Copied by value.
        let cb = unsafe { ptr::read(functions) };
        // SAFETY: C strings per the contract.
        let (name, guid, res) = unsafe {
            (
                opt_str(instance_name),
                opt_str(guid),
                opt_str(resource_location),
            )
        };
        let sink = CLogger {
            logger: cb.logger,
            env: cb.component_environment,
            name: to_cstring(name.as_deref().unwrap_or("")),
        };
        let Some(name) = name else {
            sink.log(
                Status::Error,
                "logStatusError",
                "fmi2Instantiate: instanceName is NULL",
            );
            return ptr::null_mut();
        };
        let Some(guid) = guid else {
            sink.log(
                Status::Error,
                "logStatusError",
                "fmi2Instantiate: fmuGUID is NULL",
            );
            return ptr::null_mut();
        };
        match Instance::instantiate(
            &name,
            fmu_type,
            &guid,
            res.as_deref(),
            visible != 0,
            logging_on != 0,
            Box::new(sink),
        ) {
            Some(inst) => Box::into_raw(Box::new(Component {
                magic: COMPONENT_MAGIC,
                inst,
            })) as Fmi2Component,
            None => ptr::null_mut(),
        }
    }));
    r.unwrap_or(ptr::null_mut())
}

/// fmi2FreeInstance.
///
/// # Safety
/// `c` is null or a live component; it is invalid afterwards.
pub unsafe fn free_instance(c: Fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: forwarded contract.
        if let Some(comp) = unsafe { component(c) } {
            comp.magic = 0;
            // SAFETY: the pointer came from Box::into_raw and is freed exactly once (magic
            // cleared first, so a second call with the same pointer is ignored while the memory
            // is not reused).
            drop(unsafe { Box::from_raw(c as *mut Component) });
        }
    }));
}

/// fmi2SetDebugLogging.
///
/// # Safety
/// `categories` is null or points to `n` C strings.
pub unsafe fn set_debug_logging(
    c: Fmi2Component,
    on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::SetDebugLogging, |inst| {
            let ptrs = in_slice(categories, n, "categories[]")?;
            let mut names = Vec::with_capacity(n);
            for (i, &p) in ptrs.iter().enumerate() {
                match opt_str(p) {
                    Some(s) => names.push(s.into_owned()),
                    None => return Err(Fail::error(format!("categories[{i}] is NULL"))),
                }
            }
            let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
            inst.set_debug_logging_inner(on != 0, &refs)
        })
    }
}

// ---------------------------------------------------------------------- get / set

macro_rules! getter {
    ($(#[$m:meta])* $fn:ident, $func:ident, $t:ty, $inner:ident) => {
        $(#[$m])*
        /// # Safety
        /// `vr` and `value` are null or point to `nvr` elements.
        pub unsafe fn $fn(c: Fmi2Component, vr: *const Fmi2ValueReference, nvr: usize, value: *mut $t) -> Status {
            // SAFETY: forwarded contract.
            unsafe {
                with_instance(c, Func::$func, |inst| {
                    let vrs = in_slice(vr, nvr, "vr[]")?;
                    let vals = out_slice(value, nvr, "value[]")?;
                    inst.$inner(vrs, vals)
                })
            }
        }
    };
}

macro_rules! setter {
    ($(#[$m:meta])* $fn:ident, $func:ident, $t:ty, $inner:ident) => {
        $(#[$m])*
        /// # Safety
        /// `vr` and `value` are null or point to `nvr` elements.
        pub unsafe fn $fn(c: Fmi2Component, vr: *const Fmi2ValueReference, nvr: usize, value: *const $t) -> Status {
            // SAFETY: forwarded contract.
            unsafe {
                with_instance(c, Func::$func, |inst| {
                    let vrs = in_slice(vr, nvr, "vr[]")?;
                    let vals = in_slice(value, nvr, "value[]")?;
                    inst.$inner(vrs, vals)
                })
            }
        }
    };
}

getter!(
    /// fmi2GetReal.
    get_real, GetReal, f64, get_real_inner
);
getter!(
    /// fmi2GetInteger.
    get_integer, GetInteger, c_int, get_integer_inner
);
getter!(
    /// fmi2GetBoolean.
    get_boolean, GetBoolean, Fmi2Boolean, get_boolean_inner
);
setter!(
    /// fmi2SetReal.
    set_real, SetReal, f64, set_real_inner
);
/// fmi2SetRealInputDerivatives (first order only: inputs linear over the next step).
///
/// # Safety
/// `vr`, `order` and `value` are null or point to `nvr` elements.
pub unsafe fn set_real_input_derivatives(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    order: *const c_int,
    value: *const f64,
) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::SetRealInputDerivatives, |inst| {
            let vrs = in_slice(vr, nvr, "vr[]")?;
            let orders = in_slice(order, nvr, "order[]")?;
            let vals = in_slice(value, nvr, "value[]")?;
            inst.set_real_input_derivatives_inner(vrs, orders, vals)
        })
    }
}
/// fmi2GetRealOutputDerivatives.
///
/// # Safety
/// `vr`, `order` and `value` are null or point to `nvr` elements.
pub unsafe fn get_real_output_derivatives(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    order: *const c_int,
    value: *mut f64,
) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::GetRealOutputDerivatives, |inst| {
            let vrs = in_slice(vr, nvr, "vr[]")?;
            let orders = in_slice(order, nvr, "order[]")?;
            let vals = out_slice(value, nvr, "value[]")?;
            inst.get_real_output_derivatives_inner(vrs, orders, vals)
        })
    }
}
setter!(
    /// fmi2SetInteger.
    set_integer, SetInteger, c_int, set_integer_inner
);
setter!(
    /// fmi2SetBoolean.
    set_boolean, SetBoolean, Fmi2Boolean, set_boolean_inner
);

/// fmi2GetString / fmi2SetString (`set` chooses the function): no String variables.
///
/// # Safety
/// `vr` and `value` are null or point to `nvr` elements.
pub unsafe fn string_access(
    c: Fmi2Component,
    set: bool,
    vr: *const Fmi2ValueReference,
    nvr: usize,
    value: *const Fmi2String,
) -> Status {
    let f = if set {
        Func::SetString
    } else {
        Func::GetString
    };
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, f, |inst| {
            let vrs = in_slice(vr, nvr, "vr[]")?;
            in_slice(value, nvr, "value[]")?;
            inst.string_inner(vrs)
        })
    }
}

// ---------------------------------------------------------------------- experiment, modes, steps

/// fmi2SetupExperiment.
///
/// # Safety
/// `c` is null or a live component.
pub unsafe fn setup_experiment(
    c: Fmi2Component,
    tolerance_defined: Fmi2Boolean,
    tolerance: f64,
    start: f64,
    stop_defined: Fmi2Boolean,
    stop: f64,
) -> Status {
    let tol = (tolerance_defined != 0).then_some(tolerance);
    let stop = (stop_defined != 0).then_some(stop);
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::SetupExperiment, |i| {
            i.setup_experiment_inner(tol, start, stop)
        })
    }
}

/// A mode-changing call without arguments (enter/exit initialization, terminate, reset).
///
/// # Safety
/// `c` is null or a live component.
pub unsafe fn simple(c: Fmi2Component, f: Func) -> Status {
    // SAFETY: forwarded contract.
    unsafe { with_instance(c, f, |i| i.simple_inner(f)) }
}

/// fmi2DoStep.
///
/// # Safety
/// `c` is null or a live component.
pub unsafe fn do_step(c: Fmi2Component, t: f64, h: f64) -> Status {
    // SAFETY: forwarded contract.
    unsafe { with_instance(c, Func::DoStep, |i| i.do_step_inner(t, h)) }
}

/// fmi2CancelStep.
///
/// # Safety
/// `c` is null or a live component.
pub unsafe fn cancel_step(c: Fmi2Component) -> Status {
    // SAFETY: forwarded contract.
    unsafe { with_instance(c, Func::CancelStep, |i| i.cancel_step_inner()) }
}

/// An unsupported function (directional derivatives, input/output derivatives).
///
/// # Safety
/// `c` is null or a live component.
pub unsafe fn unsupported(c: Fmi2Component, f: Func) -> Status {
    // SAFETY: forwarded contract.
    unsafe { with_instance(c, f, |i| i.unsupported_inner(f)) }
}

/// fmi2GetStatus.
///
/// # Safety
/// `value` is null or writable.
pub unsafe fn get_status(c: Fmi2Component, kind: c_int, value: *mut c_int) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::GetStatus, |i| {
            // the out pointer first, as the other four status getters: a NULL value is fmi2Error
            check_out(value, "value")?;
            let s = i.get_status_inner(kind)?;
            write_out(value, s as c_int, "value")?;
            Ok(Status::Ok)
        })
    }
}

/// fmi2GetRealStatus.
///
/// # Safety
/// `value` is null or writable.
pub unsafe fn get_real_status(c: Fmi2Component, kind: c_int, value: *mut f64) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::GetRealStatus, |i| {
            check_out(value, "value")?;
            let x = i.get_real_status_inner(kind)?;
            // SAFETY: checked above; the caller guarantees validity.
            value.write(x);
            Ok(Status::Ok)
        })
    }
}

/// fmi2GetIntegerStatus.
///
/// # Safety
/// `value` is null or writable.
pub unsafe fn get_integer_status(c: Fmi2Component, kind: c_int, value: *mut c_int) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::GetIntegerStatus, |i| {
            check_out(value, "value")?;
            let x = i.get_integer_status_inner(kind)?;
            // SAFETY: checked above; the caller guarantees validity.
            value.write(x);
            Ok(Status::Ok)
        })
    }
}

/// fmi2GetBooleanStatus.
///
/// # Safety
/// `value` is null or writable.
pub unsafe fn get_boolean_status(c: Fmi2Component, kind: c_int, value: *mut Fmi2Boolean) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::GetBooleanStatus, |i| {
            check_out(value, "value")?;
            let x = i.get_boolean_status_inner(kind)?;
            // SAFETY: checked above; the caller guarantees validity.
            value.write(Fmi2Boolean::from(x));
            Ok(Status::Ok)
        })
    }
}

/// fmi2GetStringStatus.
///
/// # Safety
/// `value` is null or writable.
pub unsafe fn get_string_status(c: Fmi2Component, kind: c_int, value: *mut Fmi2String) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::GetStringStatus, |i| {
            check_out(value, "value")?;
            i.get_string_status_inner(kind)?;
            Ok(Status::Ok)
        })
    }
}

// ---------------------------------------------------------------------- FMU state

/// fmi2GetFMUstate: a new state, or overwrite `*state` when it is not null.
///
/// # Safety
/// `state` is null or writable; `*state` is null or a live FMU state of this FMU.
pub unsafe fn get_fmu_state(c: Fmi2Component, state: *mut Fmi2FmuState) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::GetFMUstate, |i| {
            if state.is_null() {
                return Err(Fail::error("FMUstate (the pointer to the state) is NULL"));
            }
            let cur = *state;
            let snap = i.get_fmu_state_inner()?;
            if cur.is_null() {
                let b = Box::new(StateBox {
                    magic: STATE_MAGIC,
                    snap,
                    bytes: None,
                });
                *state = Box::into_raw(b) as Fmi2FmuState;
            } else {
                let b = state_box(cur)?;
                b.snap = snap;
                b.bytes = None;
            }
            Ok(Status::Ok)
        })
    }
}

/// fmi2SetFMUstate.
///
/// # Safety
/// `state` is null or a live FMU state of this FMU.
pub unsafe fn set_fmu_state(c: Fmi2Component, state: Fmi2FmuState) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::SetFMUstate, |i| {
            let b = state_box(state)?;
            i.set_fmu_state_inner(&b.snap)
        })
    }
}

/// fmi2FreeFMUstate (`*state` null: nothing to do).
///
/// # Safety
/// `state` is null or writable; `*state` is null or a live FMU state of this FMU.
pub unsafe fn free_fmu_state(c: Fmi2Component, state: *mut Fmi2FmuState) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::FreeFMUstate, |_| {
            if state.is_null() {
                return Err(Fail::error("FMUstate (the pointer to the state) is NULL"));
            }
            let cur = *state;
            if cur.is_null() {
                return Ok(Status::Ok);
            }
            let b = state_box(cur)?;
            b.magic = 0;
            drop(Box::from_raw(cur as *mut StateBox));
            *state = ptr::null_mut();
            Ok(Status::Ok)
        })
    }
}

fn cached_bytes<'a>(i: &Instance, b: &'a mut StateBox) -> Result<&'a [u8], Fail> {
    if b.bytes.is_none() {
        b.bytes = Some(i.serialize_inner(&b.snap)?);
    }
    Ok(b.bytes.as_deref().unwrap_or(&[]))
}

/// fmi2SerializedFMUstateSize.
///
/// # Safety
/// `state` is null or a live FMU state; `size` is null or writable.
pub unsafe fn serialized_size(c: Fmi2Component, state: Fmi2FmuState, size: *mut usize) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::SerializedFMUstateSize, |i| {
            let b = state_box(state)?;
            let n = cached_bytes(i, b)?.len();
            write_out(size, n, "size")?;
            Ok(Status::Ok)
        })
    }
}

/// fmi2SerializeFMUstate (`size` must be the one of fmi2SerializedFMUstateSize).
///
/// # Safety
/// `state` is null or a live FMU state; `buf` is null or has `size` writable bytes.
pub unsafe fn serialize(
    c: Fmi2Component,
    state: Fmi2FmuState,
    buf: *mut c_char,
    size: usize,
) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::SerializeFMUstate, |i| {
            let b = state_box(state)?;
            let bytes = cached_bytes(i, b)?;
            if size != bytes.len() {
                return Err(Fail::error(format!(
                    "size = {size}, but the state has {} bytes (fmi2SerializedFMUstateSize)",
                    bytes.len()
                )));
            }
            let out = out_slice(buf as *mut u8, size, "serializedState[]")?;
            out.copy_from_slice(bytes);
            Ok(Status::Ok)
        })
    }
}

/// fmi2DeSerializeFMUstate: always allocates a new state into `*state`.
///
/// # Safety
/// `buf` is null or has `size` readable bytes; `state` is null or writable.
pub unsafe fn deserialize(
    c: Fmi2Component,
    buf: *const c_char,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Status {
    // SAFETY: forwarded contract.
    unsafe {
        with_instance(c, Func::DeSerializeFMUstate, |i| {
            if state.is_null() {
                return Err(Fail::error("FMUstate (the pointer to the state) is NULL"));
            }
            let bytes = in_slice(buf as *const u8, size, "serializedState[]")?;
            let snap = i.deserialize_inner(bytes)?;
            let b = Box::new(StateBox {
                magic: STATE_MAGIC,
                snap,
                bytes: None,
            });
            *state = Box::into_raw(b) as Fmi2FmuState;
            Ok(Status::Ok)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The panic boundary: a panic inside an FMI function body becomes fmi2Fatal, is logged,
    /// and leaves the instance usable only for fmi2FreeInstance.
    #[test]
    fn panic_becomes_fatal() {
        let cb = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: ptr::null_mut(),
        };
        let guid = CString::new(super::super::vars::GUID).unwrap();
        let name = CString::new("p").unwrap();
        unsafe {
            let c = instantiate(name.as_ptr(), 1, guid.as_ptr(), ptr::null(), &cb, 0, 0);
            assert!(!c.is_null());
            let prev = std::panic::take_hook();
            std::panic::set_hook(Box::new(|_| {}));
            let s = with_instance(c, Func::SetReal, |_| panic!("boom"));
            std::panic::set_hook(prev);
            assert_eq!(s, Status::Fatal);
            assert_eq!(simple(c, Func::Reset), Status::Error);
            assert_eq!(
                component(c).unwrap().inst.mode(),
                super::super::machine::Mode::Fatal
            );
            free_instance(c);
        }
    }
}
