//! Latency of a 1 ms `fmi2DoStep` through the FMU's C functions (issue 12, spec §20), for each
//! integrator: the distribution over the standard scenario (1 s, both parameter sets; through
//! the backlash crossings), over a 200 s stop-and-go excerpt in the driver mode (§18:
//! launches, lift-offs, brake stops, standstill, a tip-out/tip-in every cycle) and over the
//! first 200 s of the EPA UDDS (FASTSim 2.1.5's schedule, scripts/pgep_py/data/cycles/) driven
//! in the driver mode by a PI speed controller on the pedals ([`Pi`]), both parameter sets.
//! The fastest of 3 passes per step (the passes rewind with fmi2SetFMUstate; the same inputs
//! give the same bits, so every pass drives the same trajectory), as p50/p99/p99.9/max, and the
//! real-time factor: simulated seconds per CPU second of the fastest pass (the thread's CPU
//! time, clock_gettime(CLOCK_THREAD_CPUTIME_ID), over the steps and the controller).
//!
//!     cargo bench --bench latency              # everything (≈ 6 min on one core)
//!     cargo bench --bench latency -- quick     # 20 s stop-and-go, 60 s of UDDS
//!     cargo bench --bench latency -- quick only=UDDS   # only the rows whose label has "UDDS"
//!     cargo bench --bench latency -- md=scripts/results/latency.md   # also the table as a file
//!
//! A timing, never a test: the numbers depend on the machine.

use pgep::fmi2::boundary::Fmi2CallbackFunctions;
use pgep::fmi2::exports::*;
use pgep::fmi2::vars::vr;
use pgep::fmi2::{Status, GUID};
use std::ffi::{c_void, CString};
use std::time::Instant;

/// An FMU instance through the C ABI, initialized, with its state at t = 0.
struct CFmu {
    c: *mut c_void,
    state: *mut c_void,
}

impl CFmu {
    fn new(reals: &[(u32, f64)], ints: &[(u32, i32)], bools: &[(u32, bool)]) -> CFmu {
        let cb = Fmi2CallbackFunctions {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: std::ptr::null_mut(),
        };
        let name = CString::new("latency").unwrap();
        let guid = CString::new(GUID).unwrap();
        unsafe {
            let c = fmi2_instantiate(name.as_ptr(), 1, guid.as_ptr(), std::ptr::null(), &cb, 0, 0);
            assert!(!c.is_null());
            for &(v, x) in bools {
                let b = i32::from(x);
                assert_eq!(fmi2_set_boolean(c, &v, 1, &b), Status::Ok);
            }
            for &(v, x) in ints {
                assert_eq!(fmi2_set_integer(c, &v, 1, &x), Status::Ok);
            }
            for &(v, x) in reals {
                assert_eq!(fmi2_set_real(c, &v, 1, &x), Status::Ok);
            }
            assert_eq!(fmi2_setup_experiment(c, 0, 0.0, 0.0, 0, 0.0), Status::Ok);
            assert_eq!(fmi2_enter_initialization_mode(c), Status::Ok);
            assert_eq!(fmi2_exit_initialization_mode(c), Status::Ok);
            let mut state = std::ptr::null_mut();
            assert_eq!(fmi2_get_fmu_state(c, &mut state), Status::Ok);
            CFmu { c, state }
        }
    }

    fn set(&self, v: u32, x: f64) {
        unsafe { assert_eq!(fmi2_set_real(self.c, &v, 1, &x), Status::Ok) };
    }

    fn get(&self, v: u32) -> f64 {
        let mut x = f64::NAN;
        unsafe { assert_eq!(fmi2_get_real(self.c, &v, 1, &mut x), Status::Ok) };
        x
    }

    /// Wall time of each 1 ms step over `n` steps from t = 0 and the thread's CPU time of the
    /// pass [s]; `inputs(t, fmu)` (a fresh one per pass) sets the inputs before each step.
    fn pass(&self, n: usize, inputs: &mut dyn FnMut(f64, &CFmu)) -> (Vec<f64>, f64) {
        unsafe { assert_eq!(fmi2_set_fmu_state(self.c, self.state), Status::Ok) };
        let h = 1e-3;
        let cpu0 = thread_cpu_time();
        let times = (0..n)
            .map(|k| {
                let t = k as f64 * h;
                inputs(t, self);
                let t0 = Instant::now();
                let s = unsafe { fmi2_do_step(self.c, t, h, 1) };
                let dt = t0.elapsed().as_secs_f64();
                assert!(
                    s == Status::Ok || s == Status::Warning,
                    "step at {t}: {s:?}"
                );
                dt
            })
            .collect();
        (times, thread_cpu_time() - cpu0)
    }
}

/// CPU time of the calling thread [s]: POSIX `clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, to the
/// ns; NaN where it cannot be read. (The first field of /proc/thread-self/schedstat, used
/// before, is only brought up to date at the scheduler's ticks while the thread runs: it
/// lagged by up to one tick, 4 ms, which quantised the factor of the 1 s rows, e.g. to
/// 1 s / 20 ms = 50.0.)
fn thread_cpu_time() -> f64 {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec into the valid `ts`
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0 {
            return ts.tv_sec as f64 + 1e-9 * ts.tv_nsec as f64;
        }
    }
    f64::NAN
}

impl Drop for CFmu {
    fn drop(&mut self) {
        unsafe {
            fmi2_free_fmu_state(self.c, &mut self.state);
            fmi2_free_instance(self.c);
        }
    }
}

/// The fastest of `passes` per step, then p50/p99/p99.9/max [µs], the real-time factor of the
/// fastest pass (simulated s per CPU s) and the start time of the slowest step [s]. `inputs`
/// makes a fresh input program per pass.
fn distribution(
    f: &CFmu,
    n: usize,
    passes: usize,
    inputs: &dyn Fn() -> Box<dyn FnMut(f64, &CFmu)>,
) -> [f64; 6] {
    let mut best = vec![f64::INFINITY; n];
    let mut cpu = f64::INFINITY;
    for _ in 0..passes {
        let (times, c) = f.pass(n, &mut *inputs());
        for (b, x) in best.iter_mut().zip(times) {
            *b = b.min(x);
        }
        cpu = cpu.min(c);
    }
    let slowest = (0..n)
        .max_by(|&a, &b| best[a].total_cmp(&best[b]))
        .unwrap_or(0);
    best.sort_by(f64::total_cmp);
    let q = |p: f64| 1e6 * best[((p * n as f64).ceil() as usize).clamp(1, n) - 1];
    [
        q(0.5),
        q(0.99),
        q(0.999),
        1e6 * best[n - 1],
        1e-3 * n as f64 / cpu,
        1e-3 * slowest as f64,
    ]
}

/// A stop-and-go pedal profile with a 20 s period: launch at 30 % for 6 s, lift-off 2 s,
/// tip-in 3 s, lift-off 1 s, brake at 20 % to rest, standstill held (accel, brake).
fn stop_and_go(t: f64) -> (f64, f64) {
    let u = t % 20.0;
    match u {
        u if u < 6.0 => (0.3, 0.0),
        u if u < 8.0 => (0.0, 0.0),
        u if u < 11.0 => (0.2, 0.0),
        u if u < 12.0 => (0.0, 0.0),
        _ => (0.0, 0.2),
    }
}

/// The EPA UDDS speed schedule [m/s] at 1 Hz (FASTSim 2.1.5's `udds.csv`, column cycMps).
fn udds() -> Vec<f64> {
    include_str!("../../scripts/pgep_py/data/cycles/udds.csv")
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
        .collect()
}

/// A simple speed driver on the FMU's pedals (driver mode, §18): every 10 ms it reads the
/// vehicle speed `v` and asks for the acceleration a = a_ref + K_p e + K_i ∫e (e = v_ref − v,
/// v_ref and a_ref of the schedule one period ahead, linear between the 1 Hz samples), and
/// inverts the pedal maps at low speed: the accelerator gives α a_drive − (1 − α) a_coast
/// (a_drive = T_max i_tot / (r_w m), a_coast the lift-off regeneration), the brake pedal β
/// adds z_f β / β_f g of deceleration to a_coast. Pedals rate-limited (3 /s), never both;
/// at rest with a zero target the car is held with β = 0.15 and the integral reset.
struct Pi {
    v: Vec<f64>,
    a_drive: f64,
    a_coast: f64,
    a_brake: f64,
    integral: f64,
    alpha: f64,
    beta: f64,
}

impl Pi {
    const PERIOD: f64 = 0.01;
    const K_P: f64 = 1.0;
    const K_I: f64 = 0.25;
    const RATE: f64 = 3.0;
    const HOLD: f64 = 0.15;

    fn new(p: &pgep::params::Params, v: Vec<f64>) -> Pi {
        let i_tot = p.final_drive_ratio * (1.0 + f64::from(p.z_ring) / f64::from(p.z_sun));
        Pi {
            v,
            a_drive: p.motor_peak_torque_Nm * i_tot / (p.wheel_radius_m * p.vehicle_mass_kg),
            a_coast: p.coast_regen_decel_mps2,
            a_brake: p.gravity_m_per_s2 * p.braking_severity_final / p.pedal_final,
            integral: 0.0,
            alpha: 0.0,
            beta: Self::HOLD,
        }
    }

    /// Target speed [m/s] and acceleration [m/s²] at t (linear between samples).
    fn target(&self, t: f64) -> (f64, f64) {
        let k = (t.floor() as usize).min(self.v.len() - 2);
        let a = self.v[k + 1] - self.v[k];
        (self.v[k] + a * (t - k as f64), a)
    }

    /// The pedals (accel, brake) for the step at t: a control instant every 10 ms.
    fn pedals(&mut self, t: f64, fmu: &CFmu) -> (f64, f64) {
        let k = (t / Self::PERIOD).round();
        if (t - k * Self::PERIOD).abs() > 1e-9 {
            return (self.alpha, self.beta);
        }
        let v = fmu.get(vr::V);
        let (v_now, _) = self.target(t);
        let (v_ref, a_ref) = self.target(t + Self::PERIOD);
        let (mut alpha, mut beta);
        if v_ref <= 0.0 && v_now <= 0.0 && v < 0.3 {
            self.integral = 0.0;
            (alpha, beta) = (0.0, Self::HOLD);
        } else {
            let e = v_now - v;
            let a = a_ref + Self::K_P * e + Self::K_I * self.integral;
            (alpha, beta) = if a > -self.a_coast {
                ((a + self.a_coast) / (self.a_drive + self.a_coast), 0.0)
            } else {
                (0.0, (-a - self.a_coast) / self.a_brake)
            };
            if alpha.clamp(0.0, 1.0) == alpha && beta.clamp(0.0, 1.0) == beta {
                self.integral += e * Self::PERIOD;
            }
            alpha = alpha.clamp(0.0, 1.0);
            beta = beta.clamp(0.0, 1.0);
        }
        // never both: the pressed pedal is released first
        if alpha > 0.0 && self.beta > 0.0 {
            alpha = 0.0;
        }
        if beta > 0.0 && self.alpha > 0.0 {
            beta = 0.0;
        }
        let d = Self::RATE * Self::PERIOD;
        self.alpha = alpha.clamp(self.alpha - d, self.alpha + d).max(0.0);
        self.beta = beta.clamp(self.beta - d, self.beta + d).max(0.0);
        (self.alpha, self.beta)
    }
}

/// Input program of the pedals (accel, brake) as a function of t.
fn pedal_program(f: fn(f64) -> (f64, f64)) -> Box<dyn FnMut(f64, &CFmu)> {
    Box::new(move |t, fmu: &CFmu| {
        let (a, b) = f(t);
        fmu.set(vr::ACCEL_PEDAL, a);
        fmu.set(vr::BRAKE_PEDAL, b);
    })
}

/// Prints one row and keeps it as a Markdown table row in `md`.
fn row(md: &mut Vec<String>, label: &str, name: &str, d: [f64; 6]) {
    println!(
        "{label:<52} {name:>18} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.3}",
        d[0], d[1], d[2], d[3], d[4], d[5]
    );
    md.push(format!(
        "| {label} | {name} | {:.0} | {:.0} | {:.0} | {:.0} | {:.1} | {:.3} |",
        d[0], d[1], d[2], d[3], d[4], d[5]
    ));
}

/// Writes the rows as a Markdown table headed by the command and the machine to `path`.
fn write_md(path: &str, args: &[String], md: &[String]) {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let opts: Vec<&str> = args[1..]
        .iter()
        .map(String::as_str)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let mut text = format!(
        "Command: `cargo bench --bench latency -- {}` (1 ms `fmi2DoStep` through the C \
         functions, fastest of 3 passes per step, µs; x RT = simulated s per CPU s of the fastest \
         pass; t_max = start of the slowest step). Machine: {cpu}, {cores} core(s) available to the process, load {load} at \
         the end; a timing, machine-dependent.\n\n\
         | scenario | integrator | p50 | p99 | p99.9 | max | x RT | t_max [s] |\n\
         |---|---|---|---|---|---|---|---|\n",
        opts.join(" ")
    );
    for r in md {
        text.push_str(r);
        text.push('\n');
    }
    if let Err(e) = std::fs::write(path, text) {
        eprintln!("cannot write {path}: {e}");
        std::process::exit(1);
    }
    println!("wrote {path}");
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "quick");
    let only = args
        .iter()
        .find_map(|a| a.strip_prefix("only="))
        .unwrap_or("")
        .to_string();
    let wanted = |label: &str| label.contains(&only);
    let excerpt = if quick { 20_000 } else { 200_000 };
    let cycle_ms = if quick { 60_000 } else { 200_000 };
    let integrators = [(0, "accurate"), (1, "realtime 10 µs"), (2, "vehicle")];
    let none = || -> Box<dyn FnMut(f64, &CFmu)> { Box::new(|_, _| {}) };
    let mut md = Vec::new();
    println!(
        "==== 1 ms fmi2DoStep latency [µs], fastest of 3 passes per step; x RT = simulated s \
         per CPU s; t_max = start of the slowest step [s]"
    );
    println!(
        "{:<52} {:>18} {:>8} {:>8} {:>8} {:>8} {:>8} {:>9}",
        "scenario", "integrator", "p50", "p99", "p99.9", "max", "x RT", "t_max"
    );
    for (set, compliant) in [
        ("standard scenario, paper set, 1 s", false),
        ("standard scenario, compliant set, 0.7 s", true),
    ] {
        for &(code, name) in &integrators {
            if !wanted(set) {
                continue;
            }
            let f = CFmu::new(
                &[],
                &[(vr::INTEGRATOR, code)],
                &[(vr::DRIVELINE_COMPLIANCE, compliant)],
            );
            let n = if compliant { 700 } else { 1000 };
            row(&mut md, set, name, distribution(&f, n, 3, &none));
        }
    }
    let span = format!("stop-and-go excerpt, driver mode, {} s", excerpt / 1000);
    for &(code, name) in &integrators {
        let n = if code == 0 { excerpt / 10 } else { excerpt };
        let label = if code == 0 {
            format!("{} (first {} s)", span, n / 1000)
        } else {
            span.clone()
        };
        if !wanted(&label) {
            continue;
        }
        let f = CFmu::new(
            &[(vr::V0, 0.0), (vr::T_MD, 0.0)],
            &[(vr::INTEGRATOR, code), (vr::SHAPER, 1)],
            &[(vr::DRIVER_INPUT, true)],
        );
        let program = || pedal_program(stop_and_go);
        row(&mut md, &label, name, distribution(&f, n, 3, &program));
    }
    let schedule = udds();
    for (set, compliant) in [("paper", false), ("compliant", true)] {
        let params = if compliant {
            pgep::params::Params::compliant()
        } else {
            pgep::params::Params::reference()
        };
        // the vehicle setting without the online metrics too (§19: their 1e-5 s grid costs an
        // output evaluation every 10 µs whatever the step)
        for &(code, name, online) in &[
            (0, "accurate", true),
            (1, "realtime 10 µs", true),
            (2, "vehicle", true),
            (2, "vehicle, no online", false),
        ] {
            // the accurate integrator on the first launch only (it is not a real-time path)
            let n = if code == 0 { 40_000 } else { cycle_ms };
            let label = format!("UDDS 0-{} s, PI driver, {set} set", n / 1000);
            if !wanted(&label) {
                continue;
            }
            let f = CFmu::new(
                &[(vr::V0, 0.0), (vr::T_MD, 0.0), (vr::BRAKE_PEDAL, Pi::HOLD)],
                &[(vr::INTEGRATOR, code), (vr::SHAPER, 1)],
                &[
                    (vr::DRIVER_INPUT, true),
                    (vr::DRIVELINE_COMPLIANCE, compliant),
                    (vr::ONLINE_METRICS, online),
                ],
            );
            let program = || -> Box<dyn FnMut(f64, &CFmu)> {
                let mut pi = Pi::new(&params, schedule.clone());
                Box::new(move |t, fmu: &CFmu| {
                    let (a, b) = pi.pedals(t, fmu);
                    fmu.set(vr::ACCEL_PEDAL, a);
                    fmu.set(vr::BRAKE_PEDAL, b);
                })
            };
            row(&mut md, &label, name, distribution(&f, n, 3, &program));
        }
    }
    if let Some(path) = args.iter().find_map(|a| a.strip_prefix("md=")) {
        write_md(path, &args, &md);
    }
}
