//! 200 instantiate/initialize/step/free cycles of the built libpgep.so do not grow the resident
//! set size (its own test binary, so no other test allocates meanwhile).

mod fmi_common;
use fmi_common::*;
use pgep::fmi2::vars::vr;

fn cycle(fmi: &Fmi, i: usize) {
    let fmu = Fmu::new(fmi, &format!("cycle{i}"));
    assert_eq!(fmu.set_int(vr::N, 1 + (i % 8) as i32), OK);
    fmu.init(Some(1e-3));
    assert_eq!(fmu.step(0.0, 1e-3), OK);
    let st = fmu.get_state();
    let b = fmu.serialize(st);
    let (s, st2) = fmu.deserialize(&b);
    assert_eq!(s, OK);
    fmu.free_state(st);
    fmu.free_state(st2);
    assert!(fmu.reals(&[vr::V])[0] > 0.0);
    assert_eq!(fmu.terminate(), OK);
}

#[test]
fn instantiate_free_cycles_do_not_grow_rss() {
    let fmi = Fmi::load();
    for i in 0..20 {
        cycle(&fmi, i); // warm-up: allocator pools, lazy pages
    }
    let before = rss_bytes();
    for i in 0..200 {
        cycle(&fmi, i);
    }
    let after = rss_bytes();
    let growth = after as i64 - before as i64;
    eprintln!("RSS before {before} B, after {after} B, growth {growth} B");
    // a leak of one instance per cycle (>= 10 kB each) would show as >= 2 MB
    assert!(
        growth < 512 * 1024,
        "RSS grew by {growth} bytes over 200 cycles"
    );
}
