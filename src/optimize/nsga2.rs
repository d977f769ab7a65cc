//! NSGA-II (Deb, Pratap, Agarwal & Meyarivan 2002): fast non-dominated sorting, crowding
//! distance, binary tournament on (rank, crowding), SBX + polynomial mutation, (μ + λ)
//! survivor selection, with Deb's constrained domination (a feasible candidate dominates an
//! infeasible one; two infeasible ones compare by violation).

use super::{evaluate_all, latin_hypercube, polynomial_mutation, sbx, Evaluation, Problem, Rng};
use serde::{Deserialize, Serialize};

/// NSGA-II settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Nsga2Settings {
    /// Population size (even).
    pub population: usize,
    /// Number of generations.
    pub generations: usize,
    /// Seed.
    pub seed: u64,
    /// Crossover probability.
    pub crossover_prob: f64,
    /// SBX distribution index.
    pub eta_crossover: f64,
    /// Mutation probability per variable (None = 1/n).
    pub mutation_prob: Option<f64>,
    /// Polynomial-mutation distribution index.
    pub eta_mutation: f64,
    /// Worker threads.
    pub jobs: usize,
}

impl Default for Nsga2Settings {
    fn default() -> Self {
        Nsga2Settings {
            population: 40,
            generations: 30,
            seed: 1,
            crossover_prob: 0.9,
            eta_crossover: 15.0,
            mutation_prob: None,
            eta_mutation: 20.0,
            jobs: super::default_jobs(),
        }
    }
}

/// A member of the final population.
#[derive(Debug, Clone)]
pub struct Member<A> {
    /// Decision vector.
    pub x: Vec<f64>,
    /// Evaluation.
    pub eval: Evaluation,
    /// Auxiliary data.
    pub aux: A,
    /// Non-domination rank (0 = first front).
    pub rank: usize,
    /// Crowding distance.
    pub crowding: f64,
}

/// Result: the final population and its first (feasible) front.
#[derive(Debug, Clone)]
pub struct Nsga2Result<A> {
    /// Final population.
    pub population: Vec<Member<A>>,
    /// Indices of the feasible members of rank 0 (the Pareto front found), by the first objective.
    pub front: Vec<usize>,
    /// Total number of evaluations.
    pub evaluations: usize,
}

/// Constrained domination: whether `a` dominates `b`.
pub fn dominates(a: &Evaluation, b: &Evaluation) -> bool {
    match (a.feasible(), b.feasible()) {
        (true, false) => true,
        (false, true) => false,
        (false, false) => a.violation < b.violation,
        (true, true) => {
            let mut strictly = false;
            for (x, y) in a.f.iter().zip(&b.f) {
                if x > y {
                    return false;
                }
                if x < y {
                    strictly = true;
                }
            }
            strictly
        }
    }
}

/// Fast non-dominated sort: the fronts as lists of indices.
pub fn non_dominated_sort(e: &[Evaluation]) -> Vec<Vec<usize>> {
    let n = e.len();
    let mut dominated: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut count = vec![0usize; n];
    let mut fronts = vec![Vec::new()];
    for p in 0..n {
        for q in 0..n {
            if p == q {
                continue;
            }
            if dominates(&e[p], &e[q]) {
                dominated[p].push(q);
            } else if dominates(&e[q], &e[p]) {
                count[p] += 1;
            }
        }
        if count[p] == 0 {
            fronts[0].push(p);
        }
    }
    let mut i = 0;
    while !fronts[i].is_empty() {
        let mut next = Vec::new();
        for &p in &fronts[i] {
            for &q in &dominated[p] {
                count[q] -= 1;
                if count[q] == 0 {
                    next.push(q);
                }
            }
        }
        i += 1;
        fronts.push(next);
    }
    fronts.pop();
    fronts
}

/// Crowding distance of the members `idx` of one front.
pub fn crowding(e: &[Evaluation], idx: &[usize]) -> Vec<f64> {
    let m = idx.len();
    let mut d = vec![0.0; m];
    if m <= 2 {
        return vec![f64::INFINITY; m];
    }
    let nobj = e[idx[0]].f.len();
    for k in 0..nobj {
        let mut ord: Vec<usize> = (0..m).collect();
        ord.sort_by(|&a, &b| e[idx[a]].f[k].total_cmp(&e[idx[b]].f[k]).then(a.cmp(&b)));
        let lo = e[idx[ord[0]]].f[k];
        let hi = e[idx[ord[m - 1]]].f[k];
        d[ord[0]] = f64::INFINITY;
        d[ord[m - 1]] = f64::INFINITY;
        if hi > lo {
            for w in 1..m - 1 {
                d[ord[w]] += (e[idx[ord[w + 1]]].f[k] - e[idx[ord[w - 1]]].f[k]) / (hi - lo);
            }
        }
    }
    d
}

fn rank_and_crowd(e: &[Evaluation]) -> (Vec<usize>, Vec<f64>) {
    let mut rank = vec![0; e.len()];
    let mut crowd = vec![0.0; e.len()];
    for (r, f) in non_dominated_sort(e).iter().enumerate() {
        let c = crowding(e, f);
        for (w, &i) in f.iter().enumerate() {
            rank[i] = r;
            crowd[i] = c[w];
        }
    }
    (rank, crowd)
}

/// Runs NSGA-II; `on_generation(g, evaluations)` is called after each generation.
pub fn minimize<P: Problem, F: FnMut(usize, usize)>(
    problem: &P,
    s: &Nsga2Settings,
    mut on_generation: F,
) -> Nsga2Result<P::Aux> {
    let bounds = problem.bounds();
    let n = bounds.len();
    let np = s.population.max(4) & !1;
    let pm = s.mutation_prob.unwrap_or(1.0 / n.max(1) as f64);
    let mut rng = Rng::new(s.seed);
    let mut xs = latin_hypercube(&mut rng, &bounds, np);
    let mut ev = evaluate_all(problem, &xs, s.jobs);
    let mut count = np;
    on_generation(0, count);
    for g in 1..=s.generations {
        let e: Vec<Evaluation> = ev.iter().map(|r| r.0.clone()).collect();
        let (rank, crowd) = rank_and_crowd(&e);
        let better =
            |a: usize, b: usize| rank[a] < rank[b] || (rank[a] == rank[b] && crowd[a] > crowd[b]);
        let mut children = Vec::with_capacity(np);
        while children.len() < np {
            let pick = |rng: &mut Rng| {
                let a = rng.index(np);
                let b = rng.index(np);
                if better(b, a) {
                    b
                } else {
                    a
                }
            };
            let a = pick(&mut rng);
            let b = pick(&mut rng);
            let (mut c1, mut c2) = if rng.uniform() < s.crossover_prob {
                sbx(&mut rng, &xs[a], &xs[b], &bounds, s.eta_crossover)
            } else {
                (xs[a].clone(), xs[b].clone())
            };
            polynomial_mutation(&mut rng, &mut c1, &bounds, s.eta_mutation, pm);
            polynomial_mutation(&mut rng, &mut c2, &bounds, s.eta_mutation, pm);
            children.push(c1);
            children.push(c2);
        }
        let cev = evaluate_all(problem, &children, s.jobs);
        count += children.len();
        // (μ + λ): fill the next population front by front, the last one by crowding
        let mut all_x = xs;
        all_x.extend(children);
        let mut all_ev = ev;
        all_ev.extend(cev);
        let e: Vec<Evaluation> = all_ev.iter().map(|r| r.0.clone()).collect();
        let mut keep = Vec::with_capacity(np);
        for f in non_dominated_sort(&e) {
            if keep.len() + f.len() <= np {
                keep.extend(f);
            } else {
                let c = crowding(&e, &f);
                let mut ord: Vec<usize> = (0..f.len()).collect();
                ord.sort_by(|&a, &b| c[b].total_cmp(&c[a]).then(f[a].cmp(&f[b])));
                for &w in ord.iter().take(np - keep.len()) {
                    keep.push(f[w]);
                }
            }
            if keep.len() >= np {
                break;
            }
        }
        keep.sort_unstable();
        xs = keep.iter().map(|&i| all_x[i].clone()).collect();
        let mut slots: Vec<Option<(Evaluation, P::Aux)>> = all_ev.into_iter().map(Some).collect();
        ev = keep
            .iter()
            .map(|&i| slots[i].take().expect("kept once"))
            .collect();
        on_generation(g, count);
    }
    let e: Vec<Evaluation> = ev.iter().map(|r| r.0.clone()).collect();
    let (rank, crowd) = rank_and_crowd(&e);
    let population: Vec<Member<P::Aux>> = xs
        .into_iter()
        .zip(ev)
        .enumerate()
        .map(|(i, (x, (eval, aux)))| Member {
            x,
            eval,
            aux,
            rank: rank[i],
            crowding: crowd[i],
        })
        .collect();
    let mut front: Vec<usize> = (0..population.len())
        .filter(|&i| population[i].rank == 0 && population[i].eval.feasible())
        .collect();
    front.sort_by(|&a, &b| population[a].eval.f[0].total_cmp(&population[b].eval.f[0]));
    Nsga2Result {
        population,
        front,
        evaluations: count,
    }
}
