//! The command line and the small scene it derives from `--config`.

use std::path::PathBuf;

use clap::Parser;
use rapier_powder::press::PressConfig;

/// Run the punch press across its numerical knobs and compare every run with a reference.
#[derive(Parser, Debug)]
#[command(version, about)]
pub struct Args {
    /// The scene (RON) the small scene is derived from.
    #[arg(long, default_value = "assets/punch_press.ron")]
    pub config: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/tradeoff")]
    pub out: PathBuf,
    /// Runs of each variant; the wall time column is their median.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Run only these variants (comma-separated names; the reference always runs).
    #[arg(long, value_delimiter = ',')]
    pub only: Option<Vec<String>>,
    /// A cheaper scene for a fast check: 150 granules, 3.5 mm bore, 10 mm die, 120 MPa.
    #[arg(long)]
    pub quick: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Instead of the study: the reference's own convergence over this many fills (seeds
    /// `granules.seed` onwards), `reference` and each `--against` variant on each, two presses
    /// at a time; writes `reference_fills.csv` and `reference_fills.md`.
    #[arg(long)]
    pub fills: Option<usize>,
    /// With `--fills`: the variants compared with `reference` on every fill (comma-separated).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "reference_half,reference_dt_half"
    )]
    pub against: Vec<String>,
    /// Instead of the study: draw `error_vs_time.png` again in this folder (a study's `--out`)
    /// from its `table.csv`, and `curves.png` from its `curves.csv` if there (give the study's
    /// `--config` and `--quick`: their target pressure sets the curves' clip).
    #[arg(long, value_name = "DIR")]
    pub redraw: Option<PathBuf>,
}

/// The small scene the study runs on.
pub fn scene(args: &Args) -> Result<PressConfig, Box<dyn std::error::Error>> {
    let mut c = PressConfig::from_ron_file(&args.config)?;
    // The compaction curve is the study's subject: bonds off (docs/tablet.md).
    c.material.bond_strength_pa = None;
    if args.quick {
        c.granules.count = 150;
        c.die.bore_diameter_mm = 3.5;
        c.die.height_mm = 10.0;
        c.die.feed_frame_mm = 0.0;
        c.compression.target_pressure_mpa = 120.0;
    } else {
        c.granules.count = 300;
        c.die.bore_diameter_mm = 5.0;
        c.die.height_mm = 12.0;
        c.die.feed_frame_mm = 0.0;
        c.compression.target_pressure_mpa = 250.0;
    }
    c.compression.target_relative_density = 0.93;
    c.phases.dwell = true;
    c.phases.dwell_steps = 200;
    c.phases.unloading = false;
    c.phases.ejection = false;
    if !c.compression.loading.is_kinematic() {
        return Err(format!(
            "{}: the study needs a kinematic punch (compression.loading: displacement(...) or \
             strain_rate(...))",
            args.config.display()
        )
        .into());
    }
    c.validate()?;
    Ok(c)
}
