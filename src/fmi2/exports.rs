//! The exported FMI 2.0 Co-Simulation functions, as one table: each row names the C symbol, the
//! snake_case Rust function and its C signature (that of `fmi2FunctionTypes.h`), and forwards to
//! one function of [`super::boundary`], which checks the pointers and the state machine and
//! catches panics. Each group of rows shares one `# Safety` contract: the caller's obligations of
//! the FMI 2.0 standard (§2.1 and §4.2) for those arguments. The Model-Exchange-only
//! functions are not exported (this FMU is co-simulation only).

use super::boundary::{
    self as b, Fmi2Boolean, Fmi2CallbackFunctions, Fmi2Component, Fmi2FmuState, Fmi2String,
    Fmi2ValueReference,
};
use super::machine::{Func, Status};
use std::ffi::{c_char, c_int};

/// One group of exported functions with a common `# Safety` contract: each
/// `"fmi2Name" => fn rust_name(args) -> Ret { body }` row becomes
/// `#[export_name = "fmi2Name"] pub unsafe extern "C" fn rust_name(args) -> Ret`, documented with
/// the row's doc lines and the group's contract, whose body runs in an `unsafe` block.
macro_rules! export {
    (
        safety: $safety:literal;
        $(
            $(#[$doc:meta])*
            $c_name:literal => fn $rust:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?
                { $($body:tt)* }
        )*
    ) => {
        $(
            $(#[$doc])*
            ///
            /// # Safety
            #[doc = $safety]
            #[export_name = $c_name]
            pub unsafe extern "C" fn $rust($($arg: $ty),*) $(-> $ret)? {
                // SAFETY: the group's contract is the one the boundary function requires.
                unsafe { $($body)* }
            }
        )*
    };
}

/// fmi2GetTypesPlatform: "default".
#[export_name = "fmi2GetTypesPlatform"]
pub extern "C" fn fmi2_get_types_platform() -> *const c_char {
    c"default".as_ptr()
}

/// fmi2GetVersion: "2.0".
#[export_name = "fmi2GetVersion"]
pub extern "C" fn fmi2_get_version() -> *const c_char {
    c"2.0".as_ptr()
}

export! {
    safety: "`instanceName`, `fmuGUID` and `fmuResourceLocation` are NULL or NUL-terminated \
        strings, valid during the call (they are copied). `functions` is NULL or points to an \
        `fmi2CallbackFunctions` struct (copied); its `logger`, when not NULL, may be called with \
        its `componentEnvironment` until fmi2FreeInstance returns.";
    /// fmi2Instantiate: a new instance, or NULL (the reason is logged).
    "fmi2Instantiate" => fn fmi2_instantiate(
        instance_name: Fmi2String,
        fmu_type: c_int,
        fmu_guid: Fmi2String,
        fmu_resource_location: Fmi2String,
        functions: *const Fmi2CallbackFunctions,
        visible: Fmi2Boolean,
        logging_on: Fmi2Boolean,
    ) -> Fmi2Component {
        b::instantiate(
            instance_name,
            fmu_type,
            fmu_guid,
            fmu_resource_location,
            functions,
            visible,
            logging_on,
        )
    }
}

export! {
    safety: "`c` is NULL or an instance returned by fmi2Instantiate of this library and not \
        yet freed, used by one thread at a time. After fmi2FreeInstance `c` is invalid (a \
        repeated free of the same pointer is ignored while its memory is not reused).";
    /// fmi2FreeInstance.
    "fmi2FreeInstance" => fn fmi2_free_instance(c: Fmi2Component) { b::free_instance(c) }
    /// fmi2SetupExperiment.
    "fmi2SetupExperiment" => fn fmi2_setup_experiment(
        c: Fmi2Component,
        tolerance_defined: Fmi2Boolean,
        tolerance: f64,
        start_time: f64,
        stop_time_defined: Fmi2Boolean,
        stop_time: f64,
    ) -> Status {
        b::setup_experiment(
            c,
            tolerance_defined,
            tolerance,
            start_time,
            stop_time_defined,
            stop_time,
        )
    }
    /// fmi2EnterInitializationMode.
    "fmi2EnterInitializationMode" => fn fmi2_enter_initialization_mode(c: Fmi2Component) -> Status {
        b::simple(c, Func::EnterInitializationMode)
    }
    /// fmi2ExitInitializationMode.
    "fmi2ExitInitializationMode" => fn fmi2_exit_initialization_mode(c: Fmi2Component) -> Status {
        b::simple(c, Func::ExitInitializationMode)
    }
    /// fmi2Terminate.
    "fmi2Terminate" => fn fmi2_terminate(c: Fmi2Component) -> Status {
        b::simple(c, Func::Terminate)
    }
    /// fmi2Reset.
    "fmi2Reset" => fn fmi2_reset(c: Fmi2Component) -> Status { b::simple(c, Func::Reset) }
    /// fmi2DoStep.
    "fmi2DoStep" => fn fmi2_do_step(
        c: Fmi2Component,
        current_communication_point: f64,
        communication_step_size: f64,
        _no_set_fmu_state_prior_to_current_point: Fmi2Boolean,
    ) -> Status {
        b::do_step(c, current_communication_point, communication_step_size)
    }
    /// fmi2CancelStep (steps are synchronous: never in progress).
    "fmi2CancelStep" => fn fmi2_cancel_step(c: Fmi2Component) -> Status { b::cancel_step(c) }
    /// fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative = false); the
    /// arrays are not touched.
    "fmi2GetDirectionalDerivative" => fn fmi2_get_directional_derivative(
        c: Fmi2Component,
        _v_unknown_ref: *const Fmi2ValueReference,
        _n_unknown: usize,
        _v_known_ref: *const Fmi2ValueReference,
        _n_known: usize,
        _dv_known: *const f64,
        _dv_unknown: *mut f64,
    ) -> Status {
        b::unsupported(c, Func::GetDirectionalDerivative)
    }
}

export! {
    safety: "`c` is as for fmi2DoStep. For `n > 0`, each array argument points to `n` elements \
        (`n` = `nvr`, or `nCategories` for `categories`) that stay valid during the call: the \
        `const` ones readable, the others writable and not overlapping any other argument. \
        With `n = 0` an array may be NULL. The `categories` of fmi2SetDebugLogging are NULL or \
        NUL-terminated strings.";
    /// fmi2SetDebugLogging (`nCategories` = 0: all categories).
    "fmi2SetDebugLogging" => fn fmi2_set_debug_logging(
        c: Fmi2Component,
        logging_on: Fmi2Boolean,
        n_categories: usize,
        categories: *const Fmi2String,
    ) -> Status {
        b::set_debug_logging(c, logging_on, n_categories, categories)
    }
    /// fmi2GetReal.
    "fmi2GetReal" => fn fmi2_get_real(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut f64,
    ) -> Status {
        b::get_real(c, vr, nvr, value)
    }
    /// fmi2GetInteger.
    "fmi2GetInteger" => fn fmi2_get_integer(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut c_int,
    ) -> Status {
        b::get_integer(c, vr, nvr, value)
    }
    /// fmi2GetBoolean.
    "fmi2GetBoolean" => fn fmi2_get_boolean(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut Fmi2Boolean,
    ) -> Status {
        b::get_boolean(c, vr, nvr, value)
    }
    /// fmi2GetString (the model has no String variables; `value` is not written).
    "fmi2GetString" => fn fmi2_get_string(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *mut Fmi2String,
    ) -> Status {
        b::string_access(c, false, vr, nvr, value as *const Fmi2String)
    }
    /// fmi2SetReal.
    "fmi2SetReal" => fn fmi2_set_real(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const f64,
    ) -> Status {
        b::set_real(c, vr, nvr, value)
    }
    /// fmi2SetInteger.
    "fmi2SetInteger" => fn fmi2_set_integer(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const c_int,
    ) -> Status {
        b::set_integer(c, vr, nvr, value)
    }
    /// fmi2SetBoolean.
    "fmi2SetBoolean" => fn fmi2_set_boolean(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const Fmi2Boolean,
    ) -> Status {
        b::set_boolean(c, vr, nvr, value)
    }
    /// fmi2SetString (the model has no String variables; the strings are not read).
    "fmi2SetString" => fn fmi2_set_string(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        value: *const Fmi2String,
    ) -> Status {
        b::string_access(c, true, vr, nvr, value)
    }
    /// fmi2SetRealInputDerivatives: first-order input derivatives (canInterpolateInputs = true).
    "fmi2SetRealInputDerivatives" => fn fmi2_set_real_input_derivatives(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        order: *const c_int,
        value: *const f64,
    ) -> Status {
        b::set_real_input_derivatives(c, vr, nvr, order, value)
    }
    /// fmi2GetRealOutputDerivatives: first-order output derivatives (maxOutputDerivativeOrder = 1).
    "fmi2GetRealOutputDerivatives" => fn fmi2_get_real_output_derivatives(
        c: Fmi2Component,
        vr: *const Fmi2ValueReference,
        nvr: usize,
        order: *const c_int,
        value: *mut f64,
    ) -> Status {
        b::get_real_output_derivatives(c, vr, nvr, order, value)
    }
}

export! {
    safety: "`c` is as for fmi2DoStep. An `FMUstate` argument is NULL or a state of this FMU \
        that fmi2GetFMUstate or fmi2DeSerializeFMUstate handed out and fmi2FreeFMUstate has not \
        freed; a pointer to an `FMUstate` is NULL or valid for reads and writes, and `*FMUstate` \
        is NULL or such a state. `size` of fmi2SerializedFMUstateSize is NULL or writable; \
        `serializedState` points to `size` bytes (writable for fmi2SerializeFMUstate, readable \
        for fmi2DeSerializeFMUstate), or is NULL with `size = 0`.";
    /// fmi2GetFMUstate: a new state, or overwrite `*FMUstate` when it is not NULL.
    "fmi2GetFMUstate" => fn fmi2_get_fmu_state(
        c: Fmi2Component,
        state: *mut Fmi2FmuState,
    ) -> Status {
        b::get_fmu_state(c, state)
    }
    /// fmi2SetFMUstate.
    "fmi2SetFMUstate" => fn fmi2_set_fmu_state(c: Fmi2Component, state: Fmi2FmuState) -> Status {
        b::set_fmu_state(c, state)
    }
    /// fmi2FreeFMUstate (`*FMUstate` NULL: nothing to do; set to NULL after).
    "fmi2FreeFMUstate" => fn fmi2_free_fmu_state(
        c: Fmi2Component,
        state: *mut Fmi2FmuState,
    ) -> Status {
        b::free_fmu_state(c, state)
    }
    /// fmi2SerializedFMUstateSize.
    "fmi2SerializedFMUstateSize" => fn fmi2_serialized_fmu_state_size(
        c: Fmi2Component,
        state: Fmi2FmuState,
        size: *mut usize,
    ) -> Status {
        b::serialized_size(c, state, size)
    }
    /// fmi2SerializeFMUstate (`size` must be the one of fmi2SerializedFMUstateSize).
    "fmi2SerializeFMUstate" => fn fmi2_serialize_fmu_state(
        c: Fmi2Component,
        state: Fmi2FmuState,
        serialized_state: *mut c_char,
        size: usize,
    ) -> Status {
        b::serialize(c, state, serialized_state, size)
    }
    /// fmi2DeSerializeFMUstate: always a new state into `*FMUstate`.
    "fmi2DeSerializeFMUstate" => fn fmi2_de_serialize_fmu_state(
        c: Fmi2Component,
        serialized_state: *const c_char,
        size: usize,
        state: *mut Fmi2FmuState,
    ) -> Status {
        b::deserialize(c, serialized_state, size, state)
    }
}

export! {
    safety: "`c` is as for fmi2DoStep; `value` is NULL or valid for one write of its type.";
    /// fmi2GetStatus.
    "fmi2GetStatus" => fn fmi2_get_status(
        c: Fmi2Component,
        kind: c_int,
        value: *mut c_int,
    ) -> Status {
        b::get_status(c, kind, value)
    }
    /// fmi2GetRealStatus (fmi2LastSuccessfulTime).
    "fmi2GetRealStatus" => fn fmi2_get_real_status(
        c: Fmi2Component,
        kind: c_int,
        value: *mut f64,
    ) -> Status {
        b::get_real_status(c, kind, value)
    }
    /// fmi2GetIntegerStatus.
    "fmi2GetIntegerStatus" => fn fmi2_get_integer_status(
        c: Fmi2Component,
        kind: c_int,
        value: *mut c_int,
    ) -> Status {
        b::get_integer_status(c, kind, value)
    }
    /// fmi2GetBooleanStatus (fmi2Terminated).
    "fmi2GetBooleanStatus" => fn fmi2_get_boolean_status(
        c: Fmi2Component,
        kind: c_int,
        value: *mut Fmi2Boolean,
    ) -> Status {
        b::get_boolean_status(c, kind, value)
    }
    /// fmi2GetStringStatus (no string status: `value` is not written).
    "fmi2GetStringStatus" => fn fmi2_get_string_status(
        c: Fmi2Component,
        kind: c_int,
        value: *mut Fmi2String,
    ) -> Status {
        b::get_string_status(c, kind, value)
    }
}
