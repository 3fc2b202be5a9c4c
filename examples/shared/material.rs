//! `--material FILE.ron`, shared by the examples that press a scene (`punch_press`,
//! `tabletability`, `granule_count`): the scene's material replaced by a material file, such
//! as the `material.ron` that `calibrate` writes.

use std::path::{Path, PathBuf};

use rapier_powder::Material;
use rapier_powder::press::PressConfig;
use serde::Serialize;

/// A material read from a file, and what its header says of where it came from.
#[derive(Debug, Clone, Serialize)]
pub struct MaterialSource {
    /// The file read.
    pub file: PathBuf,
    /// The scene `calibrate` fitted it on (its header's `on SCENE`), if the header says.
    pub fitted_on: Option<String>,
    /// The header's comment lines (`// ...`) at the top of the file, joined.
    pub header: String,
}

impl MaterialSource {
    /// `FILE (fitted on SCENE)`, or the file alone when its header names no scene.
    pub fn describe(&self) -> String {
        match &self.fitted_on {
            Some(scene) => format!("{} (fitted on {scene})", self.file.display()),
            None => self.file.display().to_string(),
        }
    }

    /// Says on stderr which material a study presses, and warns when it was fitted on
    /// another scene than `scene` (the studies' progress goes to stderr too).
    pub fn announce(&self, scene: &Path) {
        eprintln!("material {}", self.describe());
        if let Some(warning) = self.scene_warning(scene) {
            eprintln!("warning: {warning}");
        }
    }

    /// A warning when the material was fitted on another scene than `scene`: the scenes
    /// need not read one material alike (docs/calibration.md, "How far a calibration carries
    /// over to the default scene").
    pub fn scene_warning(&self, scene: &Path) -> Option<String> {
        let fitted = self.fitted_on.as_deref()?;
        let same = Path::new(fitted) == scene
            || std::fs::canonicalize(fitted).ok() == std::fs::canonicalize(scene).ok();
        (!same).then(|| {
            format!(
                "{} was fitted on {fitted}, pressed here on {}: the two scenes need not read one \
                 material alike (docs/calibration.md, \"How far a calibration carries over to \
                 the default scene\")",
                self.file.display(),
                scene.display()
            )
        })
    }
}

/// Replaces `config`'s material with the one in `file` (validated as the scene is) and returns
/// where it came from; a file that cannot be read or is refused leaves `config` unchanged.
pub fn apply_material(
    config: &mut PressConfig,
    file: &Path,
) -> Result<MaterialSource, Box<dyn std::error::Error>> {
    let material = Material::from_ron_file(file)?;
    let text = std::fs::read_to_string(file)?;
    let header: Vec<&str> = text
        .lines()
        .map(str::trim)
        .take_while(|l| l.starts_with("//"))
        .map(|l| l.trim_start_matches('/').trim())
        .collect();
    let header = header.join(" ");
    // Validated on a copy: a refused file leaves the scene as it was.
    let mut with = config.clone();
    with.material = material;
    with.validate()
        .map_err(|e| format!("--material {}: {e}", file.display()))?;
    *config = with;
    Ok(MaterialSource {
        file: file.to_path_buf(),
        fitted_on: fitted_on(&header),
        header,
    })
}

/// The scene in a `calibrate` header: the word after "` on `" in "Fitted by ... to CSV on
/// SCENE (...".
fn fitted_on(header: &str) -> Option<String> {
    let rest = header.strip_prefix("Fitted by")?;
    let after = &rest[rest.find(" on ")? + 4..];
    after.split_whitespace().next().map(str::to_string)
}
