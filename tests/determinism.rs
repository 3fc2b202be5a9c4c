//! Determinism: identical runs give identical per-granule results, serial and parallel.
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use rapier_powder::rapier::prelude::*;
use rapier_powder::{CouplingConfig, Material, Settings};

fn run(parallel: bool) -> Vec<(f64, f64, f64)> {
    let mut w = common::world(5e-4, 400.0, 9.81);
    let config = CouplingConfig {
        stiffness_scale: 1e-4,
        parallel_threshold: if parallel { 0 } else { usize::MAX },
        ..CouplingConfig::default()
    };
    let settings = Settings::from_fix_command(
        "fix p all powder/update use_hardening yes elastic_dilation yes",
    )
    .unwrap();
    let (mut powder, mat) = common::powder(settings, config, Material::default());
    let bed = common::bed::bed(&mut w, &mut powder, mat, 4, 3, 0.01, 0.05, false);
    for step in 0..800 {
        let f = 40.0 * (step as Real / 500.0).min(1.0);
        w.bodies[bed.punch_body].reset_forces(true);
        w.bodies[bed.punch_body].add_force(Vector::new(0.0, -f, 0.0), true);
        common::step(&mut w, &mut powder);
    }
    powder
        .granules()
        .map(|g| (g.alpha, g.pressure.max, g.radius))
        .collect()
}

#[test]
fn identical_runs_serial_and_parallel() {
    let a = run(false);
    let b = run(false);
    let c = run(true);
    assert!(a.iter().any(|g| g.0 > 0.5), "something compacted");
    assert_eq!(a, b, "two serial runs differ");
    assert_eq!(a, c, "serial and parallel runs differ");
}
