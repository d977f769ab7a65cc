//! Test harness shared by tests/fmi_*.rs and tests/bench/fmi_overhead.rs: loads the built cdylib
//! (libpgep.so) with libloading, resolves every FMI function, and wraps an instance with a
//! recording logger.
//!
//! The library is found next to the test executable (`<target>/<profile>/deps/..`), so
//! `cargo test --release` (which builds the cdylib of the package too) finds the matching
//! build whatever CARGO_TARGET_DIR is; `PGEP_LIB=/path/libpgep.so` overrides.
#![allow(dead_code, non_snake_case)]

use libloading::Library;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::PathBuf;
use std::sync::Mutex;

pub const OK: c_int = 0;
pub const WARNING: c_int = 1;
pub const DISCARD: c_int = 2;
pub const ERROR: c_int = 3;
pub const FATAL: c_int = 4;
pub const CO_SIMULATION: c_int = 1;

pub type Comp = *mut c_void;
pub type Vr = u32;
type LoggerFn =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...);

#[repr(C)]
pub struct Callbacks {
    pub logger: Option<LoggerFn>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    pub component_environment: *mut c_void,
}

/// One logged message.
#[derive(Debug, Clone)]
pub struct Msg {
    pub status: c_int,
    pub instance: String,
    pub category: String,
    pub message: String,
    /// The format string the FMU passed (must be "%s").
    pub format: String,
}

/// What the logger's componentEnvironment points to.
pub struct Env {
    pub tag: u64,
    pub msgs: Mutex<Vec<Msg>>,
}

pub const ENV_TAG: u64 = 0x1234_5678_9abc_def0;

unsafe fn s(p: *const c_char) -> String {
    if p.is_null() {
        "<null>".into()
    } else {
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// Non-variadic stand-in for the variadic fmi2CallbackLogger (Rust cannot define variadic
/// functions on stable). The FMU always calls it with the format "%s" and exactly one string
/// argument, which the x86-64 System V and AArch64 Linux ABIs pass like a sixth fixed pointer
/// argument; the format is recorded so the tests check that it is "%s".
unsafe extern "C" fn record(
    env: *mut c_void,
    name: *const c_char,
    status: c_int,
    category: *const c_char,
    format: *const c_char,
    arg: *const c_char,
) {
    let env = unsafe { &*(env as *const Env) };
    assert_eq!(
        env.tag, ENV_TAG,
        "componentEnvironment not passed back unchanged"
    );
    let format = unsafe { s(format) };
    let message = if format == "%s" {
        unsafe { s(arg) }
    } else {
        format.clone()
    };
    env.msgs.lock().unwrap().push(Msg {
        status,
        instance: unsafe { s(name) },
        category: unsafe { s(category) },
        message,
        format,
    });
}

pub fn logger() -> LoggerFn {
    type Fixed = unsafe extern "C" fn(
        *mut c_void,
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const c_char,
    );
    // SAFETY: see `record`; the FMU passes exactly these six arguments.
    unsafe { std::mem::transmute::<Fixed, LoggerFn>(record as Fixed) }
}

macro_rules! api {
    ($($name:ident : fn($($a:ty),*) $(-> $r:ty)?;)*) => {
        /// Every FMI 2.0 CS function of the library.
        pub struct Api { $(pub $name: unsafe extern "C" fn($($a),*) $(-> $r)?,)* }
        /// Symbol names.
        pub const SYMBOLS: &[&str] = &[$(stringify!($name)),*];
        impl Api {
            unsafe fn load(lib: &Library) -> Result<Api, String> {
                Ok(Api { $($name: unsafe {
                    *lib.get::<unsafe extern "C" fn($($a),*) $(-> $r)?>(concat!(stringify!($name), "\0").as_bytes())
                        .map_err(|e| format!("{}: {e}", stringify!($name)))?
                },)* })
            }
        }
    };
}

api! {
    fmi2GetTypesPlatform: fn() -> *const c_char;
    fmi2GetVersion: fn() -> *const c_char;
    fmi2SetDebugLogging: fn(Comp, c_int, usize, *const *const c_char) -> c_int;
    fmi2Instantiate: fn(*const c_char, c_int, *const c_char, *const c_char, *const Callbacks, c_int, c_int) -> Comp;
    fmi2FreeInstance: fn(Comp);
    fmi2SetupExperiment: fn(Comp, c_int, f64, f64, c_int, f64) -> c_int;
    fmi2EnterInitializationMode: fn(Comp) -> c_int;
    fmi2ExitInitializationMode: fn(Comp) -> c_int;
    fmi2Terminate: fn(Comp) -> c_int;
    fmi2Reset: fn(Comp) -> c_int;
    fmi2GetReal: fn(Comp, *const Vr, usize, *mut f64) -> c_int;
    fmi2GetInteger: fn(Comp, *const Vr, usize, *mut c_int) -> c_int;
    fmi2GetBoolean: fn(Comp, *const Vr, usize, *mut c_int) -> c_int;
    fmi2GetString: fn(Comp, *const Vr, usize, *mut *const c_char) -> c_int;
    fmi2SetReal: fn(Comp, *const Vr, usize, *const f64) -> c_int;
    fmi2SetInteger: fn(Comp, *const Vr, usize, *const c_int) -> c_int;
    fmi2SetBoolean: fn(Comp, *const Vr, usize, *const c_int) -> c_int;
    fmi2SetString: fn(Comp, *const Vr, usize, *const *const c_char) -> c_int;
    fmi2GetFMUstate: fn(Comp, *mut *mut c_void) -> c_int;
    fmi2SetFMUstate: fn(Comp, *mut c_void) -> c_int;
    fmi2FreeFMUstate: fn(Comp, *mut *mut c_void) -> c_int;
    fmi2SerializedFMUstateSize: fn(Comp, *mut c_void, *mut usize) -> c_int;
    fmi2SerializeFMUstate: fn(Comp, *mut c_void, *mut c_char, usize) -> c_int;
    fmi2DeSerializeFMUstate: fn(Comp, *const c_char, usize, *mut *mut c_void) -> c_int;
    fmi2GetDirectionalDerivative: fn(Comp, *const Vr, usize, *const Vr, usize, *const f64, *mut f64) -> c_int;
    fmi2SetRealInputDerivatives: fn(Comp, *const Vr, usize, *const c_int, *const f64) -> c_int;
    fmi2GetRealOutputDerivatives: fn(Comp, *const Vr, usize, *const c_int, *mut f64) -> c_int;
    fmi2DoStep: fn(Comp, f64, f64, c_int) -> c_int;
    fmi2CancelStep: fn(Comp) -> c_int;
    fmi2GetStatus: fn(Comp, c_int, *mut c_int) -> c_int;
    fmi2GetRealStatus: fn(Comp, c_int, *mut f64) -> c_int;
    fmi2GetIntegerStatus: fn(Comp, c_int, *mut c_int) -> c_int;
    fmi2GetBooleanStatus: fn(Comp, c_int, *mut c_int) -> c_int;
    fmi2GetStringStatus: fn(Comp, c_int, *mut *const c_char) -> c_int;
}

/// The loaded library and its functions.
pub struct Fmi {
    pub api: Api,
    pub path: PathBuf,
    _lib: Library,
}

/// Where libpgep.so is.
pub fn lib_path() -> PathBuf {
    if let Ok(p) = std::env::var("PGEP_LIB") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("current_exe");
    let deps = exe.parent().expect("deps dir").to_path_buf();
    let profile = deps.parent().expect("profile dir").to_path_buf();
    for c in [deps.join("libpgep.so"), profile.join("libpgep.so")] {
        if c.is_file() {
            return c;
        }
    }
    panic!(
        "libpgep.so not found beside {} (run `cargo test --release`, or set PGEP_LIB)",
        exe.display()
    );
}

impl Fmi {
    pub fn load() -> Fmi {
        let path = lib_path();
        // SAFETY: loading our own cdylib; its initialisers are Rust's (none of ours).
        let lib = unsafe { Library::new(&path) }
            .unwrap_or_else(|e| panic!("load {}: {e}", path.display()));
        let api = unsafe { Api::load(&lib) }.unwrap_or_else(|e| panic!("resolve: {e}"));
        Fmi {
            api,
            path,
            _lib: lib,
        }
    }
}

/// An instance with a recording logger; freed on drop.
pub struct Fmu<'a> {
    pub fmi: &'a Fmi,
    pub c: Comp,
    pub env: Box<Env>,
}

pub fn cstr(s: &str) -> CString {
    CString::new(s).unwrap()
}

impl<'a> Fmu<'a> {
    /// Instantiates with the right GUID, logging on. The name and the callback struct are
    /// temporaries (the FMU must copy them).
    pub fn new(fmi: &'a Fmi, name: &str) -> Fmu<'a> {
        Self::try_new(fmi, name, pgep::fmi2::GUID, CO_SIMULATION)
            .0
            .expect("fmi2Instantiate returned NULL")
    }

    pub fn try_new(fmi: &'a Fmi, name: &str, guid: &str, ty: c_int) -> (Option<Fmu<'a>>, Vec<Msg>) {
        let env = Box::new(Env {
            tag: ENV_TAG,
            msgs: Mutex::new(Vec::new()),
        });
        let c = {
            let cb = Callbacks {
                logger: Some(logger()),
                allocate_memory: None,
                free_memory: None,
                step_finished: None,
                component_environment: &*env as *const Env as *mut c_void,
            };
            let name = cstr(name);
            let guid = cstr(guid);
            let res = cstr("file:///tmp/pgep%20resources");
            unsafe {
                (fmi.api.fmi2Instantiate)(name.as_ptr(), ty, guid.as_ptr(), res.as_ptr(), &cb, 0, 1)
            }
        };
        let msgs = env.msgs.lock().unwrap().clone();
        if c.is_null() {
            (None, msgs)
        } else {
            (Some(Fmu { fmi, c, env }), msgs)
        }
    }

    pub fn msgs(&self) -> Vec<Msg> {
        self.env.msgs.lock().unwrap().clone()
    }
    pub fn clear(&self) {
        self.env.msgs.lock().unwrap().clear();
    }
    pub fn errors(&self) -> Vec<Msg> {
        self.msgs()
            .into_iter()
            .filter(|m| m.status >= DISCARD)
            .collect()
    }

    pub fn setup(&self, stop: Option<f64>) -> c_int {
        unsafe {
            (self.fmi.api.fmi2SetupExperiment)(
                self.c,
                0,
                0.0,
                0.0,
                stop.is_some() as c_int,
                stop.unwrap_or(0.0),
            )
        }
    }
    pub fn setup_tol(&self, tol: f64, start: f64, stop: Option<f64>) -> c_int {
        unsafe {
            (self.fmi.api.fmi2SetupExperiment)(
                self.c,
                1,
                tol,
                start,
                stop.is_some() as c_int,
                stop.unwrap_or(0.0),
            )
        }
    }
    pub fn enter(&self) -> c_int {
        unsafe { (self.fmi.api.fmi2EnterInitializationMode)(self.c) }
    }
    pub fn exit(&self) -> c_int {
        unsafe { (self.fmi.api.fmi2ExitInitializationMode)(self.c) }
    }
    /// setup (stop time), enter, exit: all must be OK.
    pub fn init(&self, stop: Option<f64>) {
        assert_eq!(self.setup(stop), OK);
        assert_eq!(self.enter(), OK);
        assert_eq!(self.exit(), OK, "{:?}", self.errors());
    }
    pub fn set_real(&self, vr: Vr, x: f64) -> c_int {
        unsafe { (self.fmi.api.fmi2SetReal)(self.c, &vr, 1, &x) }
    }
    pub fn set_int(&self, vr: Vr, x: c_int) -> c_int {
        unsafe { (self.fmi.api.fmi2SetInteger)(self.c, &vr, 1, &x) }
    }
    pub fn set_bool(&self, vr: Vr, x: bool) -> c_int {
        let v = x as c_int;
        unsafe { (self.fmi.api.fmi2SetBoolean)(self.c, &vr, 1, &v) }
    }
    pub fn get_reals(&self, vrs: &[Vr]) -> (c_int, Vec<f64>) {
        let mut v = vec![f64::NAN; vrs.len()];
        let s =
            unsafe { (self.fmi.api.fmi2GetReal)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr()) };
        (s, v)
    }
    pub fn reals(&self, vrs: &[Vr]) -> Vec<f64> {
        let (s, v) = self.get_reals(vrs);
        assert_eq!(s, OK, "fmi2GetReal: {:?}", self.errors());
        v
    }
    pub fn ints(&self, vrs: &[Vr]) -> Vec<c_int> {
        let mut v = vec![0; vrs.len()];
        let s = unsafe {
            (self.fmi.api.fmi2GetInteger)(self.c, vrs.as_ptr(), vrs.len(), v.as_mut_ptr())
        };
        assert_eq!(s, OK, "fmi2GetInteger: {:?}", self.errors());
        v
    }
    pub fn step(&self, t: f64, h: f64) -> c_int {
        unsafe { (self.fmi.api.fmi2DoStep)(self.c, t, h, 1) }
    }
    /// Steps of h from t0 to t1, recording `vrs` after each step (rows).
    pub fn run(&self, t0: f64, t1: f64, h: f64, vrs: &[Vr]) -> Vec<Vec<f64>> {
        let n = ((t1 - t0) / h).round() as usize;
        let mut rows = Vec::with_capacity(n);
        for k in 0..n {
            let s = self.step(t0 + k as f64 * h, h);
            assert_eq!(
                s,
                OK,
                "fmi2DoStep at {}: {:?}",
                t0 + k as f64 * h,
                self.errors()
            );
            rows.push(self.reals(vrs));
        }
        rows
    }
    pub fn get_state(&self) -> *mut c_void {
        let mut st: *mut c_void = std::ptr::null_mut();
        assert_eq!(
            unsafe { (self.fmi.api.fmi2GetFMUstate)(self.c, &mut st) },
            OK
        );
        st
    }
    pub fn set_state(&self, st: *mut c_void) -> c_int {
        unsafe { (self.fmi.api.fmi2SetFMUstate)(self.c, st) }
    }
    pub fn free_state(&self, mut st: *mut c_void) {
        assert_eq!(
            unsafe { (self.fmi.api.fmi2FreeFMUstate)(self.c, &mut st) },
            OK
        );
        assert!(st.is_null());
    }
    pub fn serialize(&self, st: *mut c_void) -> Vec<u8> {
        let mut n = 0usize;
        assert_eq!(
            unsafe { (self.fmi.api.fmi2SerializedFMUstateSize)(self.c, st, &mut n) },
            OK
        );
        let mut buf = vec![0u8; n];
        assert_eq!(
            unsafe {
                (self.fmi.api.fmi2SerializeFMUstate)(self.c, st, buf.as_mut_ptr() as *mut c_char, n)
            },
            OK
        );
        buf
    }
    pub fn deserialize(&self, b: &[u8]) -> (c_int, *mut c_void) {
        let mut st: *mut c_void = std::ptr::null_mut();
        let s = unsafe {
            (self.fmi.api.fmi2DeSerializeFMUstate)(
                self.c,
                b.as_ptr() as *const c_char,
                b.len(),
                &mut st,
            )
        };
        (s, st)
    }
    pub fn terminate(&self) -> c_int {
        unsafe { (self.fmi.api.fmi2Terminate)(self.c) }
    }
    pub fn reset(&self) -> c_int {
        unsafe { (self.fmi.api.fmi2Reset)(self.c) }
    }
    pub fn debug_logging(&self, on: bool, cats: &[&str]) -> c_int {
        let cs: Vec<CString> = cats.iter().map(|c| cstr(c)).collect();
        let ps: Vec<*const c_char> = cs.iter().map(|c| c.as_ptr()).collect();
        unsafe { (self.fmi.api.fmi2SetDebugLogging)(self.c, on as c_int, ps.len(), ps.as_ptr()) }
    }
    /// Integrator steps (accepted + rejected) that the `logSolver` line of the last fmi2DoStep
    /// reports (debug logging of `logSolver` must be on).
    pub fn steps_of_last_step(&self) -> u64 {
        let line = self
            .msgs()
            .into_iter()
            .rev()
            .find(|m| m.category == "logSolver" && m.message.contains("fmi2DoStep"))
            .expect("logSolver line of fmi2DoStep");
        // "fmi2DoStep a -> b: N accepted, M rejected steps, ..."
        let num = |word: &str| -> u64 {
            let head = &line.message[..line.message.find(word).unwrap()];
            head.split_whitespace().last().unwrap().parse().unwrap()
        };
        num(" accepted") + num(" rejected")
    }
    pub fn last_successful_time(&self) -> (c_int, f64) {
        let mut t = f64::NAN;
        let s = unsafe { (self.fmi.api.fmi2GetRealStatus)(self.c, 2, &mut t) };
        (s, t)
    }
}

impl Drop for Fmu<'_> {
    fn drop(&mut self) {
        unsafe { (self.fmi.api.fmi2FreeInstance)(self.c) };
    }
}

/// Resident set size of this process in bytes (/proc/self/statm).
pub fn rss_bytes() -> usize {
    let s = std::fs::read_to_string("/proc/self/statm").expect("statm");
    let pages: usize = s
        .split_whitespace()
        .nth(1)
        .expect("rss field")
        .parse()
        .expect("pages");
    pages * 4096
}
