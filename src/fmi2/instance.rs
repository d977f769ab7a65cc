//! The safe FMU instance: FMI bookkeeping (mode, experiment, time, logging) around one
//! [`Simulation`]. No `unsafe` here; the C boundary (`boundary.rs`) hands in checked slices.
//!
//! Every FMI function goes through [`Instance::run`], which enforces the state machine of the
//! FMI 2.0 Co-Simulation standard (one table of allowed modes per function, [`Func::allowed`]),
//! logs a failure once with the function's name, and applies the status to the mode:
//! `fmi2Error` → [`Mode::Error`] (only Get*, FMU-state calls, Reset and FreeInstance remain),
//! `fmi2Fatal` → [`Mode::Fatal`] (only FreeInstance), `fmi2Discard` of `fmi2DoStep` →
//! [`Mode::StepFailed`].

use super::state::{self, Snapshot};
use super::vars::{
    self, Access, Causality, InputSlot, Value, VarType, Variable, GUID, LOG_CATEGORIES,
};
use crate::inputs::{Inputs, Ramp};
use crate::params::{Params, ShaperKind};
use crate::sim::{Outputs, SimError, Simulation, SolverSettings};
use crate::solver::SolverStats;
use std::path::PathBuf;

/// fmi2Status.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    /// fmi2OK.
    Ok = 0,
    /// fmi2Warning.
    Warning = 1,
    /// fmi2Discard.
    Discard = 2,
    /// fmi2Error.
    Error = 3,
    /// fmi2Fatal.
    Fatal = 4,
    /// fmi2Pending (never returned: steps are synchronous).
    Pending = 5,
}

/// Receives the log messages of an instance (the C boundary forwards them to the
/// environment's logger callback).
pub trait LogSink {
    /// One message; `category` is one of the model description's LogCategories.
    fn log(&self, status: Status, category: &str, message: &str);
}

/// A sink that drops every message.
pub struct NoLog;

impl LogSink for NoLog {
    fn log(&self, _status: Status, _category: &str, _message: &str) {}
}

/// fmi2Type.
pub const FMI2_MODEL_EXCHANGE: i32 = 0;
/// fmi2Type.
pub const FMI2_CO_SIMULATION: i32 = 1;

/// fmi2StatusKind values.
pub mod status_kind {
    /// fmi2DoStepStatus.
    pub const DO_STEP_STATUS: i32 = 0;
    /// fmi2PendingStatus.
    pub const PENDING_STATUS: i32 = 1;
    /// fmi2LastSuccessfulTime.
    pub const LAST_SUCCESSFUL_TIME: i32 = 2;
    /// fmi2Terminated.
    pub const TERMINATED: i32 = 3;
}

/// The modes of the FMI 2.0 Co-Simulation state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// After fmi2Instantiate / fmi2Reset.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode,
    /// Ready for fmi2DoStep.
    StepComplete,
    /// An asynchronous step runs (never: steps are synchronous).
    StepInProgress,
    /// fmi2DoStep returned fmi2Discard.
    StepFailed,
    /// A step was cancelled (never).
    StepCanceled,
    /// After fmi2Terminate.
    Terminated,
    /// A function returned fmi2Error.
    Error,
    /// A function returned fmi2Fatal: only fmi2FreeInstance is allowed.
    Fatal,
}

impl Mode {
    const ALL: [Mode; 9] = [
        Mode::Instantiated,
        Mode::InitializationMode,
        Mode::StepComplete,
        Mode::StepInProgress,
        Mode::StepFailed,
        Mode::StepCanceled,
        Mode::Terminated,
        Mode::Error,
        Mode::Fatal,
    ];
    fn bit(self) -> u16 {
        1 << (self as u16)
    }
    /// Name used in log messages.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Instantiated => "instantiated",
            Mode::InitializationMode => "initializationMode",
            Mode::StepComplete => "stepComplete",
            Mode::StepInProgress => "stepInProgress",
            Mode::StepFailed => "stepFailed",
            Mode::StepCanceled => "stepCanceled",
            Mode::Terminated => "terminated",
            Mode::Error => "error",
            Mode::Fatal => "fatal",
        }
    }
    /// Code in a serialized state.
    pub fn code(self) -> u8 {
        self as u8
    }
    /// Inverse of [`Mode::code`].
    pub fn from_code(c: u8) -> Option<Mode> {
        Mode::ALL
            .get(c as usize)
            .copied()
            .filter(|m| *m != Mode::Fatal)
    }
}

/// The FMI functions that take an instance.
#[allow(missing_docs)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    FreeInstance,
    GetReal,
    GetInteger,
    GetBoolean,
    GetString,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    GetFMUstate,
    SetFMUstate,
    FreeFMUstate,
    SerializedFMUstateSize,
    SerializeFMUstate,
    DeSerializeFMUstate,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    GetRealStatus,
    GetIntegerStatus,
    GetBooleanStatus,
    GetStringStatus,
}

const I: u16 = 1 << Mode::Instantiated as u16;
const IM: u16 = 1 << Mode::InitializationMode as u16;
const SC: u16 = 1 << Mode::StepComplete as u16;
const SP: u16 = 1 << Mode::StepInProgress as u16;
const SF: u16 = 1 << Mode::StepFailed as u16;
const SX: u16 = 1 << Mode::StepCanceled as u16;
const T: u16 = 1 << Mode::Terminated as u16;
const E: u16 = 1 << Mode::Error as u16;

impl Func {
    /// The C name.
    pub fn name(self) -> &'static str {
        match self {
            Func::SetDebugLogging => "fmi2SetDebugLogging",
            Func::SetupExperiment => "fmi2SetupExperiment",
            Func::EnterInitializationMode => "fmi2EnterInitializationMode",
            Func::ExitInitializationMode => "fmi2ExitInitializationMode",
            Func::Terminate => "fmi2Terminate",
            Func::Reset => "fmi2Reset",
            Func::FreeInstance => "fmi2FreeInstance",
            Func::GetReal => "fmi2GetReal",
            Func::GetInteger => "fmi2GetInteger",
            Func::GetBoolean => "fmi2GetBoolean",
            Func::GetString => "fmi2GetString",
            Func::SetReal => "fmi2SetReal",
            Func::SetInteger => "fmi2SetInteger",
            Func::SetBoolean => "fmi2SetBoolean",
            Func::SetString => "fmi2SetString",
            Func::GetFMUstate => "fmi2GetFMUstate",
            Func::SetFMUstate => "fmi2SetFMUstate",
            Func::FreeFMUstate => "fmi2FreeFMUstate",
            Func::SerializedFMUstateSize => "fmi2SerializedFMUstateSize",
            Func::SerializeFMUstate => "fmi2SerializeFMUstate",
            Func::DeSerializeFMUstate => "fmi2DeSerializeFMUstate",
            Func::GetDirectionalDerivative => "fmi2GetDirectionalDerivative",
            Func::SetRealInputDerivatives => "fmi2SetRealInputDerivatives",
            Func::GetRealOutputDerivatives => "fmi2GetRealOutputDerivatives",
            Func::DoStep => "fmi2DoStep",
            Func::CancelStep => "fmi2CancelStep",
            Func::GetStatus => "fmi2GetStatus",
            Func::GetRealStatus => "fmi2GetRealStatus",
            Func::GetIntegerStatus => "fmi2GetIntegerStatus",
            Func::GetBooleanStatus => "fmi2GetBooleanStatus",
            Func::GetStringStatus => "fmi2GetStringStatus",
        }
    }

    /// Modes in which the function may be called (FMI 2.0 CS state machine, §4.2.4).
    pub fn allowed(self) -> u16 {
        let any = I | IM | SC | SP | SF | SX | T | E;
        let live = I | IM | SC | SF | SX | T | E;
        let get = IM | SC | SF | SX | T | E;
        match self {
            Func::SetDebugLogging => any,
            Func::SetupExperiment | Func::EnterInitializationMode => I,
            Func::ExitInitializationMode => IM,
            Func::Terminate => SC | SF,
            Func::Reset
            | Func::FreeInstance
            | Func::GetFMUstate
            | Func::SetFMUstate
            | Func::FreeFMUstate
            | Func::SerializedFMUstateSize
            | Func::SerializeFMUstate
            | Func::DeSerializeFMUstate => live,
            Func::GetReal
            | Func::GetInteger
            | Func::GetBoolean
            | Func::GetString
            | Func::GetDirectionalDerivative => get,
            Func::SetReal
            | Func::SetInteger
            | Func::SetBoolean
            | Func::SetString
            | Func::SetRealInputDerivatives => I | IM | SC,
            Func::GetRealOutputDerivatives => SC | SF | SX | T | E,
            Func::DoStep => SC,
            Func::CancelStep => SP,
            Func::GetStatus
            | Func::GetRealStatus
            | Func::GetIntegerStatus
            | Func::GetBooleanStatus
            | Func::GetStringStatus => SC | SP | SF | T,
        }
    }
}

/// A failure inside an FMI function: its status and the message to log.
#[derive(Debug, Clone, PartialEq)]
pub struct Fail {
    /// Status returned (and applied to the mode).
    pub status: Status,
    /// Message (the function name is prefixed when logged).
    pub msg: String,
}

impl Fail {
    /// An fmi2Error.
    pub fn error(msg: impl Into<String>) -> Self {
        Fail {
            status: Status::Error,
            msg: msg.into(),
        }
    }
    /// An fmi2Discard.
    pub fn discard(msg: impl Into<String>) -> Self {
        Fail {
            status: Status::Discard,
            msg: msg.into(),
        }
    }
    /// An fmi2Fatal.
    pub fn fatal(msg: impl Into<String>) -> Self {
        Fail {
            status: Status::Fatal,
            msg: msg.into(),
        }
    }
}

/// Result of an FMI function body.
pub type FmiResult = Result<Status, Fail>;

fn category_index(name: &str) -> Option<usize> {
    LOG_CATEGORIES.iter().position(|c| *c == name)
}

const CAT_EVENTS: &str = "logEvents";
const CAT_WARNING: &str = "logStatusWarning";
const CAT_DISCARD: &str = "logStatusDiscard";
const CAT_ERROR: &str = "logStatusError";
const CAT_FATAL: &str = "logStatusFatal";
const CAT_BACKLASH: &str = "logBacklash";
const CAT_SOLVER: &str = "logSolver";

/// Parses an fmuResourceLocation URI (`file:///abs/path`, `file://localhost/abs/path`,
/// `file:/abs/path`, percent-encoded) into a path.
pub fn resource_path(uri: &str) -> Result<PathBuf, String> {
    let lower = uri.get(..5).map(|s| s.to_ascii_lowercase());
    if lower.as_deref() != Some("file:") {
        return Err(format!("{uri:?} is not a file: URI"));
    }
    let rest = &uri[5..];
    let path = if let Some(r) = rest.strip_prefix("//") {
        if r.starts_with('/') {
            r
        } else if r.len() >= 10 && r[..10].eq_ignore_ascii_case("localhost/") {
            &r[9..]
        } else {
            return Err(format!("{uri:?} names a remote host"));
        }
    } else {
        rest
    };
    if !path.starts_with('/') {
        return Err(format!("{uri:?} is not an absolute file URI"));
    }
    let b = path.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = b
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok());
            match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                Some(v) => {
                    out.push(v);
                    i += 3;
                }
                None => return Err(format!("{uri:?} has an invalid percent escape")),
            }
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStringExt;
        Ok(PathBuf::from(std::ffi::OsString::from_vec(out)))
    }
    #[cfg(not(unix))]
    {
        String::from_utf8(out)
            .map(PathBuf::from)
            .map_err(|_| format!("{uri:?} is not UTF-8"))
    }
}

/// One FMU instance.
pub struct Instance {
    name: String,
    sink: Box<dyn LogSink>,
    log_cats: u32,
    logging_on_at_instantiate: bool,
    visible: bool,
    resource_dir: Option<PathBuf>,
    mode: Mode,
    params: Params,
    tolerance: Option<f64>,
    start_time: f64,
    stop_time: Option<f64>,
    last_successful_time: f64,
    sim: Option<Simulation>,
    outputs: Option<Outputs>,
    /// Input values u (index [`InputSlot::index`]), as last set.
    inputs: [f64; N_INPUTS],
    /// Input rates u̇ [unit/s] (fmi2SetRealInputDerivatives, order 1); reset to 0 by fmi2SetReal
    /// of the input.
    input_rates: [f64; N_INPUTS],
}

/// Number of FMU inputs.
pub const N_INPUTS: usize = 3;

/// Start values of the inputs (from the variable table).
/// The FMU's time horizon [s]: startTime, stopTime and the end of every communication step
/// must lie in 0..=this (about 11.6 days; f64 time then resolves 1e-10 s, far below the
/// integrator's steps). Larger times are refused with fmi2Error instead of an unbounded
/// integration.
pub const TIME_HORIZON_S: f64 = 1e6;

/// Default work budget of one FMI call that integrates (fmi2DoStep, fmi2ExitInitializationMode
/// with startTime > 0, a getter that builds the simulation): the parameter
/// `max_solver_steps_per_call` (Params::solver_max_steps_per_call), at most this many
/// integrator steps (accepted + rejected), about 0.3–0.6 s of CPU and, at the default tolerance,
/// about 2.5 s of the standard scenario. A step that needs more returns fmi2Discard at the
/// reached time.
pub const STEP_BUDGET: u64 = 200_000;

fn input_starts() -> [f64; N_INPUTS] {
    let mut u = [0.0; N_INPUTS];
    for v in vars::VARIABLES.iter() {
        if let (Access::Input { slot }, Some(Value::Real(x))) = (v.access, v.start) {
            u[slot.index()] = x;
        }
    }
    u
}

fn all_cats() -> u32 {
    (1u32 << LOG_CATEGORIES.len()) - 1
}

impl Instance {
    /// fmi2Instantiate: checks the type and GUID, parses the resource location; logs the reason
    /// and returns None on failure.
    pub fn instantiate(
        name: &str,
        fmu_type: i32,
        guid: &str,
        resource_location: Option<&str>,
        visible: bool,
        logging_on: bool,
        sink: Box<dyn LogSink>,
    ) -> Option<Instance> {
        let err = |sink: &dyn LogSink, msg: String| {
            sink.log(Status::Error, CAT_ERROR, &format!("fmi2Instantiate: {msg}"));
            None
        };
        if name.is_empty() {
            return err(&*sink, "instanceName is empty".into());
        }
        if fmu_type != FMI2_CO_SIMULATION {
            let what = if fmu_type == FMI2_MODEL_EXCHANGE {
                "fmi2ModelExchange"
            } else {
                "not an fmi2Type"
            };
            return err(
                &*sink,
                format!("fmuType = {fmu_type} ({what}) is not supported: this FMU is fmi2CoSimulation (1) only"),
            );
        }
        if guid != GUID {
            return err(
                &*sink,
                format!("GUID {guid:?} does not match this binary's {GUID:?} (modelDescription.xml of another build?)"),
            );
        }
        let mut inst = Instance {
            name: name.to_string(),
            sink,
            log_cats: if logging_on { all_cats() } else { 0 },
            logging_on_at_instantiate: logging_on,
            visible,
            resource_dir: None,
            mode: Mode::Instantiated,
            params: Params::default(),
            tolerance: None,
            start_time: 0.0,
            stop_time: None,
            last_successful_time: 0.0,
            sim: None,
            outputs: None,
            inputs: input_starts(),
            input_rates: [0.0; N_INPUTS],
        };
        match resource_location {
            None => inst.log(
                Status::Warning,
                CAT_WARNING,
                "fmi2Instantiate: fmuResourceLocation is NULL (the FMU needs no resources: continuing)",
            ),
            Some(uri) => match resource_path(uri) {
                Ok(p) => inst.resource_dir = Some(p),
                Err(e) => inst.log(
                    Status::Warning,
                    CAT_WARNING,
                    &format!("fmi2Instantiate: fmuResourceLocation {e} (the FMU needs no resources: continuing)"),
                ),
            },
        }
        inst.log_event(|| format!("fmi2Instantiate: instance {name:?} of PGEP, GUID {GUID}"));
        Some(inst)
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// The `visible` flag of fmi2Instantiate.
    pub fn visible(&self) -> bool {
        self.visible
    }
    /// The `loggingOn` flag of fmi2Instantiate.
    pub fn logging_on_at_instantiate(&self) -> bool {
        self.logging_on_at_instantiate
    }
    /// The resource directory parsed from fmuResourceLocation.
    pub fn resource_dir(&self) -> Option<&std::path::Path> {
        self.resource_dir.as_deref()
    }
    /// The parameters (as set so far).
    pub fn params(&self) -> &Params {
        &self.params
    }
    /// The simulation, once built (from initialization on).
    pub fn simulation(&self) -> Option<&Simulation> {
        self.sim.as_ref()
    }
    /// Current model time (the start time before the simulation exists).
    pub fn time(&self) -> f64 {
        self.sim.as_ref().map_or(self.start_time, |s| s.time())
    }

    fn cat_enabled(&self, cat: &str) -> bool {
        if self.log_cats == 0 {
            return false;
        }
        let all = category_index("logAll").map_or(0, |i| 1u32 << i);
        category_index(cat).is_some_and(|i| self.log_cats & ((1u32 << i) | all) != 0)
    }

    /// Sends one message: errors and fatal errors always, others when their category is on.
    pub fn log(&self, status: Status, category: &str, message: &str) {
        if matches!(status, Status::Error | Status::Fatal) || self.cat_enabled(category) {
            self.sink.log(status, category, message);
        }
    }

    fn log_event(&self, msg: impl FnOnce() -> String) {
        if self.cat_enabled(CAT_EVENTS) {
            self.sink.log(Status::Ok, CAT_EVENTS, &msg());
        }
    }

    /// Runs the body of FMI function `f`: checks the mode against the function's allowed
    /// modes, logs a failure once ("fmi2Xxx: message") and applies its status to the mode.
    pub fn run(&mut self, f: Func, body: impl FnOnce(&mut Self) -> FmiResult) -> Status {
        if self.mode.bit() & f.allowed() == 0 {
            let msg = format!(
                "illegal call sequence: not allowed in state {}",
                self.mode.name()
            );
            return self.fail(f, Fail::error(msg));
        }
        match body(self) {
            Ok(s) => s,
            Err(e) => self.fail(f, e),
        }
    }

    /// Logs a failure of `f` and applies its status to the mode.
    pub fn fail(&mut self, f: Func, e: Fail) -> Status {
        let cat = match e.status {
            Status::Warning => CAT_WARNING,
            Status::Discard => CAT_DISCARD,
            Status::Fatal => CAT_FATAL,
            _ => CAT_ERROR,
        };
        self.log(e.status, cat, &format!("{}: {}", f.name(), e.msg));
        match e.status {
            Status::Error if self.mode != Mode::Fatal => self.mode = Mode::Error,
            Status::Fatal => self.mode = Mode::Fatal,
            Status::Discard if f == Func::DoStep => self.mode = Mode::StepFailed,
            _ => {}
        }
        e.status
    }

    // ------------------------------------------------------------------ logging, experiment

    /// fmi2SetDebugLogging: `categories` empty = all categories.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        self.run(Func::SetDebugLogging, |s| {
            s.set_debug_logging_inner(on, categories)
        })
    }

    /// Body of [`Instance::set_debug_logging`].
    pub fn set_debug_logging_inner(&mut self, on: bool, categories: &[&str]) -> FmiResult {
        if categories.is_empty() {
            self.log_cats = if on { all_cats() } else { 0 };
            return Ok(Status::Ok);
        }
        let mut cats = self.log_cats;
        for c in categories {
            let i = category_index(c).ok_or_else(|| {
                Fail::error(format!(
                    "unknown log category {c:?}; the categories are {}",
                    LOG_CATEGORIES.join(", ")
                ))
            })?;
            if on {
                cats |= 1 << i;
            } else {
                cats &= !(1 << i);
            }
        }
        self.log_cats = cats;
        Ok(Status::Ok)
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Status {
        self.run(Func::SetupExperiment, |s| {
            s.setup_experiment_inner(tolerance, start, stop)
        })
    }

    /// Body of [`Instance::setup_experiment`].
    pub fn setup_experiment_inner(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> FmiResult {
        if let Some(t) = tolerance {
            if !(t.is_finite() && (1e-14..=1e-2).contains(&t)) {
                return Err(Fail::error(format!(
                    "tolerance = {t} is out of range: allowed 1e-14..1e-2 (relative tolerance of the integrator)"
                )));
            }
        }
        if !(start.is_finite() && (0.0..=TIME_HORIZON_S).contains(&start)) {
            return Err(Fail::error(format!(
                "startTime = {start} s is outside 0..{TIME_HORIZON_S:e} s (the scenario's times are absolute and start at t = 0; {TIME_HORIZON_S:e} s is the FMU's time horizon)"
            )));
        }
        if let Some(t) = stop {
            if !(t.is_finite() && t >= start && t <= TIME_HORIZON_S) {
                return Err(Fail::error(format!(
                    "stopTime = {t} s is outside startTime = {start} s ..{TIME_HORIZON_S:e} s (the FMU's time horizon)"
                )));
            }
        }
        self.tolerance = tolerance;
        self.start_time = start;
        self.stop_time = stop;
        self.sim = None;
        self.outputs = None;
        self.log_event(|| format!("fmi2SetupExperiment: tolerance {tolerance:?}, startTime {start}, stopTime {stop:?}"));
        Ok(Status::Ok)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Status {
        self.run(Func::EnterInitializationMode, |s| {
            s.simple_inner(Func::EnterInitializationMode)
        })
    }

    /// fmi2ExitInitializationMode: builds the simulation from the parameters (and integrates
    /// from t = 0 to a start time > 0).
    pub fn exit_initialization_mode(&mut self) -> Status {
        self.run(Func::ExitInitializationMode, |s| {
            s.simple_inner(Func::ExitInitializationMode)
        })
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Status {
        self.run(Func::Terminate, |s| s.simple_inner(Func::Terminate))
    }

    /// fmi2Reset: back to the freshly instantiated state (default parameters, no experiment).
    /// The debug-logging settings are the environment's and stay as they are.
    pub fn reset(&mut self) -> Status {
        self.run(Func::Reset, |s| s.simple_inner(Func::Reset))
    }

    /// Body of the calls without arguments: enter/exit initialization mode, terminate, reset.
    pub fn simple_inner(&mut self, f: Func) -> FmiResult {
        match f {
            Func::EnterInitializationMode => {
                self.mode = Mode::InitializationMode;
                self.log_event(|| "fmi2EnterInitializationMode".into());
            }
            Func::ExitInitializationMode => {
                self.ensure_sim()?;
                self.mode = Mode::StepComplete;
                self.last_successful_time = self.time();
                self.log_event(|| {
                    format!(
                        "fmi2ExitInitializationMode: simulation ready at t = {}",
                        self.time()
                    )
                });
            }
            Func::Terminate => {
                self.mode = Mode::Terminated;
                self.log_event(|| format!("fmi2Terminate at t = {}", self.time()));
            }
            Func::Reset => {
                self.mode = Mode::Instantiated;
                self.params = Params::default();
                self.tolerance = None;
                self.start_time = 0.0;
                self.stop_time = None;
                self.last_successful_time = 0.0;
                self.sim = None;
                self.outputs = None;
                self.inputs = input_starts();
                self.input_rates = [0.0; N_INPUTS];
                self.log_event(|| "fmi2Reset: instance as freshly instantiated".into());
            }
            other => {
                return Err(Fail::fatal(format!(
                    "internal: {} is not a simple call",
                    other.name()
                )))
            }
        }
        Ok(Status::Ok)
    }

    fn settings(&self) -> SolverSettings {
        match self.tolerance {
            Some(t) => SolverSettings::with_rtol(&self.params, t),
            None => SolverSettings::from_params(&self.params),
        }
    }

    /// With `vehicle_coupling`, before fmi2ExitInitializationMode: the input v_body is the
    /// initial speed (the quasi-static initial state is built at it).
    fn initial_speed_from_input(&self) -> bool {
        self.params.vehicle_coupling
            && matches!(self.mode, Mode::Instantiated | Mode::InitializationMode)
    }

    fn ensure_sim(&mut self) -> Result<&mut Simulation, Fail> {
        if self.sim.is_none() {
            let mut params = self.params.clone();
            if params.vehicle_coupling {
                // the outside body's speed is the initial speed
                params.initial_speed_kmh = 3.6 * self.inputs[InputSlot::VBody.index()];
            }
            let mut sim = Simulation::with_settings(&params, self.settings()).map_err(|e| {
                Fail::error(format!("cannot build the model from the parameters: {e}"))
            })?;
            let budget = u64::from(self.params.solver_max_steps_per_call);
            sim.set_step_budget(Some(budget))
                .map_err(|e| Fail::error(format!("work budget: {e}")))?;
            if self.start_time > 0.0 {
                // the scenario's times are absolute: the state at startTime is the scenario's,
                // integrated from t = 0 within one call's work budget
                sim.advance_to(self.start_time).map_err(|e| {
                    Fail::error(format!(
                        "integrating the scenario from t = 0 to startTime = {} s failed: {e} (one FMI call may take at most {budget} integrator steps)",
                        self.start_time
                    ))
                })?;
            }
            for w in &sim.model().gear.warnings {
                self.log(Status::Warning, CAT_WARNING, w);
            }
            let t = sim.time();
            sim.set_inputs(self.model_inputs(t))
                .map_err(|e| Fail::error(format!("inputs: {e}")))?;
            self.outputs = None;
            self.sim = Some(sim);
        }
        match self.sim.as_mut() {
            Some(s) => Ok(s),
            None => Err(Fail::fatal("internal: simulation missing")),
        }
    }

    /// The inputs in force for the model from time `t` on: each switched on by its parameter
    /// (`use_brake_pedal_input`, `shaper` = 5 external, `vehicle_coupling`), linear in time
    /// from `t`.
    fn model_inputs(&self, t: f64) -> Inputs {
        let ramp = |slot: InputSlot| Ramp {
            t_ref: t,
            value: self.inputs[slot.index()],
            rate: self.input_rates[slot.index()],
        };
        Inputs {
            brake_pedal: self
                .params
                .brake_pedal_input
                .then(|| ramp(InputSlot::BrakePedal)),
            t_m_cmd: (self.params.shaper == ShaperKind::External).then(|| ramp(InputSlot::TmCmd)),
            v_body: self.params.vehicle_coupling.then(|| ramp(InputSlot::VBody)),
        }
    }

    /// Hands the inputs to the simulation (anchored at its current time), if it exists.
    fn push_inputs(&mut self) -> Result<(), Fail> {
        if let Some(t) = self.sim.as_ref().map(|s| s.time()) {
            let u = self.model_inputs(t);
            if let Some(sim) = self.sim.as_mut() {
                sim.set_inputs(u)
                    .map_err(|e| Fail::error(format!("inputs: {e}")))?;
            }
            self.outputs = None;
        }
        Ok(())
    }

    /// Checks an input value against its variable's range: an error naming the input and its range.
    fn check_input(v: &Variable, x: f64, what: &str) -> Result<(), Fail> {
        let range = match (v.min, v.max) {
            (Some(a), Some(b)) => format!("[{a}, {b}]"),
            (Some(a), None) => format!("[{a}, inf)"),
            (None, Some(b)) => format!("(-inf, {b}]"),
            (None, None) => "any finite value".into(),
        };
        if !x.is_finite() {
            return Err(Fail::error(format!(
                "input {} {what} = {x} is not finite: allowed {range}; the value is refused and the FMU keeps its state",
                v.name
            )));
        }
        if what == "value" && (v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m)) {
            return Err(Fail::error(format!(
                "input {} = {x} is out of range: allowed {range}; the value is refused and the FMU keeps its state",
                v.name
            )));
        }
        Ok(())
    }

    /// Body of fmi2SetRealInputDerivatives: first-order derivatives (the input is linear in time
    /// over the next step); order 0 or > 1 and non-inputs are errors.
    pub fn set_real_input_derivatives_inner(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        Self::check_lengths(vrs.len(), orders.len())?;
        let mut rates = self.input_rates;
        for ((&vr, &order), &x) in vrs.iter().zip(orders).zip(values) {
            let v = Self::var_of(vr, VarType::Real)?;
            let Access::Input { slot } = v.access else {
                return Err(Fail::error(format!(
                    "{} (vr {vr}) is not an input: no input derivatives",
                    v.name
                )));
            };
            if order != 1 {
                return Err(Fail::error(format!(
                    "input {}: derivative order {order} is not supported (only 1: canInterpolateInputs, linear over the step)",
                    v.name
                )));
            }
            Self::check_input(v, x, "derivative")?;
            rates[slot.index()] = x;
        }
        self.input_rates = rates;
        self.push_inputs()?;
        Ok(Status::Ok)
    }

    /// fmi2SetRealInputDerivatives.
    pub fn set_real_input_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &[f64],
    ) -> Status {
        self.run(Func::SetRealInputDerivatives, |s| {
            s.set_real_input_derivatives_inner(vrs, orders, values)
        })
    }

    fn refresh_outputs(&mut self) -> Result<(), Fail> {
        self.ensure_sim()?;
        if self.outputs.is_none() {
            self.outputs = self.sim.as_ref().map(|s| s.outputs());
        }
        Ok(())
    }

    // ------------------------------------------------------------------ get / set

    fn var_of(vr: u32, ty: VarType) -> Result<&'static Variable, Fail> {
        let v =
            vars::lookup(vr).ok_or_else(|| Fail::error(format!("unknown value reference {vr}")))?;
        if v.ty != ty {
            return Err(Fail::error(format!(
                "value reference {vr} is the {} variable {}, not a {}",
                v.ty.name(),
                v.name,
                ty.name()
            )));
        }
        Ok(v)
    }

    fn get_value(&mut self, vr: u32, ty: VarType) -> Result<Value, Fail> {
        let v = Self::var_of(vr, ty)?;
        match v.access {
            Access::Param { get, .. } => Ok(get(&self.params)),
            Access::Input { slot } => Ok(Value::Real(self.inputs[slot.index()])),
            Access::Output { get } => {
                self.refresh_outputs()?;
                match (&self.outputs, &self.sim) {
                    (Some(o), Some(s)) => Ok(get(o, s.model())),
                    _ => Err(Fail::fatal("internal: outputs missing")),
                }
            }
        }
    }

    fn check_lengths(n_vr: usize, n_val: usize) -> Result<(), Fail> {
        if n_vr != n_val {
            return Err(Fail::error(format!(
                "{n_vr} value references but {n_val} values"
            )));
        }
        Ok(())
    }

    /// Body of fmi2GetReal.
    pub fn get_real_inner(&mut self, vrs: &[u32], values: &mut [f64]) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
            if let Value::Real(x) = self.get_value(vr, VarType::Real)? {
                *out = x;
            }
        }
        Ok(Status::Ok)
    }

    /// Body of fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder = 1): the first time
    /// derivative of Real outputs at the current communication point, right-sided. Analytic for
    /// v (= a, without vehicle_coupling), a (= jerk) and T_wheel_coupling; for the other outputs
    /// a second-order one-sided difference along the trajectory's tangent
    /// (Simulation::output_rate_samples).
    pub fn get_real_output_derivatives_inner(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        values: &mut [f64],
    ) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        Self::check_lengths(vrs.len(), orders.len())?;
        let mut targets = Vec::with_capacity(vrs.len());
        for (&vr, &order) in vrs.iter().zip(orders) {
            let v = Self::var_of(vr, VarType::Real)?;
            let Access::Output { get } = v.access else {
                return Err(Fail::error(format!(
                    "{} (vr {vr}) is not an output: no output derivative",
                    v.name
                )));
            };
            if order != 1 {
                return Err(Fail::error(format!(
                    "output {}: derivative order {order} is not supported (maxOutputDerivativeOrder = 1)",
                    v.name
                )));
            }
            targets.push((vr, get));
        }
        self.refresh_outputs()?;
        let (Some(sim), Some(o)) = (self.sim.as_ref(), self.outputs.as_ref()) else {
            return Err(Fail::fatal("internal: simulation missing"));
        };
        let m = sim.model();
        let coupled = m.coupling;
        let mut samples: Option<[Outputs; 3]> = None;
        let real = |x: Value| if let Value::Real(x) = x { x } else { f64::NAN };
        for ((vr, get), out) in targets.into_iter().zip(values.iter_mut()) {
            *out = match vr {
                // with vehicle_coupling v is the input and a the implied body's: difference v
                vars::vr::V if !coupled => o.a,
                vars::vr::A => o.jerk,
                vars::vr::T_WHEEL_COUPLING => o.dt_coupling,
                _ => {
                    let s = samples.get_or_insert_with(|| sim.output_rate_samples());
                    let x: [f64; 3] = [
                        real(get(&s[0], m)),
                        real(get(&s[1], m)),
                        real(get(&s[2], m)),
                    ];
                    (-3.0 * x[0] + 4.0 * x[1] - x[2]) / (2.0 * Simulation::OUTPUT_RATE_STEP)
                }
            };
        }
        Ok(Status::Ok)
    }

    /// Body of fmi2GetInteger.
    pub fn get_integer_inner(&mut self, vrs: &[u32], values: &mut [i32]) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
            if let Value::Integer(x) = self.get_value(vr, VarType::Integer)? {
                *out = x;
            }
        }
        Ok(Status::Ok)
    }

    /// Body of fmi2GetBoolean (fmi2Boolean values: 0 = false, 1 = true).
    pub fn get_boolean_inner(&mut self, vrs: &[u32], values: &mut [i32]) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        for (&vr, out) in vrs.iter().zip(values.iter_mut()) {
            if let Value::Boolean(x) = self.get_value(vr, VarType::Boolean)? {
                *out = i32::from(x);
            }
        }
        Ok(Status::Ok)
    }

    /// Body of fmi2GetString / fmi2SetString: the model has no String variables.
    pub fn string_inner(&mut self, vrs: &[u32]) -> FmiResult {
        match vrs.first() {
            None => Ok(Status::Ok),
            Some(&vr) => match vars::lookup(vr) {
                Some(v) => Err(Fail::error(format!(
                    "value reference {vr} is the {} variable {}, not a String (the model has no String variables)",
                    v.ty.name(),
                    v.name
                ))),
                None => Err(Fail::error(format!(
                    "unknown value reference {vr} (the model has no String variables)"
                ))),
            },
        }
    }

    fn set_value(&mut self, vr: u32, value: Value, ty: VarType) -> Result<(), Fail> {
        let v = Self::var_of(vr, ty)?;
        let shown = match value {
            Value::Real(x) => format!("{x}"),
            Value::Integer(i) => i.to_string(),
            Value::Boolean(b) => b.to_string(),
        };
        if let (Access::Input { slot }, Value::Real(x)) = (v.access, value) {
            Self::check_input(v, x, "value")?;
            let i = slot.index();
            if self.inputs[i] != x || self.input_rates[i] != 0.0 {
                self.inputs[i] = x;
                self.input_rates[i] = 0.0;
                if slot == InputSlot::VBody && self.initial_speed_from_input() {
                    // before the run starts the body speed is the initial speed: rebuild
                    self.sim = None;
                    self.outputs = None;
                } else {
                    self.push_inputs()?;
                }
            }
            return Ok(());
        }
        let Access::Param { set, .. } = v.access else {
            return Err(Fail::error(format!(
                "{} (vr {vr}) is an output: it cannot be set",
                v.name
            )));
        };
        debug_assert_eq!(v.causality, Causality::Parameter);
        if !matches!(self.mode, Mode::Instantiated | Mode::InitializationMode) {
            return Err(Fail::error(format!(
                "{} (vr {vr}) is a fixed parameter: it can only be set before fmi2ExitInitializationMode (state {})",
                v.name,
                self.mode.name()
            )));
        }
        // the declared range (modelDescription min/max, the same numbers Params::validate uses)
        v.check_declared(value)
            .map_err(|e| Fail::error(format!("{e}; the value is refused")))?;
        // the typed field write, then the whole set validated (cross-field rules)
        let mut p = self.params.clone();
        set(&mut p, value)
            .map_err(|e| Fail::error(format!("{} = {shown} is invalid: {e}", v.name)))?;
        p.validate()
            .map_err(|e| Fail::error(format!("{} = {shown} is rejected ({e})", v.name)))?;
        self.params = p;
        self.sim = None;
        self.outputs = None;
        self.log_event(|| format!("set {} = {shown}", v.name));
        Ok(())
    }

    /// Body of fmi2SetReal.
    pub fn set_real_inner(&mut self, vrs: &[u32], values: &[f64]) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        for (&vr, &x) in vrs.iter().zip(values) {
            self.set_value(vr, Value::Real(x), VarType::Real)?;
        }
        Ok(Status::Ok)
    }

    /// Body of fmi2SetInteger.
    pub fn set_integer_inner(&mut self, vrs: &[u32], values: &[i32]) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        for (&vr, &x) in vrs.iter().zip(values) {
            self.set_value(vr, Value::Integer(x), VarType::Integer)?;
        }
        Ok(Status::Ok)
    }

    /// Body of fmi2SetBoolean (any non-zero fmi2Boolean is true).
    pub fn set_boolean_inner(&mut self, vrs: &[u32], values: &[i32]) -> FmiResult {
        Self::check_lengths(vrs.len(), values.len())?;
        for (&vr, &x) in vrs.iter().zip(values) {
            self.set_value(vr, Value::Boolean(x != 0), VarType::Boolean)?;
        }
        Ok(Status::Ok)
    }

    /// fmi2GetReal.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> Status {
        self.run(Func::GetReal, |s| s.get_real_inner(vrs, values))
    }
    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> Status {
        self.run(Func::GetInteger, |s| s.get_integer_inner(vrs, values))
    }
    /// fmi2GetBoolean.
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [i32]) -> Status {
        self.run(Func::GetBoolean, |s| s.get_boolean_inner(vrs, values))
    }
    /// fmi2SetReal.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        self.run(Func::SetReal, |s| s.set_real_inner(vrs, values))
    }
    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        self.run(Func::SetInteger, |s| s.set_integer_inner(vrs, values))
    }
    /// fmi2SetBoolean.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> Status {
        self.run(Func::SetBoolean, |s| s.set_boolean_inner(vrs, values))
    }

    // ------------------------------------------------------------------ stepping

    /// fmi2DoStep.
    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        self.run(Func::DoStep, |s| s.do_step_inner(t, h))
    }

    /// Body of fmi2DoStep: integrates with the error-controlled integrator from the current
    /// communication point to `t + h`, stopping exactly there.
    pub fn do_step_inner(&mut self, t: f64, h: f64) -> FmiResult {
        if !t.is_finite() {
            return Err(Fail::error(format!(
                "currentCommunicationPoint = {t} is not finite"
            )));
        }
        if !(h.is_finite() && h > 0.0) {
            return Err(Fail::error(format!(
                "communicationStepSize = {h} must be finite and > 0"
            )));
        }
        if !(t + h <= TIME_HORIZON_S) {
            return Err(Fail::error(format!(
                "the step from {t} s by {h} s ends at {} s, beyond the FMU's time horizon of {TIME_HORIZON_S:e} s",
                t + h
            )));
        }
        let stop = self.stop_time;
        let log_solver = self.cat_enabled(CAT_SOLVER);
        let log_backlash = self.cat_enabled(CAT_BACKLASH);
        let before_contacts = if log_backlash {
            Some(self.contacts()?)
        } else {
            None
        };
        let sim = self.ensure_sim()?;
        let now = sim.time();
        let tol = 1e-9 * t.abs().max(1.0);
        if (t - now).abs() > tol {
            return Err(Fail::error(format!(
                "currentCommunicationPoint = {t} differs from the FMU's time {now} (the step must start where the last one ended)"
            )));
        }
        let mut target = t + h;
        if let Some(stop) = stop {
            let stol = 1e-9 * stop.abs().max(1.0);
            if target > stop + stol {
                return Err(Fail::error(format!(
                    "the step from {t} by {h} to {target} goes past the stop time {stop} of fmi2SetupExperiment"
                )));
            }
            target = target.min(stop);
        }
        if target <= now {
            return Ok(Status::Ok);
        }
        let u = self.model_inputs(now);
        let sim = self.ensure_sim()?;
        sim.set_inputs(u)
            .map_err(|e| Fail::error(format!("inputs: {e}")))?;
        let stats0: Option<SolverStats> = log_solver.then(|| sim.stats());
        let res = sim.advance_to(target);
        let reached = sim.time();
        let stats1: Option<SolverStats> = log_solver.then(|| sim.stats());
        self.outputs = None;
        self.last_successful_time = reached;
        if let (Some(a), Some(b)) = (stats0, stats1) {
            self.sink.log(
                Status::Ok,
                CAT_SOLVER,
                &format!(
                    "fmi2DoStep {now} -> {reached}: {} accepted, {} rejected steps, {} rhs evaluations, {} contact events",
                    b.accepted - a.accepted,
                    b.rejected - a.rejected,
                    b.rhs_evals - a.rhs_evals,
                    b.events - a.events
                ),
            );
        }
        if let Some(before) = before_contacts {
            let after = self.contacts()?;
            self.log_contact_changes(&before, &after, reached);
        }
        match res {
            Ok(()) => Ok(Status::Ok),
            Err(SimError::WorkBudget { steps, .. }) => Err(Fail::discard(format!(
                "the step to {target} s needs more than the work budget of {steps} integrator steps per fmi2DoStep; \
                 the FMU stopped at t = {reached} s (fmi2GetRealStatus(fmi2LastSuccessfulTime)): take shorter communication steps"
            ))),
            Err(SimError::Solver(e)) => Err(Fail::discard(format!(
                "the integrator could not complete the step to {target}: {e}; the FMU stopped at t = {reached} \
                 (fmi2GetRealStatus(fmi2LastSuccessfulTime))"
            ))),
            Err(e) => Err(Fail::error(format!("step to {target} failed: {e}"))),
        }
    }

    fn contacts(&mut self) -> Result<Vec<(i32, i32)>, Fail> {
        self.refresh_outputs()?;
        match (&self.outputs, &self.sim) {
            (Some(o), Some(s)) => {
                let m = s.model();
                Ok((0..o.n)
                    .map(|i| {
                        (
                            vars::contact_state(o.delta_s[i], m.db_s),
                            vars::contact_state(o.delta_r[i], m.db_r),
                        )
                    })
                    .collect())
            }
            _ => Err(Fail::fatal("internal: outputs missing")),
        }
    }

    fn log_contact_changes(&self, before: &[(i32, i32)], after: &[(i32, i32)], t: f64) {
        let name = |c: i32| match c {
            1 => "drive flank",
            -1 => "coast flank",
            _ => "gap",
        };
        for (i, (b, a)) in before.iter().zip(after).enumerate() {
            if b.0 != a.0 {
                self.sink.log(
                    Status::Ok,
                    CAT_BACKLASH,
                    &format!(
                        "t = {t}: sun mesh {}: {} -> {}",
                        i + 1,
                        name(b.0),
                        name(a.0)
                    ),
                );
            }
            if b.1 != a.1 {
                self.sink.log(
                    Status::Ok,
                    CAT_BACKLASH,
                    &format!(
                        "t = {t}: ring mesh {}: {} -> {}",
                        i + 1,
                        name(b.1),
                        name(a.1)
                    ),
                );
            }
        }
    }

    /// Body of fmi2CancelStep (only reachable in stepInProgress, which never happens).
    pub fn cancel_step_inner(&mut self) -> FmiResult {
        Err(Fail::error(
            "no asynchronous step to cancel (fmi2DoStep is synchronous)",
        ))
    }

    /// Body of the unsupported functions (capabilities declared false in the model description).
    pub fn unsupported_inner(&mut self, f: Func) -> FmiResult {
        let why = match f {
            Func::GetDirectionalDerivative => {
                "directional derivatives are not provided (providesDirectionalDerivative = false)"
            }
            Func::SetRealInputDerivatives => "internal: fmi2SetRealInputDerivatives is supported",
            _ => "not supported",
        };
        Err(Fail::error(why))
    }

    /// Body of fmi2GetStatus.
    pub fn get_status_inner(&mut self, kind: i32) -> Result<Status, Fail> {
        Err(Fail {
            status: Status::Discard,
            msg: match kind {
                status_kind::DO_STEP_STATUS | status_kind::PENDING_STATUS => {
                    "no asynchronous step: fmi2DoStep never returns fmi2Pending".into()
                }
                k => format!("status kind {k} is not available as an fmi2Status"),
            },
        })
    }

    /// Body of fmi2GetRealStatus.
    pub fn get_real_status_inner(&mut self, kind: i32) -> Result<f64, Fail> {
        if kind == status_kind::LAST_SUCCESSFUL_TIME {
            Ok(self.last_successful_time)
        } else {
            Err(Fail::discard(format!(
                "status kind {kind} is not available as a Real"
            )))
        }
    }

    /// Body of fmi2GetIntegerStatus.
    pub fn get_integer_status_inner(&mut self, kind: i32) -> Result<i32, Fail> {
        Err(Fail::discard(format!(
            "status kind {kind} is not available as an Integer"
        )))
    }

    /// Body of fmi2GetBooleanStatus: fmi2Terminated is false (the FMU never asks to stop).
    pub fn get_boolean_status_inner(&mut self, kind: i32) -> Result<bool, Fail> {
        if kind == status_kind::TERMINATED {
            Ok(false)
        } else {
            Err(Fail::discard(format!(
                "status kind {kind} is not available as a Boolean"
            )))
        }
    }

    /// Body of fmi2GetStringStatus.
    pub fn get_string_status_inner(&mut self, kind: i32) -> Result<(), Fail> {
        Err(Fail::discard(format!(
            "status kind {kind} is not available as a String (no asynchronous step)"
        )))
    }

    // ------------------------------------------------------------------ FMU state

    /// Body of fmi2GetFMUstate.
    pub fn get_fmu_state_inner(&mut self) -> Result<Snapshot, Fail> {
        let s = Snapshot {
            mode: self.mode,
            params: self.params.clone(),
            tolerance: self.tolerance,
            start_time: self.start_time,
            stop_time: self.stop_time,
            last_successful_time: self.last_successful_time,
            sim: self.sim.as_ref().map(|s| s.save_state()),
            inputs: self.inputs,
            input_rates: self.input_rates,
        };
        self.log_event(|| format!("fmi2GetFMUstate at t = {}", self.time()));
        Ok(s)
    }

    fn settings_for(s: &Snapshot) -> SolverSettings {
        match s.tolerance {
            Some(t) => SolverSettings::with_rtol(&s.params, t),
            None => SolverSettings::from_params(&s.params),
        }
    }

    /// A new simulation in the state of `s` (None if `s` has none yet).
    fn simulation_for(s: &Snapshot) -> Result<Option<Simulation>, Fail> {
        let Some(st) = &s.sim else {
            return Ok(None);
        };
        let mut sim = Simulation::with_settings(&s.params, Self::settings_for(s)).map_err(|e| {
            Fail::error(format!(
                "the FMU state's parameters do not build a model: {e}"
            ))
        })?;
        sim.restore_state(st)
            .map_err(|e| Fail::error(format!("the FMU state does not fit its model: {e}")))?;
        Ok(Some(sim))
    }

    /// Body of fmi2SetFMUstate. The current simulation is reused when it has the same
    /// parameters and solver settings (restoring its state), otherwise a new one is built.
    pub fn set_fmu_state_inner(&mut self, s: &Snapshot) -> FmiResult {
        let settings = Self::settings_for(s);
        match (&s.sim, self.sim.as_mut()) {
            (Some(st), Some(cur))
                if cur.model().params == s.params && *cur.settings() == settings =>
            {
                cur.restore_state(st).map_err(|e| {
                    Fail::error(format!("the FMU state does not fit its model: {e}"))
                })?;
            }
            _ => self.sim = Self::simulation_for(s)?,
        }
        self.mode = s.mode;
        self.params = s.params.clone();
        self.tolerance = s.tolerance;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.last_successful_time = s.last_successful_time;
        self.inputs = s.inputs;
        self.input_rates = s.input_rates;
        self.outputs = None;
        self.log_event(|| {
            format!(
                "fmi2SetFMUstate: back at t = {} (state {})",
                self.time(),
                self.mode.name()
            )
        });
        Ok(Status::Ok)
    }

    /// Serialized bytes of a snapshot.
    pub fn serialize_inner(&self, s: &Snapshot) -> Result<Vec<u8>, Fail> {
        state::encode(s, GUID).map_err(Fail::error)
    }

    /// Body of fmi2DeSerializeFMUstate: decodes and checks that the state restores.
    pub fn deserialize_inner(&mut self, bytes: &[u8]) -> Result<Snapshot, Fail> {
        let s = state::decode(bytes, GUID).map_err(Fail::error)?;
        Self::simulation_for(&s)?;
        Ok(s)
    }

    /// fmi2GetFMUstate.
    pub fn get_fmu_state(&mut self) -> Result<Snapshot, Status> {
        let mut out = None;
        let st = self.run(Func::GetFMUstate, |s| {
            out = Some(s.get_fmu_state_inner()?);
            Ok(Status::Ok)
        });
        out.ok_or(st)
    }

    /// fmi2SetFMUstate.
    pub fn set_fmu_state(&mut self, s: &Snapshot) -> Status {
        self.run(Func::SetFMUstate, |i| i.set_fmu_state_inner(s))
    }

    /// fmi2SerializeFMUstate.
    pub fn serialize(&mut self, s: &Snapshot) -> Result<Vec<u8>, Status> {
        let mut out = None;
        let st = self.run(Func::SerializeFMUstate, |i| {
            out = Some(i.serialize_inner(s)?);
            Ok(Status::Ok)
        });
        out.ok_or(st)
    }

    /// fmi2DeSerializeFMUstate.
    pub fn deserialize(&mut self, bytes: &[u8]) -> Result<Snapshot, Status> {
        let mut out = None;
        let st = self.run(Func::DeSerializeFMUstate, |i| {
            out = Some(i.deserialize_inner(bytes)?);
            Ok(Status::Ok)
        });
        out.ok_or(st)
    }

    /// Marks the instance unusable after an internal fault (a caught panic).
    pub fn fatal(&mut self, f: Func, msg: &str) {
        self.fail(
            f,
            Fail::fatal(format!("internal error, the instance is unusable: {msg}")),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::rc::Rc;

    type Log = Rc<RefCell<Vec<(Status, String, String)>>>;
    struct Rec(Log);
    impl LogSink for Rec {
        fn log(&self, s: Status, c: &str, m: &str) {
            self.0.borrow_mut().push((s, c.into(), m.into()));
        }
    }

    fn new() -> (Instance, Log) {
        let log = Rc::new(RefCell::new(Vec::new()));
        let i = Instance::instantiate(
            "t",
            1,
            GUID,
            Some("file:///tmp/x%20y"),
            false,
            true,
            Box::new(Rec(log.clone())),
        )
        .unwrap();
        (i, log)
    }

    #[test]
    fn resource_uris() {
        assert_eq!(
            resource_path("file:///a/b%20c").unwrap(),
            PathBuf::from("/a/b c")
        );
        assert_eq!(resource_path("file:/a/b").unwrap(), PathBuf::from("/a/b"));
        assert_eq!(
            resource_path("FILE://localhost/a").unwrap(),
            PathBuf::from("/a")
        );
        assert!(resource_path("http://x/a").is_err());
        assert!(resource_path("file://host/a").is_err());
        assert!(resource_path("file:///a%zz").is_err());
    }

    #[test]
    fn state_machine_and_messages() {
        let (mut i, log) = new();
        assert_eq!(i.resource_dir(), Some(std::path::Path::new("/tmp/x y")));
        assert_eq!(i.do_step(0.0, 1e-3), Status::Error);
        assert_eq!(i.mode(), Mode::Error);
        assert!(log.borrow().iter().any(|(s, _, m)| *s == Status::Error
            && m.contains("fmi2DoStep")
            && m.contains("illegal call sequence")
            && m.contains("instantiated")));
        assert_eq!(i.reset(), Status::Ok);
        assert_eq!(i.mode(), Mode::Instantiated);
        assert_eq!(i.set_integer(&[vars::vr::N], &[9]), Status::Error);
        assert!(log
            .borrow()
            .iter()
            .any(|(_, _, m)| m.contains("N = 9") && m.contains("[1, 8]")));
    }

    #[test]
    fn init_step_and_outputs() {
        let (mut i, _log) = new();
        assert_eq!(i.setup_experiment(None, 0.0, Some(0.01)), Status::Ok);
        assert_eq!(i.set_integer(&[vars::vr::N], &[3]), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        let mut v = [0.0; 2];
        assert_eq!(i.get_real(&[vars::vr::V, vars::vr::V0], &mut v), Status::Ok);
        assert!((v[0] - 80.0 / 3.6).abs() < 1e-9 && v[1] == 80.0 / 3.6);
        assert_eq!(i.do_step(0.0, 0.005), Status::Ok);
        assert_eq!(i.do_step(0.005, 0.005), Status::Ok);
        assert_eq!(i.do_step(0.01, 0.005), Status::Error);
    }
}
