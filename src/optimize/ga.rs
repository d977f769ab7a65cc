//! The paper's genetic algorithm ([W21] §3, Fig. 23), real-coded: elitist generational GA with
//! binary tournament selection under Deb's feasibility rules, simulated binary crossover (SBX)
//! and polynomial mutation, on a box.

use super::{
    deb_better, evaluate_all, latin_hypercube, polynomial_mutation, sbx, Evaluation, Problem, Rng,
};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// GA settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaSettings {
    /// Population size.
    pub population: usize,
    /// Number of generations after the initial one.
    pub generations: usize,
    /// Seed of the random generator.
    pub seed: u64,
    /// Crossover probability per pair.
    pub crossover_prob: f64,
    /// SBX distribution index η_c.
    pub eta_crossover: f64,
    /// Mutation probability per variable (None = 1/n).
    pub mutation_prob: Option<f64>,
    /// Polynomial-mutation distribution index η_m.
    pub eta_mutation: f64,
    /// Tournament size.
    pub tournament: usize,
    /// Number of elites copied unchanged into the next generation.
    pub elites: usize,
    /// Worker threads for the evaluation of a generation.
    pub jobs: usize,
}

impl Default for GaSettings {
    fn default() -> Self {
        GaSettings {
            population: 50,
            generations: 60,
            seed: 1,
            crossover_prob: 0.9,
            eta_crossover: 15.0,
            mutation_prob: None,
            eta_mutation: 20.0,
            tournament: 2,
            elites: 2,
            jobs: super::default_jobs(),
        }
    }
}

/// One generation of the convergence history.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    /// Generation number (0 = initial population).
    pub generation: usize,
    /// Evaluations so far.
    pub evaluations: usize,
    /// Best objective so far.
    pub best_f: f64,
    /// Constraint violation of the best so far.
    pub best_violation: f64,
    /// Mean objective of the feasible members of this generation (NaN if none).
    pub mean_f: f64,
    /// Number of feasible members.
    pub feasible: usize,
    /// Best decision vector so far.
    pub best_x: Vec<f64>,
}

/// Result of a GA run.
#[derive(Debug, Clone)]
pub struct GaResult<A> {
    /// Best decision vector.
    pub x: Vec<f64>,
    /// Its evaluation.
    pub eval: Evaluation,
    /// Its auxiliary data.
    pub aux: A,
    /// Convergence history, one record per generation.
    pub history: Vec<GenerationRecord>,
    /// Total number of evaluations (candidates scored, repeats included).
    pub evaluations: usize,
    /// Distinct candidates actually evaluated: a repeat of a decision vector already
    /// evaluated in the run (the same bits) takes its stored result ([`Problem::evaluate`] is
    /// a pure function of `x`, so the run's outcome is unchanged).
    pub distinct_evaluations: usize,
}

/// The results of every decision vector evaluated in a run, keyed by the bits of `x`.
struct Cache<A> {
    seen: HashMap<Vec<u64>, (Evaluation, A)>,
}

impl<A: Clone + Send> Cache<A> {
    fn key(x: &[f64]) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    /// `evaluate_all` on the vectors not evaluated before (each distinct one once, in order),
    /// the stored results for the others; results in the order of `xs`.
    fn evaluate<P: Problem<Aux = A>>(
        &mut self,
        problem: &P,
        xs: &[Vec<f64>],
        jobs: usize,
    ) -> Vec<(Evaluation, A)> {
        let mut fresh: Vec<Vec<f64>> = Vec::new();
        let mut pending: HashMap<Vec<u64>, ()> = HashMap::new();
        for x in xs {
            let k = Self::key(x);
            if !self.seen.contains_key(&k) && pending.insert(k, ()).is_none() {
                fresh.push(x.clone());
            }
        }
        let res = evaluate_all(problem, &fresh, jobs);
        for (x, r) in fresh.iter().zip(res) {
            self.seen.insert(Self::key(x), r);
        }
        xs.iter()
            .map(|x| self.seen[&Self::key(x)].clone())
            .collect()
    }
}

/// Runs the GA on `problem`. `initial` points (clamped to the box) replace the first members of
/// the random initial population; `on_generation` is called after each generation.
pub fn minimize<P: Problem, F: FnMut(&GenerationRecord)>(
    problem: &P,
    settings: &GaSettings,
    initial: &[Vec<f64>],
    mut on_generation: F,
) -> GaResult<P::Aux> {
    let bounds = problem.bounds();
    let n = bounds.len();
    let np = settings.population.max(2);
    let mut rng = Rng::new(settings.seed);
    let mut pop = latin_hypercube(&mut rng, &bounds, np);
    for (p, x0) in pop.iter_mut().zip(initial) {
        *p = x0
            .iter()
            .zip(&bounds)
            .map(|(&v, &(lo, hi))| v.clamp(lo, hi))
            .collect();
    }
    let pm = settings.mutation_prob.unwrap_or(1.0 / n.max(1) as f64);
    let mut cache = Cache {
        seen: HashMap::new(),
    };
    let mut evals = cache.evaluate(problem, &pop, settings.jobs);
    let mut count = np;
    let mut history = Vec::new();
    let best_of = |evals: &[(Evaluation, P::Aux)]| {
        let mut b = 0;
        for i in 1..evals.len() {
            if deb_better(&evals[i].0, &evals[b].0, 0) {
                b = i;
            }
        }
        b
    };
    let b0 = best_of(&evals);
    let mut best = (pop[b0].clone(), evals[b0].0.clone(), evals[b0].1.clone());
    let record = |g: usize,
                  count: usize,
                  best: &(Vec<f64>, Evaluation, P::Aux),
                  evals: &[(Evaluation, P::Aux)]| {
        let feas: Vec<f64> = evals
            .iter()
            .filter(|e| e.0.feasible())
            .map(|e| e.0.f[0])
            .collect();
        GenerationRecord {
            generation: g,
            evaluations: count,
            best_f: best.1.f[0],
            best_violation: best.1.violation,
            mean_f: if feas.is_empty() {
                f64::NAN
            } else {
                feas.iter().sum::<f64>() / feas.len() as f64
            },
            feasible: feas.len(),
            best_x: best.0.clone(),
        }
    };
    let r = record(0, count, &best, &evals);
    on_generation(&r);
    history.push(r);
    for g in 1..=settings.generations {
        // elites: the best members of the current population
        let mut order: Vec<usize> = (0..np).collect();
        order.sort_by(|&a, &b| {
            if deb_better(&evals[a].0, &evals[b].0, 0) {
                std::cmp::Ordering::Less
            } else if deb_better(&evals[b].0, &evals[a].0, 0) {
                std::cmp::Ordering::Greater
            } else {
                a.cmp(&b)
            }
        });
        let n_elite = settings.elites.min(np);
        let mut next: Vec<Vec<f64>> = order[..n_elite].iter().map(|&i| pop[i].clone()).collect();
        let mut next_evals: Vec<Option<(Evaluation, P::Aux)>> = order[..n_elite]
            .iter()
            .map(|&i| Some(evals[i].clone()))
            .collect();
        let tournament = |rng: &mut Rng| {
            let mut w = rng.index(np);
            for _ in 1..settings.tournament.max(1) {
                let c = rng.index(np);
                if deb_better(&evals[c].0, &evals[w].0, 0) {
                    w = c;
                }
            }
            w
        };
        while next.len() < np {
            let a = tournament(&mut rng);
            let b = tournament(&mut rng);
            let (mut c1, mut c2) = if rng.uniform() < settings.crossover_prob {
                sbx(&mut rng, &pop[a], &pop[b], &bounds, settings.eta_crossover)
            } else {
                (pop[a].clone(), pop[b].clone())
            };
            polynomial_mutation(&mut rng, &mut c1, &bounds, settings.eta_mutation, pm);
            polynomial_mutation(&mut rng, &mut c2, &bounds, settings.eta_mutation, pm);
            next.push(c1);
            next_evals.push(None);
            if next.len() < np {
                next.push(c2);
                next_evals.push(None);
            }
        }
        let todo: Vec<usize> = (0..np).filter(|&i| next_evals[i].is_none()).collect();
        let xs: Vec<Vec<f64>> = todo.iter().map(|&i| next[i].clone()).collect();
        let res = cache.evaluate(problem, &xs, settings.jobs);
        count += xs.len();
        for (&i, r) in todo.iter().zip(res) {
            next_evals[i] = Some(r);
        }
        pop = next;
        evals = next_evals
            .into_iter()
            .map(|e| e.expect("every member evaluated"))
            .collect();
        let bi = best_of(&evals);
        if deb_better(&evals[bi].0, &best.1, 0) {
            best = (pop[bi].clone(), evals[bi].0.clone(), evals[bi].1.clone());
        }
        let r = record(g, count, &best, &evals);
        on_generation(&r);
        history.push(r);
    }
    GaResult {
        x: best.0,
        eval: best.1,
        aux: best.2,
        history,
        evaluations: count,
        distinct_evaluations: cache.seen.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Sphere;
    impl Problem for Sphere {
        type Aux = ();
        fn bounds(&self) -> Vec<(f64, f64)> {
            vec![(-5.0, 5.0); 3]
        }
        fn evaluate(&self, x: &[f64]) -> (Evaluation, ()) {
            (
                Evaluation::single(x.iter().map(|v| (v - 1.0) * (v - 1.0)).sum()),
                (),
            )
        }
    }

    /// Counts its evaluations and records the vectors it saw.
    struct Counting(std::sync::Mutex<Vec<Vec<f64>>>);
    impl Problem for Counting {
        type Aux = usize;
        fn bounds(&self) -> Vec<(f64, f64)> {
            vec![(-5.0, 5.0); 2]
        }
        fn evaluate(&self, x: &[f64]) -> (Evaluation, usize) {
            self.0.lock().unwrap().push(x.to_vec());
            (Evaluation::single(x[0] * x[0] + x[1] * x[1]), x.len())
        }
    }

    #[test]
    fn repeated_vectors_are_evaluated_once() {
        // no crossover, no mutation: every child is a copy of a parent, so only the initial
        // population is ever evaluated and the best stays its best member
        let s = GaSettings {
            population: 12,
            generations: 5,
            crossover_prob: 0.0,
            mutation_prob: Some(0.0),
            jobs: 2,
            ..Default::default()
        };
        let prob = Counting(std::sync::Mutex::new(Vec::new()));
        let r = minimize(&prob, &s, &[], |_| {});
        let seen = prob.0.lock().unwrap().clone();
        assert_eq!(seen.len(), 12, "only the initial population runs");
        assert_eq!(r.distinct_evaluations, 12);
        assert_eq!(r.evaluations, 12 + 5 * 10, "repeats still count as scored");
        let best = seen
            .iter()
            .map(|x| x[0] * x[0] + x[1] * x[1])
            .fold(f64::INFINITY, f64::min);
        assert_eq!(r.eval.f[0], best);
        // with the operators on: no vector is evaluated twice, and the scored count is unchanged
        let s = GaSettings {
            population: 20,
            generations: 30,
            jobs: 2,
            ..Default::default()
        };
        let prob = Counting(std::sync::Mutex::new(Vec::new()));
        let r = minimize(&prob, &s, &[], |_| {});
        let mut keys: Vec<Vec<u64>> = prob
            .0
            .lock()
            .unwrap()
            .iter()
            .map(|x| x.iter().map(|v| v.to_bits()).collect())
            .collect();
        let n = keys.len();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), n, "a vector evaluated twice");
        assert_eq!(r.distinct_evaluations, n);
        assert_eq!(r.evaluations, 20 + 30 * 18);
    }

    #[test]
    fn sphere_minimum_found() {
        let s = GaSettings {
            population: 30,
            generations: 60,
            jobs: 1,
            ..Default::default()
        };
        let r = minimize(&Sphere, &s, &[], |_| {});
        assert!(r.eval.f[0] < 1e-3, "{:?}", r.x);
        // the best-so-far is monotone
        assert!(r.history.windows(2).all(|w| w[1].best_f <= w[0].best_f));
    }
}
