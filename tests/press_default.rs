//! `PressConfig::default()` is the default scene: `assets/punch_press.ron` read back gives
//! exactly the same configuration, field for field.

use rapier_powder::PowderError;
use rapier_powder::press::PressConfig;

#[test]
fn the_default_configuration_is_the_default_scene_file() -> Result<(), rapier_powder::PowderError> {
    let file = PressConfig::from_ron_file(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/punch_press.ron"
    ))?;
    assert_eq!(file, PressConfig::default());
    Ok(())
}

/// `with_granule_count` keeps the die's aspect ratio, the granule sizes, the excluded layer and
/// the strain rate: eight times the granules in a die twice as wide and twice as tall, the
/// punch twice as fast.
#[test]
fn a_scene_scaled_to_another_granule_count_keeps_its_shape() {
    use rapier_powder::press::Loading;
    let base = PressConfig {
        compression: rapier_powder::press::CompressionConfig {
            loading: Loading::Displacement {
                speed_mm_per_s: 30.0,
            },
            ..PressConfig::default().compression
        },
        ..PressConfig::default()
    };
    let n = base.granules.count;
    let big = base.clone().with_granule_count(8 * n);
    assert_eq!(big.granules.count, 8 * n);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
    assert!(close(
        big.die.bore_diameter_mm,
        2.0 * base.die.bore_diameter_mm
    ));
    assert!(close(big.die.height_mm, 2.0 * base.die.height_mm));
    assert!(close(big.die.feed_frame_mm, 2.0 * base.die.feed_frame_mm));
    assert_eq!(big.granules.mean_radius_mm, base.granules.mean_radius_mm);
    // The excluded layer is a granule-scale length: the same in radii and in mm.
    assert_eq!(big.die.excluded_layer_radii, base.die.excluded_layer_radii);
    assert_eq!(
        big.compression.loading,
        Loading::Displacement {
            speed_mm_per_s: 60.0
        }
    );
    assert!(big.validate().is_ok());
    // The default scene's strain-rate loading is size free.
    let strain = PressConfig::default().with_granule_count(8 * n);
    assert_eq!(
        strain.compression.loading,
        PressConfig::default().compression.loading
    );
    // A count of 0 changes nothing else, and validation names it.
    let zero = base.clone().with_granule_count(0);
    assert_eq!(zero.die, base.die);
    let e = zero.validate().unwrap_err().to_string();
    assert!(e.contains("granules.count"), "{e}");
}

/// `scaled_to` refuses a count its scene cannot scale to with the fewest count it can, and
/// that count is valid while the one below it is not; a valid count scales as
/// `with_granule_count` does.
#[test]
fn scaled_to_names_the_fewest_granules() {
    let base = PressConfig::default();
    for count in [0, 3, 30] {
        let e = base.scaled_to(count).unwrap_err();
        let text = e.to_string();
        assert!(text.starts_with("granules.count"), "{text}");
        let PowderError::OutOfRange { allowed, .. } = &e else {
            panic!("{e:?}");
        };
        let fewest: usize = allowed
            .strip_prefix('[')
            .and_then(|a| a.split(',').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no fewest count in {allowed}"));
        assert!(fewest > 30 && fewest < base.granules.count, "{allowed}");
        assert!(base.scaled_to(fewest).is_ok());
        assert!(base.scaled_to(fewest - 1).is_err());
    }
    let scaled = base.scaled_to(500).unwrap();
    assert_eq!(scaled.die, base.clone().with_granule_count(500).die);
    assert!(base.scaled_to(2_000_000).is_err());
}
