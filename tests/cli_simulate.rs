//! `pgep simulate --census` (issue 12): what sets the accurate integrator's steps, printed from
//! the error census; the trajectory and the metrics are those of the run without it.

use std::process::Command;

fn pgep(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_pgep"))
        .args(args)
        .output()
        .expect("run pgep");
    assert!(out.status.success(), "{out:?}");
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// The lines after the first line of a `simulate` report (the first holds the wall time).
fn without_timing(text: &str) -> Vec<&str> {
    text.lines().skip(1).collect()
}

/// On the paper set's MD stage and the first 10 ms of the transition, the planets' elastic
/// rates set the steps (spec §1: the top modes are the planets' on their two meshes); the
/// census counts every trial step once, and switching it on changes no metric.
#[test]
fn census_names_the_planets_elastic_rates_and_changes_nothing() {
    let run = ["simulate", "--set", "sim_end_s=0.21"];
    let with = pgep(&[&run[..], &["--census"]].concat());
    let without = pgep(&run);
    let census: Vec<&str> = without_timing(&with)
        .into_iter()
        .take_while(|l| !l.starts_with("metrics"))
        .collect();
    assert!(census[0].starts_with("what sets the step"), "{with}");
    let shares: Vec<(String, f64)> = census[1..]
        .iter()
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            let pct = w.iter().position(|&x| x == "%").expect("a share");
            (
                w[..pct - 1].join(" "),
                w[pct - 1].parse().expect("a number"),
            )
        })
        .collect();
    let planets: f64 = shares
        .iter()
        .filter(|(n, _)| n.starts_with("d/dt e_p"))
        .map(|(_, s)| s)
        .sum();
    assert!(planets > 90.0, "{shares:?}");
    assert!(shares.iter().map(|(_, s)| s).sum::<f64>() <= 100.05);
    // the same metrics with and without the census
    let metrics = |t: &str| {
        t.lines()
            .skip_while(|l| !l.starts_with("metrics"))
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    assert_eq!(metrics(&with), metrics(&without));
    assert!(metrics(&with).len() > 10);
}

/// The fixed-step integrators have no error estimate: the census says so and names the step.
#[test]
fn census_of_a_fixed_step_run_names_the_step() {
    let text = pgep(&[
        "simulate",
        "--census",
        "--set",
        "integrator=vehicle",
        "--set",
        "sim_end_s=0.05",
    ]);
    assert!(
        text.contains("what sets the step: the fixed step") && text.contains("vehicle integrator"),
        "{text}"
    );
}
