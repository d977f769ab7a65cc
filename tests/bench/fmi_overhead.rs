//! FMI overhead of PGEP.fmu (criterion): the cost the FMI layer adds per fmi2DoStep call, and
//! the memory of one instance.
//!
//! * `doStep/fmi_1000x1e-5` vs `doStep/core_1000x1e-5`: the same 1000 communication points over
//!   10 ms (from a saved state at t = 0.1 s), once through the exported C functions and once
//!   calling `Simulation::advance_to` directly. The difference / 1000 is the FMI overhead per
//!   call (state machine, argument checks, panic boundary, output cache), independent of the
//!   integrator's work.
//! * `doStep/fmi_1x10ms`: the same interval in one call; (tiny − large) / 1000 is the whole
//!   per-call cost of small communication steps including the integrator stopping on every
//!   point.
//! * `getReal/6_outputs`: fmi2GetReal of the six contract outputs after a step.
//!
//! The summary at the end prints the per-call figures and the bytes per instance (heap counted
//! by a counting allocator, plus the serialized FMU state size). Targets: ≤ 2 µs per call,
//! ≤ 64 KiB per instance.

use criterion::{black_box, Criterion};
use pgep::fmi2::boundary::Fmi2CallbackFunctions;
use pgep::fmi2::exports::*;
use pgep::fmi2::vars::vr;
use pgep::fmi2::{Instance, NoLog, Status, GUID};
use pgep::params::Params;
use pgep::sim::Simulation;
use std::alloc::{GlobalAlloc, Layout, System};
use std::ffi::{c_void, CString};
use std::sync::atomic::{AtomicIsize, Ordering};
use std::time::{Duration, Instant};

/// Counts live heap bytes (bench binary only).
struct Counting;
static LIVE: AtomicIsize = AtomicIsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE.fetch_add(l.size() as isize, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size() as isize, Ordering::Relaxed);
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        LIVE.fetch_add(n as isize - l.size() as isize, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static ALLOC: Counting = Counting;

const T0: f64 = 0.1;
const SPAN: f64 = 0.01;
const N: usize = 1000;

/// An initialized instance through the C ABI, at t = T0, with its FMU state.
struct CFmu {
    c: *mut c_void,
    state: *mut c_void,
}

impl CFmu {
    fn new() -> CFmu {
        let cb = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let name = CString::new("bench").unwrap();
        let guid = CString::new(GUID).unwrap();
        unsafe {
            let c = fmi2_instantiate(name.as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
            assert!(!c.is_null());
            assert_eq!(fmi2_setup_experiment(c, 0, 0.0, 0.0, 0, 0.0), Status::Ok);
            assert_eq!(fmi2_enter_initialization_mode(c), Status::Ok);
            assert_eq!(fmi2_exit_initialization_mode(c), Status::Ok);
            assert_eq!(fmi2_do_step(c, 0.0, T0, 1), Status::Ok);
            let mut state = std::ptr::null_mut();
            assert_eq!(fmi2_get_fmu_state(c, &mut state), Status::Ok);
            CFmu { c, state }
        }
    }
    fn rewind(&self) {
        unsafe { assert_eq!(fmi2_set_fmu_state(self.c, self.state), Status::Ok) };
    }
    fn tiny_steps(&self) {
        let h = SPAN / N as f64;
        for k in 0..N {
            let s = unsafe { fmi2_do_step(self.c, T0 + k as f64 * h, h, 1) };
            debug_assert_eq!(s, Status::Ok);
            black_box(s);
        }
    }
    fn one_step(&self) {
        black_box(unsafe { fmi2_do_step(self.c, T0, SPAN, 1) });
    }
}

impl Drop for CFmu {
    fn drop(&mut self) {
        unsafe {
            fmi2_free_fmu_state(self.c, &mut self.state);
            fmi2_free_instance(self.c);
        }
    }
}

fn core_sim() -> (Simulation, pgep::sim::SimState) {
    let mut s = Simulation::new(&Params::default()).unwrap();
    s.advance_to(T0).unwrap();
    let st = s.save_state();
    (s, st)
}

fn core_tiny_steps(s: &mut Simulation) {
    let h = SPAN / N as f64;
    for k in 0..N {
        s.advance_to(T0 + (k + 1) as f64 * h).unwrap();
    }
    black_box(s.time());
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("doStep");
    g.sample_size(20).measurement_time(Duration::from_secs(4));
    let f = CFmu::new();
    g.bench_function("fmi_1000x1e-5", |b| {
        b.iter(|| {
            f.rewind();
            f.tiny_steps()
        })
    });
    g.bench_function("fmi_1x10ms", |b| {
        b.iter(|| {
            f.rewind();
            f.one_step()
        })
    });
    let (mut s, st) = core_sim();
    g.bench_function("core_1000x1e-5", |b| {
        b.iter(|| {
            s.restore_state(&st).unwrap();
            core_tiny_steps(&mut s)
        })
    });
    g.finish();
    let mut g = c.benchmark_group("getReal");
    let vrs = [vr::V, vr::A, vr::JERK, vr::A_RP, vr::T_M, vr::T_HYD];
    let mut out = [0.0; 6];
    g.bench_function("6_outputs", |b| {
        b.iter(|| {
            f.rewind(); // invalidates the output cache: each get recomputes the outputs
            unsafe { fmi2_get_real(f.c, vrs.as_ptr(), 6, out.as_mut_ptr()) }
        })
    });
    g.bench_function("rewind_only", |b| b.iter(|| f.rewind()));
    g.finish();
}

/// Median time of `f` over `reps` runs.
fn median(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut v: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[reps / 2]
}

fn summary() {
    let f = CFmu::new();
    let (mut s, st) = core_sim();
    let fmi_tiny = median(31, || {
        f.rewind();
        f.tiny_steps()
    });
    let fmi_one = median(31, || {
        f.rewind();
        f.one_step()
    });
    let core_tiny = median(31, || {
        s.restore_state(&st).unwrap();
        core_tiny_steps(&mut s)
    });
    let rewind = median(31, || f.rewind());
    let us = |x: f64| x * 1e6;
    println!("\n==== FMI overhead summary (medians of 31 runs, {N} points over {SPAN} s from t = {T0} s)");
    println!(
        "fmi2DoStep x{N} (1e-5 s):      {:9.1} µs  ({:.3} µs per call)",
        us(fmi_tiny - rewind),
        us(fmi_tiny - rewind) / N as f64
    );
    println!(
        "advance_to x{N} (core only):   {:9.1} µs  ({:.3} µs per call)",
        us(core_tiny - rewind),
        us(core_tiny - rewind) / N as f64
    );
    println!(
        "fmi2DoStep x1 (10 ms):          {:9.1} µs",
        us(fmi_one - rewind)
    );
    println!(
        "FMI-layer overhead per doStep:  {:.3} µs (fmi tiny − core tiny) / {N}",
        us(fmi_tiny - core_tiny) / N as f64
    );
    println!(
        "cost of a small step per call:  {:.3} µs (tiny − one large) / {N}, integrator stops included",
        us(fmi_tiny - fmi_one) / N as f64
    );

    // memory: heap of one initialized instance, plus the serialized state
    let before = LIVE.load(Ordering::Relaxed);
    let mut inst =
        Instance::instantiate("mem", 1, GUID, None, false, false, Box::new(NoLog)).unwrap();
    assert_eq!(inst.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(inst.enter_initialization_mode(), Status::Ok);
    assert_eq!(inst.exit_initialization_mode(), Status::Ok);
    assert_eq!(inst.do_step(0.0, 1e-3), Status::Ok);
    let mut o = [0.0];
    assert_eq!(inst.get_real(&[vr::V], &mut o), Status::Ok);
    let heap = LIVE.load(Ordering::Relaxed) - before;
    let snap = inst.get_fmu_state().unwrap();
    let bytes = inst.serialize(&snap).unwrap();
    println!(
        "bytes per instance: {} heap + {} inline (Instance + component header) = {:.1} KiB; serialized FMU state {} B",
        heap,
        std::mem::size_of::<Instance>() + 8,
        (heap as f64 + std::mem::size_of::<Instance>() as f64 + 8.0) / 1024.0,
        bytes.len()
    );
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
    c.final_summary();
    summary();
}
