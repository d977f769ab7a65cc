//! Time grids k·d (the samples of `dt`, the online metrics' 1e-5 s grid §19, the fixed step's
//! grid §20): one robust arithmetic for all of them. An index tolerance such as
//! floor(t/d + 1e-9) fails at large t: at t = 256 s and d = 1e-5 s the index t/d = 2.56e7 is
//! rounded by about 4e-9, more than the tolerance, so a grid point on t itself could be taken
//! again (a duplicate sample, or a zero-length step). Here the index is only a first guess;
//! the decision compares the grid time (k as f64)·d, as the callers evaluate it, with t.

/// Tolerance within which a grid point counts as *at* t [s]: 1e-12 (1 + |t|) (far below any
/// grid spacing and above the rounding of t), at most a quarter of the spacing `d`, so that
/// two distinct grid points are never both at t.
#[inline]
pub fn point_tol(t: f64, d: f64) -> f64 {
    (1e-12 * (1.0 + t.abs())).min(0.25 * d)
}

/// Whether grid time `tk` is at `t` for a grid of spacing `d` ([`point_tol`]).
#[inline]
pub fn at_point(tk: f64, t: f64, d: f64) -> bool {
    (tk - t).abs() <= point_tol(t, d)
}

/// The first index k ≥ 0 of the grid k·d with (k as f64)·d > t + `margin` (a margin in
/// seconds, of either sign, |margin| < d). Robust at any t: the guess floor(t/d) − 1 is at or
/// below the answer (the rounding of t/d is far below one index), then the exact comparison
/// moves it up, at most three times.
#[inline]
pub fn first_after(t: f64, d: f64, margin: f64) -> u64 {
    let mut k = ((t / d).floor() - 1.0).max(0.0);
    while k * d <= t + margin {
        k += 1.0;
    }
    k as u64
}

/// The first sample index of the grid k·d after t that is not at t ([`at_point`]): the samples
/// of an advance call from t lie in (t, t_end], and a grid point at t was taken at the end of
/// the call before (or is the current point).
#[inline]
pub fn first_sample_after(t: f64, d: f64) -> u64 {
    first_after(t, d, point_tol(t, d))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// At every scale up to the FMU's horizon (1e6 s) and for the grids in use (1e-5 s online
    /// and step grid, 1e-4 s and 1e-3 s samples): the first sample after a time on the grid is
    /// the next grid point (no duplicate), after a time just past a grid point it is the next
    /// one, and after a time just before a grid point it is that point (no miss).
    #[test]
    fn first_sample_after_is_the_next_distinct_grid_point_at_any_time() {
        for d in [1e-5f64, 1e-4, 1e-3] {
            for t0 in [0.0f64, 0.2, 255.99, 256.0, 1000.0, 1369.0, 86400.0, 1e6] {
                let k0 = (t0 / d).round();
                let t = k0 * d;
                let k = first_sample_after(t, d) as f64;
                assert!(k * d > t && !at_point(k * d, t, d), "d {d}, t {t}: k {k}");
                assert!(
                    (k - 1.0) * d <= t || at_point((k - 1.0) * d, t, d),
                    "d {d}, t {t}: missed {}",
                    (k - 1.0) * d
                );
                assert_eq!(k, k0 + 1.0, "d {d}, t {t}");
                // a time one rounding step before or after the grid point (at it), and times
                // well before or after it
                for (t, want) in [
                    (t.next_down(), k0 + 1.0),
                    (t.next_up(), k0 + 1.0),
                    (t - 0.4 * d, k0),
                    (t + 0.4 * d, k0 + 1.0),
                ] {
                    assert_eq!(first_sample_after(t, d) as f64, want, "d {d}, t {t}");
                }
            }
        }
    }

    /// The old index tolerance fails where this one holds: at t = 256 s on the 1e-5 s grid
    /// floor(t/d + 1e-9) + 1 gives the index of a grid point at t (or one before) for some t
    /// on the grid, the helper never does.
    #[test]
    fn the_absolute_index_tolerance_fails_at_large_t() {
        let d = 1e-5;
        let mut old_bad = 0;
        for i in 0..2000u64 {
            let t = (25_600_000 + 997 * i) as f64 * d;
            let old = (t / d + 1e-9).floor() + 1.0;
            if old * d <= t + point_tol(t, d) {
                old_bad += 1;
            }
            let k = first_sample_after(t, d) as f64;
            assert!(k * d > t + point_tol(t, d) && (k - 1.0) * d <= t + point_tol(t, d));
        }
        assert!(
            old_bad > 0,
            "the old formula should fail somewhere at t ≈ 256 s"
        );
    }

    /// A margin of either sign: the first grid time at or after t (align of the online
    /// metrics) and the step grid (more than 1e-6 d after t).
    #[test]
    fn first_after_with_margins() {
        let d = 1e-5;
        for t in [0.0f64, 1e-5, 0.2, 256.0, 1e6] {
            let k = first_after(t, d, -point_tol(t, d)) as f64;
            assert!(
                k * d >= t - point_tol(t, d) && (k - 1.0) * d < t - point_tol(t, d) || k == 0.0
            );
            let g = first_after(t, d, 1e-6 * d) as f64 * d;
            assert!(g > t && g - t <= d * (1.0 + 2e-6), "t {t}: {g}");
        }
    }

    /// A run continued at t = 256 s (a state saved at 0.3 s, its time moved) in 1 ms calls
    /// of `advance_sampled` with the 1e-5 s sample grid, both integrators: every grid point
    /// of (256, 256.2] is sampled exactly once, in order (the old index tolerance took points
    /// at a call's start a second time).
    #[test]
    fn samples_at_large_t_are_neither_duplicated_nor_missed() {
        use crate::params::{Integrator, Params};
        use crate::sim::Simulation;
        for integrator in [Integrator::Realtime, Integrator::Accurate] {
            let mut p = Params::reference();
            p.integrator = integrator;
            let mut s = Simulation::new(&p).unwrap();
            s.advance_to(0.3).unwrap();
            let mut st = s.save_state();
            let t0 = 256.0;
            st.t = t0;
            st.online = None;
            s.restore_state(&st).unwrap();
            let d = 1e-5;
            let mut times = Vec::new();
            for k in 1..=200 {
                let t_end = t0 + k as f64 * 1e-3;
                s.advance_sampled(t_end, Some(d), |o| times.push(o.t))
                    .unwrap();
            }
            assert_eq!(times.len(), 20_000, "{integrator:?}");
            for (i, w) in times.windows(2).enumerate() {
                assert!(
                    (w[1] - w[0] - d).abs() < 1e-3 * d,
                    "{integrator:?}: samples {i}, {}: {} then {}",
                    i + 1,
                    w[0],
                    w[1]
                );
            }
            assert!((times[0] - (t0 + d)).abs() < 1e-3 * d);
        }
    }
}
