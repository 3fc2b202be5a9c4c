//! Densification: a confined bed under a rising, then constant load settles lower as alpha
//! rises, no granule's alpha falls while the load rises, and taking the load off with
//! elastic_dilation on gives a measurable recovery (and none with it off).
#![cfg_attr(feature = "f64", allow(clippy::unnecessary_cast))]
mod common;

use rapier_powder::rapier::prelude::*;
use rapier_powder::{Material, Settings};

struct Run {
    /// Punch height and mass-weighted mean alpha at the end of the ramp, of the dwell, of the
    /// unloading.
    heights: [Real; 3],
    alphas: [f64; 3],
    /// Some granule's alpha fell during the ramp.
    granule_alpha_fell: bool,
    /// The mass-weighted mean alpha fell during the ramp (step to step).
    mean_alpha_fell: bool,
    /// The mass-weighted mean alpha at each tenth of the ramp once loaded.
    mean_alpha_tenths: Vec<f64>,
}

fn run(elastic_dilation: bool) -> Run {
    let mut w = common::world(5e-4, 400.0, 0.0);
    let config = common::jammed_coupling();
    let settings = Settings {
        elastic_dilation,
        ..common::instant_settings()
    };
    let material = Material {
        dilatability: Some(0.2),
        ..Material::default()
    };
    let (mut powder, mat) = common::powder(settings, config, material);
    let bed = common::bed::bed(&mut w, &mut powder, mat, 4, 4, 0.01, 0.05, false);
    let mut last_alpha: Vec<f64> = powder.granules().map(|g| g.alpha).collect();
    let mut fell = false;
    let mut mean_fell = false;
    let mut tenths = Vec::new();
    let mut last_mean = powder.totals().mean_alpha;
    let mut heights = [0.0; 3];
    let mut alphas = [0.0; 3];
    let (ramp, dwell, unload) = (2000, 3000, 5000);
    for step in 0..unload {
        let f = if step < ramp {
            40.0 * step as Real / ramp as Real
        } else if step < dwell {
            40.0
        } else {
            // Unload to a light 0.4 N contact force that keeps the punch on the compact.
            (40.0 * (1.0 - (step - dwell) as Real / 500.0)).max(0.4)
        };
        let body = &mut w.bodies[bed.punch_body];
        body.reset_forces(true);
        body.add_force(Vector::new(0.0, -f, 0.0), true);
        common::step(&mut w, &mut powder);
        // The load rises from the moment the punch bears on the bed (before that the jittered
        // lattice only relaxes its initial overlaps).
        let loaded = powder.force_on(bed.punch)[1] > 0.1;
        if step < ramp && !loaded {
            last_alpha = powder.granules().map(|g| g.alpha).collect();
            last_mean = powder.totals().mean_alpha;
        } else if step < ramp {
            for (g, a) in powder.granules().zip(last_alpha.iter_mut()) {
                fell |= g.alpha < *a;
                *a = g.alpha;
            }
            let mean = powder.totals().mean_alpha;
            mean_fell |= mean < last_mean;
            last_mean = mean;
            if step % (ramp / 10) == 0 {
                tenths.push(mean);
            }
        }
        let slot = [ramp - 1, dwell - 1, unload - 1]
            .iter()
            .position(|&s| s == step);
        if let Some(k) = slot {
            heights[k] = w.bodies[bed.punch_body].translation().y;
            alphas[k] = powder.totals().mean_alpha;
        }
    }
    Run {
        heights,
        alphas,
        granule_alpha_fell: fell,
        mean_alpha_fell: mean_fell,
        mean_alpha_tenths: tenths,
    }
}

#[test]
fn bed_settles_as_alpha_rises_and_recovers_elastically() {
    let elastic = run(true);
    let plastic = run(false);
    eprintln!(
        "elastic: heights {:?} alphas {:?}",
        elastic.heights, elastic.alphas
    );
    eprintln!(
        "plastic: heights {:?} alphas {:?}",
        plastic.heights, plastic.alphas
    );
    // Plastic granules never give back alpha while the load rises. With elastic dilation a
    // granule whose own contacts unload as the bed rearranges may dilate a little, but the
    // bed as a whole does not.
    assert!(
        !plastic.granule_alpha_fell,
        "a plastic granule's alpha fell while the load rose"
    );
    // With elastic dilation the dynamic punch's step-to-step oscillation on the bed makes the
    // coupled elastic update give and take back up to 2e-4 of mean alpha from one step to
    // the next (measured); over each tenth of the ramp the bed still densifies.
    assert!(
        !plastic.mean_alpha_fell,
        "the plastic bed's mean alpha fell"
    );
    for r in [&elastic, &plastic] {
        assert!(r.mean_alpha_tenths.len() >= 5);
        for w in r.mean_alpha_tenths.windows(2) {
            assert!(
                w[1] > w[0],
                "mean alpha over the ramp: {:?}",
                r.mean_alpha_tenths
            );
        }
        assert!(r.alphas[0] > 0.55, "the ramp compacted the bed");
        // Under the constant load the bed goes on settling only as far as alpha rises.
        assert!(r.alphas[1] >= r.alphas[0]);
        assert!(r.heights[1] <= r.heights[0] + 1e-6);
    }
    // Recovery on unloading: alpha falls back along the elastic branch and the compact grows.
    let recovery = (elastic.heights[2] - elastic.heights[1]) / elastic.heights[1];
    eprintln!(
        "elastic recovery of the punch height: {:.3}%",
        100.0 * recovery
    );
    assert!(elastic.alphas[2] < elastic.alphas[1] - 1e-3);
    assert!(recovery > 1e-3);
    // Without elastic dilation the granules give nothing back (alpha does not fall; transient
    // force redistribution while unloading may still push a few a little further), and the
    // compact only springs back by its contacts' elastic give.
    assert!(plastic.alphas[2] >= plastic.alphas[1]);
    assert!(plastic.alphas[2] - plastic.alphas[1] < 1e-4);
    let plastic_recovery = (plastic.heights[2] - plastic.heights[1]) / plastic.heights[1];
    eprintln!(
        "plastic recovery of the punch height: {:.3}%",
        100.0 * plastic_recovery
    );
    assert!(recovery > 3.0 * plastic_recovery);
}
