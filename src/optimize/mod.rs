//! Optimisers for the transition shapers (spec §8, §15.7; [W21] §3, Fig. 23): the paper's
//! real-coded genetic algorithm ([`ga`]) and a multi-objective NSGA-II ([`nsga2`]), both generic
//! over a [`Problem`] — the cost function kept apart from the solver (as in argmin's `CostFunction`)
//! — and the shaper problem on the PGEP model ([`shaper_problem`]).
//!
//! **Reproducibility.** All randomness comes from one seeded [`Rng`] (xoshiro256**, seeded by
//! SplitMix64), drawn in a fixed order by the calling thread only. A generation is evaluated in
//! parallel ([`evaluate_all`]) but every result is stored at its candidate's index, so the same
//! seed gives the same result bits with any number of threads.
//!
//! **Constraints** (Deb 2000, feasibility rules): a candidate carries a total constraint
//! violation v ≥ 0 (0 = feasible). Feasible beats infeasible; two feasible ones compare by
//! objective; two infeasible ones by violation ([`deb_better`]).

pub mod ga;
pub mod nsga2;
pub mod shaper_problem;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// One evaluated candidate: objective values (one for the GA) and the constraint violation.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Objective values (minimised).
    pub f: Vec<f64>,
    /// Total constraint violation (≥ 0; 0 = feasible).
    pub violation: f64,
}

impl Evaluation {
    /// A feasible single-objective evaluation.
    pub fn single(f: f64) -> Self {
        Evaluation {
            f: vec![f],
            violation: 0.0,
        }
    }
    /// Whether the candidate satisfies every constraint.
    pub fn feasible(&self) -> bool {
        self.violation <= 0.0
    }
}

/// An optimisation problem on a box: the cost function apart from the optimiser.
pub trait Problem: Sync {
    /// Extra per-candidate data kept with the best candidates (e.g. the metrics of a run).
    type Aux: Clone + Send;
    /// Lower and upper bounds of every decision variable.
    fn bounds(&self) -> Vec<(f64, f64)>;
    /// Number of objectives.
    fn n_objectives(&self) -> usize {
        1
    }
    /// Evaluates one candidate (must be a pure function of `x`: same input, same bits).
    fn evaluate(&self, x: &[f64]) -> (Evaluation, Self::Aux);
}

/// Deb's feasibility rule for one objective `k`: whether `a` is better than `b`.
pub fn deb_better(a: &Evaluation, b: &Evaluation, k: usize) -> bool {
    match (a.feasible(), b.feasible()) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => a.f[k] < b.f[k] || (b.f[k].is_nan() && !a.f[k].is_nan()),
        (false, false) => a.violation < b.violation,
    }
}

/// Small, fast, seedable PRNG (xoshiro256**; Blackman & Vigna 2018), seeded by SplitMix64.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator from a 64-bit seed.
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        Rng {
            s: [next(), next(), next(), next()],
        }
    }
    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let r = self.s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = self.s[1] << 17;
        self.s[2] ^= self.s[0];
        self.s[3] ^= self.s[1];
        self.s[1] ^= self.s[2];
        self.s[0] ^= self.s[3];
        self.s[2] ^= t;
        self.s[3] = self.s[3].rotate_left(45);
        r
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Uniform index in 0..n (n > 0).
    pub fn index(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
}

/// Latin-hypercube sample of `n` points in the box (one point per stratum of every variable).
pub fn latin_hypercube(rng: &mut Rng, bounds: &[(f64, f64)], n: usize) -> Vec<Vec<f64>> {
    let mut pts = vec![vec![0.0; bounds.len()]; n];
    for (j, &(lo, hi)) in bounds.iter().enumerate() {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let k = rng.index(i + 1);
            perm.swap(i, k);
        }
        for (i, p) in pts.iter_mut().enumerate() {
            p[j] = lo + (hi - lo) * (perm[i] as f64 + rng.uniform()) / n as f64;
        }
    }
    pts
}

/// Simulated binary crossover (SBX, Deb & Agrawal 1995) of two parents, bounded form, with
/// distribution index `eta`; each variable is crossed with probability 0.5.
pub fn sbx(
    rng: &mut Rng,
    a: &[f64],
    b: &[f64],
    bounds: &[(f64, f64)],
    eta: f64,
) -> (Vec<f64>, Vec<f64>) {
    let mut c1 = a.to_vec();
    let mut c2 = b.to_vec();
    for j in 0..a.len() {
        let (lo, hi) = bounds[j];
        let u_swap = rng.uniform();
        let u = rng.uniform();
        if u_swap > 0.5 || (a[j] - b[j]).abs() < 1e-14 * (hi - lo).max(1e-300) {
            continue;
        }
        let (y1, y2) = if a[j] < b[j] {
            (a[j], b[j])
        } else {
            (b[j], a[j])
        };
        let child = |beta_lim: f64| {
            let alpha = 2.0 - beta_lim.powf(-(eta + 1.0));
            if u <= 1.0 / alpha {
                (u * alpha).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
            }
        };
        let d = y2 - y1;
        let bq1 = child(1.0 + 2.0 * (y1 - lo) / d);
        let x1 = 0.5 * ((y1 + y2) - bq1 * d);
        let bq2 = child(1.0 + 2.0 * (hi - y2) / d);
        let x2 = 0.5 * ((y1 + y2) + bq2 * d);
        let (x1, x2) = (x1.clamp(lo, hi), x2.clamp(lo, hi));
        if rng.uniform() < 0.5 {
            c1[j] = x2;
            c2[j] = x1;
        } else {
            c1[j] = x1;
            c2[j] = x2;
        }
    }
    (c1, c2)
}

/// Polynomial mutation (Deb & Goyal 1996), bounded form, distribution index `eta`, each
/// variable mutated with probability `pm`.
pub fn polynomial_mutation(rng: &mut Rng, x: &mut [f64], bounds: &[(f64, f64)], eta: f64, pm: f64) {
    for j in 0..x.len() {
        let (lo, hi) = bounds[j];
        let r = rng.uniform();
        let u = rng.uniform();
        if r >= pm || hi <= lo {
            continue;
        }
        let d1 = (x[j] - lo) / (hi - lo);
        let d2 = (hi - x[j]) / (hi - lo);
        let mp = 1.0 / (eta + 1.0);
        let dq = if u < 0.5 {
            let v = 2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0);
            v.powf(mp) - 1.0
        } else {
            let v = 2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0);
            1.0 - v.powf(mp)
        };
        x[j] = (x[j] + dq * (hi - lo)).clamp(lo, hi);
    }
}

/// Evaluates every candidate with up to `jobs` threads; results are stored at the candidate's
/// index, so the outcome does not depend on `jobs` or on thread timing.
pub fn evaluate_all<P: Problem>(
    problem: &P,
    xs: &[Vec<f64>],
    jobs: usize,
) -> Vec<(Evaluation, P::Aux)> {
    par_map(xs, jobs, |x| problem.evaluate(x))
}

/// `items.iter().map(f)` on up to `jobs` threads, results in index order.
pub fn par_map<T: Sync, R: Send, F: Fn(&T) -> R + Sync>(items: &[T], jobs: usize, f: F) -> Vec<R> {
    let n = items.len();
    let jobs = jobs.max(1).min(n.max(1));
    if jobs == 1 {
        return items.iter().map(&f).collect();
    }
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<R>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n {
                    break;
                }
                let r = f(&items[i]);
                if let Ok(mut g) = slots.lock() {
                    g[i] = Some(r);
                }
            });
        }
    });
    let done: Vec<Option<R>> = match slots.into_inner() {
        Ok(v) => v,
        Err(p) => p.into_inner(),
    };
    done.into_iter()
        .enumerate()
        .map(|(i, r)| r.unwrap_or_else(|| f(&items[i])))
        .collect()
}

/// Number of worker threads to use by default (the machine's available parallelism).
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rng_is_seeded_and_uniform() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let xs: Vec<f64> = (0..10000).map(|_| a.uniform()).collect();
        let ys: Vec<f64> = (0..10000).map(|_| b.uniform()).collect();
        assert_eq!(xs, ys);
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        // mean of U(0,1): 0.5 ± 3σ/√n, σ = 1/√12
        assert!(
            (mean - 0.5).abs() < 3.0 * (1.0 / 12f64).sqrt() / 100.0,
            "{mean}"
        );
        assert!(xs.iter().all(|&x| (0.0..1.0).contains(&x)));
        assert_ne!(Rng::new(8).next_u64(), Rng::new(7).next_u64());
    }

    #[test]
    fn operators_stay_in_the_box() {
        let mut r = Rng::new(1);
        let b = [(0.0, 1.0), (-5.0, 5.0)];
        for _ in 0..2000 {
            let p1 = [r.uniform(), r.range(-5.0, 5.0)];
            let p2 = [r.uniform(), r.range(-5.0, 5.0)];
            let (mut c1, c2) = sbx(&mut r, &p1, &p2, &b, 15.0);
            polynomial_mutation(&mut r, &mut c1, &b, 20.0, 0.5);
            for c in [&c1, &c2] {
                for (j, &(lo, hi)) in b.iter().enumerate() {
                    assert!(c[j] >= lo && c[j] <= hi);
                }
            }
        }
        let lhs = latin_hypercube(&mut r, &b, 10);
        for j in 0..2 {
            let mut strata: Vec<usize> = lhs
                .iter()
                .map(|p| ((p[j] - b[j].0) / (b[j].1 - b[j].0) * 10.0) as usize)
                .collect();
            strata.sort();
            assert_eq!(strata, (0..10).collect::<Vec<_>>());
        }
    }

    #[test]
    fn deb_rules() {
        let feas = Evaluation {
            f: vec![5.0],
            violation: 0.0,
        };
        let better = Evaluation {
            f: vec![1.0],
            violation: 0.0,
        };
        let inf_small = Evaluation {
            f: vec![0.1],
            violation: 0.1,
        };
        let inf_big = Evaluation {
            f: vec![0.0],
            violation: 1.0,
        };
        assert!(deb_better(&feas, &inf_small, 0));
        assert!(deb_better(&better, &feas, 0));
        assert!(deb_better(&inf_small, &inf_big, 0));
        assert!(!deb_better(&inf_big, &feas, 0));
    }
}
