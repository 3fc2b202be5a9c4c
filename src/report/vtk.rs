//! Granule snapshots as legacy VTK files, for ParaView or VisIt.
//!
//! [`write_granules_vtk`] writes one ASCII legacy VTK `POLYDATA` file per call: granule `i` is
//! point `i` at its centre `x_i = (x, y, z)` and vertex cell `i` (`1 i`), and carries three
//! point-data scalars:
//!
//! ```text
//! radius_i    the granule radius r_i (length units of the scene),
//! alpha_i     the granule's relative density (solid fraction), in [alpha_min, 1],
//! pressure_i  the granule's pressure p_i, in whatever units the caller passes (for
//!             instance the compaction law's dimensionless pressure).
//! ```
//!
//! To see spheres in ParaView: open the file, apply the *Glyph* filter with glyph type
//! *Sphere*, *Scale Array* `radius`, *Scale Factor* 2 (a unit sphere glyph has diameter 1, so
//! the scale `2 r_i` gives radius `r_i`), and colour by `alpha` or `pressure`. Numbers are
//! written as given, in full `f64` precision (`double` arrays).

use std::path::Path;

use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataSet, PolyDataPiece, Version, VertexNumbers, Vtk,
};

use crate::error::PowderError;

/// Writes the granules as an ASCII legacy VTK PolyData file at `path`.
///
/// One vertex per granule at `positions[i]`, with point-data scalar arrays `radius`, `alpha`
/// and `pressure` taken from the slices of the same names. All four slices must have the
/// same length; otherwise nothing is written and a [`PowderError::Output`] says which length
/// differs. A failure to write (or to create) the file is a [`PowderError::Output`] too.
pub fn write_granules_vtk(
    path: &Path,
    positions: &[[f64; 3]],
    radius: &[f64],
    alpha: &[f64],
    pressure: &[f64],
) -> Result<(), PowderError> {
    let fail = |message: String| PowderError::Output {
        path: path.to_path_buf(),
        message,
    };
    let n = positions.len();
    for (name, len) in [
        ("radius", radius.len()),
        ("alpha", alpha.len()),
        ("pressure", pressure.len()),
    ] {
        if len != n {
            return Err(fail(format!(
                "granule arrays differ in length: {n} positions but {len} {name} values"
            )));
        }
    }
    let num_cells = u32::try_from(n)
        .map_err(|_| fail(format!("{n} granules are too many for a legacy VTK file")))?;

    let points: Vec<f64> = positions.iter().flatten().copied().collect();
    let vertices: Vec<u32> = (0..num_cells).flat_map(|i| [1, i]).collect();
    let scalars =
        |name: &str, values: &[f64]| Attribute::scalars(name, 1).with_data(values.to_vec());
    let vtk = Vtk {
        version: Version::new_legacy(4, 2),
        title: String::from("rapier-powder granules"),
        byte_order: ByteOrder::BigEndian,
        file_path: None,
        data: DataSet::inline(PolyDataPiece {
            points: points.into(),
            verts: Some(VertexNumbers::Legacy {
                num_cells,
                vertices,
            }),
            data: Attributes {
                point: vec![
                    scalars("radius", radius),
                    scalars("alpha", alpha),
                    scalars("pressure", pressure),
                ],
                cell: Vec::new(),
            },
            ..Default::default()
        }),
    };
    vtk.export_ascii(path).map_err(|e| fail(e.to_string()))
}
