// ~720 lines, 245 of them unit tests: the accumulator and its tests read best together.
//! Online metrics (spec §19): the metrics of §8/§15.4 accumulated while the simulation runs, on
//! the absolute grid t_k = k·h, h = [`GRID_DT`] = 1e-5 s (the metric grid of §16.1), from the
//! integrator's dense output, so that a master at any communication step sees the µs-scale
//! jerk and a_rp peaks. A plain accumulator: [`crate::sim::Simulation`] feeds it one [`Sample`]
//! per grid point; it knows nothing of the FMU.

use super::{butter_lowpass_sos, sosfilt_zi, Sos};
use crate::model::driver::TransitionKind;
use crate::sim::{grid, Outputs};
use serde::{Deserialize, Serialize};

/// Grid interval of the online metrics h [s]: the authoritative metric grid of §16.1 (the
/// `METRIC_DT` of the offline metrics, [`crate::optimize::shaper_problem::METRIC_DT`]).
pub const GRID_DT: f64 = 1e-5;

/// Order of the comfort filter: the 4th-order Butterworth of §8/§16.2 (two sections).
pub const COMFORT_ORDER: usize = 4;

/// Tolerance of "a grid time at or after t" [grid intervals] (the offline windows' 1e-6).
const GRID_TOL: f64 = 1e-6;

/// What the accumulator reads of one grid sample (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Vehicle acceleration a [m/s²] (§8; its derivative is `jerk`).
    pub acc: f64,
    /// Analytic jerk [m/s³] (§8, §15.4).
    pub jerk: f64,
    /// Planet-mean ring–planet LOA acceleration a_rp [m/s²] (§8).
    pub a_rp: f64,
    /// Motor power at the rotor T_m ω_s [W] (> 0 driving, < 0 regenerating).
    pub p_motor: f64,
    /// Power dissipated by the friction (hydraulic) brakes [W] (≥ 0).
    pub p_friction: f64,
    /// Coast-flank margin max_n δ_sn + Δb [m]: every sun mesh in coast-flank contact iff < 0.
    pub coast_margin: f64,
    /// Drive-flank margin min_n δ_sn − Δb [m]: every sun mesh in drive-flank contact iff > 0.
    pub drive_margin: f64,
    /// Motor-torque command before the lag [N·m] (its sign changes mark external transitions).
    pub t_cmd: f64,
}

impl Sample {
    /// The sample of the outputs `o` for sun-mesh half backlash `half_backlash_sun` [m] and
    /// wheel radius `wheel_radius` [m]. The friction-brake power is
    /// (T_hyd,F |v_hub| + T_hyd,R |v|)/r_w (front brake on the hub, rear on the body; the two
    /// speeds coincide on the rigid set); a stuck brake (§17.1) is at rest and dissipates 0.
    pub fn from_outputs(o: &Outputs, half_backlash_sun: f64, wheel_radius: f64) -> Self {
        let d = &o.delta_s[..o.n];
        let dmax = d.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let dmin = d.iter().copied().fold(f64::INFINITY, f64::min);
        let b = &o.braking;
        Sample {
            acc: o.a,
            jerk: o.jerk,
            a_rp: o.a_rp,
            p_motor: o.t_m * o.w_sun,
            p_friction: (b.t_hyd_front * o.v_hub.abs() + b.t_hyd_rear * o.v.abs()) / wheel_radius,
            coast_margin: dmax + half_backlash_sun,
            drive_margin: dmin - half_backlash_sun,
            t_cmd: o.t_cmd,
        }
    }

    /// The sample at fraction `theta` ∈ [0, 1] of a step of length `h` [s] from the sample
    /// `a` at its start to `b` at its end (the grid samples inside a fixed step longer than the
    /// grid, the `vehicle` integrator, spec §19.1): the jerk is the derivative of the cubic
    /// Hermite interpolant of the acceleration (values `acc` and slopes `jerk` at both ends), so
    /// that it integrates to the step's change of acceleration, which is what the comfort
    /// filter sees of an impact's µs-scale jerk spike; every other field is interpolated
    /// linearly.
    pub fn interpolate(a: &Sample, b: &Sample, theta: f64, h: f64) -> Self {
        let l = |x: f64, y: f64| x + theta * (y - x);
        let t2 = theta * theta;
        let jerk = 6.0 * (t2 - theta) * (a.acc - b.acc) / h
            + a.jerk * (3.0 * t2 - 4.0 * theta + 1.0)
            + b.jerk * (3.0 * t2 - 2.0 * theta);
        Sample {
            acc: l(a.acc, b.acc),
            jerk,
            a_rp: l(a.a_rp, b.a_rp),
            p_motor: l(a.p_motor, b.p_motor),
            p_friction: l(a.p_friction, b.p_friction),
            coast_margin: l(a.coast_margin, b.coast_margin),
            drive_margin: l(a.drive_margin, b.drive_margin),
            t_cmd: l(a.t_cmd, b.t_cmd),
        }
    }

    /// Full-contact flank of the sun meshes: +1 every one on the drive flank, −1 every one on
    /// the coast flank (the `contact_sun` states of the FMU and the t_lash test of
    /// `metrics::compute`), 0 otherwise.
    pub fn flank(&self) -> i8 {
        if self.drive_margin > 0.0 {
            1
        } else if self.coast_margin < 0.0 {
            -1
        } else {
            0
        }
    }
}

/// How transitions start by themselves (besides [`OnlineMetrics::start_transition`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Triggers {
    /// The internal scenario's transition: its kind and time t0 [s]; it starts at the first
    /// grid sample at or after t0.
    pub at_time: Option<(TransitionKind, f64)>,
    /// Start a transition at every sign change of the motor-torque command between two grid
    /// samples (shaper `external`); its time is linearly interpolated.
    pub on_command_reversal: bool,
}

/// The most recent transition and the metrics accumulated since its start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// Kind (`TransitionKind::None`: none yet).
    pub kind: TransitionKind,
    /// Start time [s] (−1: none yet).
    pub start: f64,
    /// Peak |jerk| over the grid samples since the start [m/s³].
    pub jerk_peak: f64,
    /// Peak |jerk_comfort| over the grid samples since the start [m/s³].
    pub jerk_comfort_peak: f64,
    /// Σ a_rp² over the grid samples since the start [m²/s⁴].
    sum_sq: f64,
    /// Number of grid samples since the start.
    n: u64,
    /// Time from the start to the first lash crossing completed after it [s] (−1: none yet).
    pub lash_time: f64,
}

impl Default for Transition {
    fn default() -> Self {
        Transition {
            kind: TransitionKind::None,
            start: -1.0,
            jerk_peak: 0.0,
            jerk_comfort_peak: 0.0,
            sum_sq: 0.0,
            n: 0,
            lash_time: -1.0,
        }
    }
}

impl Transition {
    /// RMS of a_rp over the grid samples from the start to now [m/s²] (0 before any sample).
    pub fn a_rp_rms(&self) -> f64 {
        if self.n == 0 {
            0.0
        } else {
            (self.sum_sq / self.n as f64).sqrt()
        }
    }
}

/// The online-metric accumulator (spec §19). Fed one [`Sample`] per grid point t_k = k·h in
/// order; every value it reports is that of the last sample taken.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OnlineMetrics {
    /// Automatic transition starts.
    triggers: Triggers,
    /// Comfort filter: 4th-order Butterworth low-pass sections at fs = 1/h.
    sos: Vec<Sos>,
    /// Comfort filter state (transposed direct form II, one pair per section).
    z: Vec<[f64; 2]>,
    /// Index k of the next grid sample.
    k_next: u64,
    /// Samples taken.
    n_samples: u64,
    /// Grid time of the last sample [s].
    t_last: f64,
    /// Running peak |jerk| [m/s³].
    jerk_peak: f64,
    /// Comfort-filtered jerk at the last sample [m/s³].
    jerk_comfort: f64,
    /// Running peak |jerk_comfort| [m/s³].
    jerk_comfort_peak: f64,
    /// Ring buffer of the last `ring_cap` a_rp samples [m/s²].
    ring: Vec<f64>,
    /// Capacity of the ring: round(W/h) + 1 samples (the window [t − W, t] on the grid).
    ring_cap: usize,
    /// Next write position once the ring is full.
    ring_head: usize,
    /// Last full-contact flank of the sun meshes (+1 drive, −1 coast, 0 none yet).
    flank: i8,
    /// Flank margins (coast, drive) of the last sample [m].
    margins: [f64; 2],
    /// Completed lash crossings.
    lash_crossings: u64,
    /// Time of the last completed crossing [s] (−1: none yet).
    lash_crossing_last_time: f64,
    /// Motor and friction-brake power at the last sample [W].
    power: [f64; 2],
    /// ∫ max(−T_m ω_s, 0) dt [J].
    e_regen: f64,
    /// ∫ max(T_m ω_s, 0) dt [J].
    e_drive: f64,
    /// ∫ P_friction dt [J].
    e_friction: f64,
    /// Last non-zero motor-torque command sample (t [s], value [N·m]).
    cmd_prev: Option<(f64, f64)>,
    /// Whether the time trigger has fired.
    time_fired: bool,
    /// Number of transitions started.
    transition_count: u64,
    /// The most recent transition.
    transition: Transition,
}

impl OnlineMetrics {
    /// A fresh accumulator: comfort filter cut-off `fc` [Hz] (the §8 jerk low-pass), sliding
    /// a_rp window `window` [s] (≥ 0), automatic starts `triggers`; the first sample is k = 0.
    pub fn new(fc: f64, window: f64, triggers: Triggers) -> Self {
        let ring_cap = (window / GRID_DT).round().max(0.0) as usize + 1;
        let sos = butter_lowpass_sos(COMFORT_ORDER, fc, 1.0 / GRID_DT);
        OnlineMetrics {
            triggers,
            z: vec![[0.0; 2]; sos.len()],
            sos,
            k_next: 0,
            n_samples: 0,
            t_last: 0.0,
            jerk_peak: 0.0,
            jerk_comfort: 0.0,
            jerk_comfort_peak: 0.0,
            ring: Vec::with_capacity(ring_cap),
            ring_cap,
            ring_head: 0,
            flank: 0,
            margins: [0.0; 2],
            lash_crossings: 0,
            lash_crossing_last_time: -1.0,
            power: [0.0; 2],
            e_regen: 0.0,
            e_drive: 0.0,
            e_friction: 0.0,
            cmd_prev: None,
            time_fired: false,
            transition_count: 0,
            transition: Transition::default(),
        }
    }

    /// Time of the next grid sample k·h [s].
    pub fn next_time(&self) -> f64 {
        self.k_next as f64 * GRID_DT
    }

    /// Moves the next grid sample to the first grid time at or after `t` if it lies before `t`
    /// (a state restored without online metrics): the metrics then start at `t`.
    pub fn align(&mut self, t: f64) {
        if self.next_time() < t - GRID_TOL * GRID_DT {
            self.k_next = grid::first_after(t, GRID_DT, -grid::point_tol(t, GRID_DT));
        }
    }

    /// The automatic transition starts in force.
    pub fn triggers(&self) -> Triggers {
        self.triggers
    }

    /// Replaces the automatic transition starts (e.g. a driver mode that starts every
    /// transition itself through [`OnlineMetrics::start_transition`] switches them off).
    pub fn set_triggers(&mut self, triggers: Triggers) {
        self.triggers = triggers;
    }

    /// Starts a new most recent transition of `kind` at time `t` [s]: its metrics restart and
    /// take the grid samples at or after `t`; the count goes up by one.
    pub fn start_transition(&mut self, kind: TransitionKind, t: f64) {
        self.transition_count += 1;
        self.transition = Transition {
            kind,
            start: t,
            ..Transition::default()
        };
    }

    /// Takes the sample `s` at the next grid time t_k (then k ← k + 1).
    pub fn push(&mut self, s: &Sample) {
        let tk = self.next_time();
        let h = GRID_DT;
        let first = self.n_samples == 0;
        // automatic transition starts due at this sample
        if let (Some((kind, t0)), false) = (self.triggers.at_time, self.time_fired) {
            if tk >= t0 - GRID_TOL * h {
                self.time_fired = true;
                self.start_transition(kind, t0);
            }
        }
        if self.triggers.on_command_reversal && s.t_cmd != 0.0 {
            if let Some((tp, cp)) = self.cmd_prev {
                if cp * s.t_cmd < 0.0 {
                    let tc = tp + (tk - tp) * cp / (cp - s.t_cmd);
                    self.start_transition(TransitionKind::from_side(cp), tc);
                }
            }
            self.cmd_prev = Some((tk, s.t_cmd));
        }
        // comfort filter: forward sosfilt (transposed direct form II), steady state at the
        // first sample (the state sosfiltfilt's forward pass starts from, scaled to x_0)
        if first {
            let x0 = s.jerk;
            self.z = sosfilt_zi(&self.sos)
                .iter()
                .map(|z| [z[0] * x0, z[1] * x0])
                .collect();
        }
        let mut x = s.jerk;
        for (sec, z) in self.sos.iter().zip(self.z.iter_mut()) {
            let [b0, b1, b2, _, a1, a2] = *sec;
            let y = b0 * x + z[0];
            z[0] = b1 * x - a1 * y + z[1];
            z[1] = b2 * x - a2 * y;
            x = y;
        }
        self.jerk_comfort = x;
        self.jerk_peak = self.jerk_peak.max(s.jerk.abs());
        self.jerk_comfort_peak = self.jerk_comfort_peak.max(x.abs());
        // sliding window of a_rp
        if self.ring.len() < self.ring_cap {
            self.ring.push(s.a_rp);
        } else {
            self.ring[self.ring_head] = s.a_rp;
            // the next slot, wrapped (no integer division on the per-sample path)
            self.ring_head = if self.ring_head + 1 == self.ring_cap {
                0
            } else {
                self.ring_head + 1
            };
        }
        // lash crossings: full contact on one flank, then on the other
        let flank = s.flank();
        let margins = [s.coast_margin, s.drive_margin];
        if first {
            self.flank = flank;
        } else if flank != 0 && flank != self.flank {
            if self.flank != 0 {
                let j = if flank < 0 { 0 } else { 1 };
                let (g0, g1) = (self.margins[j], margins[j]);
                let tc = self.t_last + (tk - self.t_last) * g0 / (g0 - g1);
                self.lash_crossings += 1;
                self.lash_crossing_last_time = tc;
                let tr = &mut self.transition;
                if tr.kind != TransitionKind::None
                    && tr.lash_time < 0.0
                    && tc >= tr.start - GRID_TOL * h
                {
                    tr.lash_time = (tc - tr.start).max(0.0);
                }
            }
            self.flank = flank;
        }
        self.margins = margins;
        // energies (trapezoid on the grid)
        let power = [s.p_motor, s.p_friction];
        if !first {
            let [m0, f0] = self.power;
            let [m1, f1] = power;
            self.e_regen += 0.5 * ((-m0).max(0.0) + (-m1).max(0.0)) * h;
            self.e_drive += 0.5 * (m0.max(0.0) + m1.max(0.0)) * h;
            self.e_friction += 0.5 * (f0 + f1) * h;
        }
        self.power = power;
        // the most recent transition
        let tr = &mut self.transition;
        if tr.kind != TransitionKind::None && tk >= tr.start - GRID_TOL * h {
            tr.jerk_peak = tr.jerk_peak.max(s.jerk.abs());
            tr.jerk_comfort_peak = tr.jerk_comfort_peak.max(x.abs());
            tr.sum_sq += s.a_rp.powi(2);
            tr.n += 1;
        }
        self.t_last = tk;
        self.n_samples += 1;
        self.k_next += 1;
    }

    /// Sets the comfort filter's state components with 0 < |z| < `below` to a zero of their
    /// sign (the fixed-step path, [`crate::sim::FLUSH_BELOW`]): at rest the jerk is 0 and the
    /// filter's state decays exponentially into the subnormal range, where every operation
    /// takes a microcode assist (a 1 ms step at rest after a stop cost ~1.4x a moving one).
    pub fn flush_tiny(&mut self, below: f64) {
        for z in self.z.iter_mut().flatten() {
            if z.abs() < below {
                *z = 0.0f64.copysign(*z);
            }
        }
    }

    /// Grid samples taken.
    pub fn samples(&self) -> u64 {
        self.n_samples
    }
    /// Grid time of the last sample [s] (0 before any).
    pub fn last_time(&self) -> f64 {
        self.t_last
    }
    /// Running peak |jerk| over the grid since the start [m/s³].
    pub fn jerk_peak(&self) -> f64 {
        self.jerk_peak
    }
    /// Causal comfort-filtered jerk at the last sample [m/s³].
    pub fn jerk_comfort(&self) -> f64 {
        self.jerk_comfort
    }
    /// Running peak |jerk_comfort| [m/s³].
    pub fn jerk_comfort_peak(&self) -> f64 {
        self.jerk_comfort_peak
    }
    /// RMS of a_rp over the grid samples in [t − W, t] (fewer at the start) [m/s²], summed
    /// oldest first (the order of the offline window RMS).
    pub fn a_rp_rms_sliding(&self) -> f64 {
        let n = self.ring.len();
        if n == 0 {
            return 0.0;
        }
        let (new, old) = self.ring.split_at(self.ring_head);
        let sum = old.iter().chain(new).map(|v| v.powi(2)).sum::<f64>();
        (sum / n as f64).sqrt()
    }
    /// Completed lash crossings (FMU Integer, saturating).
    pub fn lash_crossings(&self) -> i32 {
        i32::try_from(self.lash_crossings).unwrap_or(i32::MAX)
    }
    /// Time of the last completed lash crossing [s] (−1: none yet).
    pub fn lash_crossing_last_time(&self) -> f64 {
        self.lash_crossing_last_time
    }
    /// ∫ max(−T_m ω_s, 0) dt since the start [J].
    pub fn e_regen_total(&self) -> f64 {
        self.e_regen
    }
    /// ∫ max(T_m ω_s, 0) dt since the start [J].
    pub fn e_drive_total(&self) -> f64 {
        self.e_drive
    }
    /// ∫ P_friction dt since the start [J].
    pub fn e_friction_total(&self) -> f64 {
        self.e_friction
    }
    /// Kind code of the most recent transition (0 none, 1 drive→regen, 2 regen→drive).
    pub fn transition_kind(&self) -> i32 {
        self.transition.kind.code()
    }
    /// Transitions started (FMU Integer, saturating).
    pub fn transition_count(&self) -> i32 {
        i32::try_from(self.transition_count).unwrap_or(i32::MAX)
    }
    /// The most recent transition.
    pub fn transition(&self) -> &Transition {
        &self.transition
    }
    /// Start time of the most recent transition [s] (−1: none yet).
    pub fn transition_start_time(&self) -> f64 {
        self.transition.start
    }
    /// Peak |jerk| since the most recent transition started [m/s³].
    pub fn transition_jerk_peak(&self) -> f64 {
        self.transition.jerk_peak
    }
    /// Peak |jerk_comfort| since the most recent transition started [m/s³].
    pub fn transition_jerk_comfort_peak(&self) -> f64 {
        self.transition.jerk_comfort_peak
    }
    /// RMS of a_rp from the start of the most recent transition to now [m/s²].
    pub fn transition_a_rp_rms(&self) -> f64 {
        self.transition.a_rp_rms()
    }
    /// Time from the start of the most recent transition to its first lash crossing [s] (−1:
    /// none yet).
    pub fn transition_lash_time(&self) -> f64 {
        self.transition.lash_time
    }
}

#[cfg(test)]
mod tests {
    use super::super::sosfilt;
    use super::*;

    fn sample(jerk: f64, a_rp: f64) -> Sample {
        Sample {
            jerk,
            a_rp,
            drive_margin: 1.0,
            coast_margin: 3.0,
            ..Sample::default()
        }
    }

    /// The interpolated sample of a fixed step (§19.1): at the ends it is the end samples; the
    /// jerk is exact for a cubic acceleration a(t) (the derivative of its Hermite
    /// interpolant), so it integrates to the step's change of acceleration; the other fields
    /// are linear.
    #[test]
    fn interpolated_sample_is_exact_for_a_cubic_acceleration() {
        let h = 3.16e-5;
        let acc = |t: f64| 2.0 - 3e4 * t + 4e8 * t * t - 7e12 * t * t * t;
        let jerk = |t: f64| -3e4 + 8e8 * t - 21e12 * t * t;
        let at = |t: f64| Sample {
            acc: acc(t),
            jerk: jerk(t),
            a_rp: 10.0 + 1e5 * t,
            ..Sample::default()
        };
        let (a, b) = (at(0.0), at(h));
        assert_eq!(Sample::interpolate(&a, &b, 0.0, h), a);
        let end = Sample::interpolate(&a, &b, 1.0, h);
        assert!((end.jerk - b.jerk).abs() <= 1e-12 * b.jerk.abs());
        for i in 1..10 {
            let theta = i as f64 / 10.0;
            let s = Sample::interpolate(&a, &b, theta, h);
            let want = jerk(theta * h);
            assert!(
                (s.jerk - want).abs() <= 1e-9 * 3e4,
                "{theta}: {} {want}",
                s.jerk
            );
            assert!((s.a_rp - at(theta * h).a_rp).abs() <= 1e-12);
            assert!((s.acc - (a.acc + theta * (b.acc - a.acc))).abs() <= 1e-15);
        }
    }

    /// The comfort filter is the forward pass of the offline zero-phase filter on the same
    /// samples from the same initial state (steady state scaled to the first sample): bitwise.
    #[test]
    fn comfort_filter_is_the_forward_pass_of_sosfiltfilt() {
        let x: Vec<f64> = (0..5000)
            .map(|i| {
                let t = i as f64 * GRID_DT;
                3.0 + 40.0 * (2.0 * std::f64::consts::PI * 30.0 * t).sin() + (i % 7) as f64
            })
            .collect();
        let mut om = OnlineMetrics::new(10.0, 0.02, Triggers::default());
        let mut online = Vec::new();
        for &v in &x {
            om.push(&sample(v, 0.0));
            online.push(om.jerk_comfort());
        }
        let sos = butter_lowpass_sos(4, 10.0, 1.0 / GRID_DT);
        let mut y = x.clone();
        let mut z: Vec<[f64; 2]> = sosfilt_zi(&sos)
            .iter()
            .map(|z| [z[0] * x[0], z[1] * x[0]])
            .collect();
        sosfilt(&sos, &mut y, &mut z);
        assert_eq!(online, y);
        assert_eq!(
            om.jerk_comfort_peak(),
            y.iter().fold(0.0f64, |m, v| m.max(v.abs()))
        );
        assert_eq!(om.jerk_peak(), x.iter().fold(0.0f64, |m, v| m.max(v.abs())));
        // steady state: a constant passes unchanged from the first sample on
        let mut c = OnlineMetrics::new(10.0, 0.02, Triggers::default());
        for _ in 0..100 {
            c.push(&sample(2.5, 0.0));
            assert!(
                (c.jerk_comfort() - 2.5).abs() < 1e-9,
                "{}",
                c.jerk_comfort()
            );
        }
    }

    /// The sliding RMS is the RMS over the last round(W/h) + 1 samples, bitwise the window
    /// RMS of the offline metrics (same order of summation), at every sample.
    #[test]
    fn sliding_rms_is_the_window_rms() {
        let w = 0.001; // 101 samples
        let mut om = OnlineMetrics::new(10.0, w, Triggers::default());
        let a: Vec<f64> = (0..1000).map(|i| ((i * 37) % 101) as f64 - 50.0).collect();
        for (i, &v) in a.iter().enumerate() {
            om.push(&sample(0.0, v));
            let lo = i.saturating_sub(100);
            let r = &a[lo..=i];
            let want = (r.iter().map(|v| v.powi(2)).sum::<f64>() / r.len() as f64).sqrt();
            assert_eq!(om.a_rp_rms_sliding(), want, "sample {i}");
        }
    }

    /// Crossings: full contact on one flank, then on the other; a return to the same flank
    /// through the gap is none. The time is interpolated linearly between grid samples.
    #[test]
    fn lash_crossings_on_a_synthetic_signal() {
        let db = 1.0;
        // one deflection for every mesh: δ(t_k)
        let delta = |k: usize| -> f64 {
            match k {
                0..=9 => 2.0,    // drive
                10..=14 => 0.5,  // gap, back to drive below: no crossing
                15..=19 => 2.0,  // drive
                20 => 0.0,       // gap
                21..=29 => -1.5, // coast: crossing between 20 and 21
                _ => 3.0,        // drive again: crossing between 29 and 30
            }
        };
        let mut om = OnlineMetrics::new(10.0, 0.02, Triggers::default());
        om.start_transition(TransitionKind::DriveToRegen, 17.0 * GRID_DT);
        for k in 0..40 {
            let d = delta(k);
            om.push(&Sample {
                coast_margin: d + db,
                drive_margin: d - db,
                ..Sample::default()
            });
            if k == 21 {
                assert_eq!(om.lash_crossings(), 1);
                // margin max δ + Δb: 1 at t_20, −0.5 at t_21 → 2/3 of the interval
                let want = 20.0 * GRID_DT + GRID_DT * 1.0 / 1.5;
                assert!((om.lash_crossing_last_time() - want).abs() < 1e-18);
                let lt = om.transition_lash_time();
                assert!((lt - (want - 17.0 * GRID_DT)).abs() < 1e-18, "{lt}");
            }
        }
        assert_eq!(om.lash_crossings(), 2);
        // min δ − Δb: −2.5 at t_29, 2 at t_30 → 2.5/4.5 of the interval
        let want = 29.0 * GRID_DT + GRID_DT * 2.5 / 4.5;
        assert!((om.lash_crossing_last_time() - want).abs() < 1e-18);
        // the transition keeps its first crossing
        assert!((om.transition_lash_time() - (20.0 + 1.0 / 1.5 - 17.0) * GRID_DT).abs() < 1e-18);
    }

    /// Transitions: the time trigger fires at the first grid sample at or after t0, the
    /// command trigger at a sign change (interpolated time); the transition metrics take the
    /// samples from the start on.
    #[test]
    fn transitions_start_and_accumulate() {
        let trig = Triggers {
            at_time: Some((TransitionKind::DriveToRegen, 5.0 * GRID_DT)),
            on_command_reversal: true,
        };
        let mut om = OnlineMetrics::new(10.0, 0.02, trig);
        assert_eq!((om.transition_kind(), om.transition_count()), (0, 0));
        assert_eq!(om.transition_start_time(), -1.0);
        let cmd = |k: usize| if k < 10 { 40.0 } else { -20.0 };
        let mut sum = 0.0;
        for k in 0..20usize {
            let s = Sample {
                jerk: if k == 3 { 100.0 } else { k as f64 },
                a_rp: k as f64,
                t_cmd: cmd(k),
                drive_margin: 1.0,
                coast_margin: 3.0,
                ..Sample::default()
            };
            om.push(&s);
            if k == 5 {
                assert_eq!((om.transition_kind(), om.transition_count()), (1, 1));
                assert_eq!(om.transition_jerk_peak(), 5.0);
            }
            if k >= 10 {
                sum += (k as f64).powi(2);
            }
        }
        // 40 at t_9, −20 at t_10: zero at 2/3 of the interval
        assert_eq!((om.transition_kind(), om.transition_count()), (1, 2));
        let want = 9.0 * GRID_DT + GRID_DT * 40.0 / 60.0;
        assert!((om.transition_start_time() - want).abs() < 1e-18);
        assert_eq!(om.transition_jerk_peak(), 19.0);
        assert_eq!(om.jerk_peak(), 100.0);
        assert_eq!(om.transition_a_rp_rms(), (sum / 10.0f64).sqrt());
        assert_eq!(om.transition_lash_time(), -1.0);
    }

    /// Energies: trapezoid of the positive parts; E_regen − E_drive is the trapezoid of
    /// −T_m ω_s (the offline E_regen).
    #[test]
    fn energies_are_trapezoids() {
        let mut om = OnlineMetrics::new(10.0, 0.02, Triggers::default());
        let p: Vec<f64> = (0..100).map(|k| 1000.0 - 25.0 * k as f64).collect();
        for &v in &p {
            om.push(&Sample {
                p_motor: v,
                p_friction: 10.0,
                drive_margin: 1.0,
                coast_margin: 3.0,
                ..Sample::default()
            });
        }
        let signed: f64 = p.windows(2).map(|w| 0.5 * (-w[0] - w[1]) * GRID_DT).sum();
        let net = om.e_regen_total() - om.e_drive_total();
        assert!(
            (net - signed).abs() < 1e-12 * signed.abs(),
            "{net} vs {signed}"
        );
        assert!(om.e_regen_total() > 0.0 && om.e_drive_total() > 0.0);
        assert!((om.e_friction_total() - 10.0 * 99.0 * GRID_DT).abs() < 1e-12);
    }

    /// The state round-trips bit-exactly through postcard (the FMU state's encoding).
    #[test]
    fn serde_round_trip() {
        let mut om = OnlineMetrics::new(10.0, 0.001, Triggers::default());
        for k in 0..300 {
            om.push(&sample(k as f64, (k % 13) as f64));
        }
        let s = postcard::to_stdvec(&om).unwrap();
        let back: OnlineMetrics = postcard::from_bytes(&s).unwrap();
        assert_eq!(back, om);
    }

    /// The online grid is the offline metric grid (§16.1).
    #[test]
    fn grid_is_the_metric_grid() {
        assert_eq!(GRID_DT, crate::optimize::shaper_problem::METRIC_DT);
    }

    /// align moves the grid forward only.
    #[test]
    fn align_moves_forward() {
        let mut om = OnlineMetrics::new(10.0, 0.02, Triggers::default());
        om.align(0.1234567);
        assert!(
            (om.next_time() - 0.12346).abs() < 1e-15,
            "{}",
            om.next_time()
        );
        om.align(0.0);
        assert!((om.next_time() - 0.12346).abs() < 1e-15);
    }
}
