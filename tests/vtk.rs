//! Granule snapshots as legacy VTK: three granules written, read back with vtkio, points and
//! the `radius`, `alpha`, `pressure` arrays intact; mismatched lengths are refused.
#![cfg(feature = "report")]

use std::path::PathBuf;

use rapier_powder::error::PowderError;
use rapier_powder::report::vtk::write_granules_vtk;
use vtkio::model::{Attribute, DataSet, Piece, VertexNumbers, Vtk};

/// A fresh directory under the system temp dir, unique to this process and `tag`.
fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let dir = std::env::temp_dir().join(format!(
        "rapier-powder-vtk-{tag}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

#[test]
fn three_granules_round_trip() {
    let dir = temp_dir("round-trip");
    let path = dir.join("granules.vtk");
    let positions = [[0.0, 0.0, 0.0], [1.5, -2.25, 3.0], [0.1, 0.2, 1e-3]];
    let radius = [0.5, 0.25, 0.125];
    let alpha = [0.6, 0.75, 0.9];
    let pressure = [0.0, 1.25, -0.5];
    write_granules_vtk(&path, &positions, &radius, &alpha, &pressure).expect("write");

    let text = std::fs::read_to_string(&path).expect("read text");
    assert!(text.starts_with("# vtk DataFile Version"), "{text}");
    assert!(text.contains("ASCII"), "{text}");
    assert!(text.contains("DATASET POLYDATA"), "{text}");
    assert!(text.contains("POINTS 3"), "{text}");
    assert!(text.contains("VERTICES 3 6"), "{text}");
    assert!(text.contains("POINT_DATA 3"), "{text}");
    for name in ["radius", "alpha", "pressure"] {
        assert!(text.contains(&format!("SCALARS {name}")), "{text}");
    }

    let vtk = Vtk::import(&path).expect("vtkio reads the file back");
    let DataSet::PolyData { pieces, .. } = vtk.data else {
        panic!("not poly data: {:?}", vtk.data);
    };
    assert_eq!(pieces.len(), 1);
    let Piece::Inline(piece) = pieces.into_iter().next().unwrap() else {
        panic!("piece not inline");
    };
    assert_eq!(piece.num_points(), 3);
    let points: Vec<f64> = piece.points.cast_into().expect("points");
    let expected: Vec<f64> = positions.iter().flatten().copied().collect();
    assert_eq!(points, expected);

    match piece.verts {
        Some(VertexNumbers::Legacy {
            num_cells,
            vertices,
        }) => {
            assert_eq!(num_cells, 3);
            assert_eq!(vertices, vec![1, 0, 1, 1, 1, 2]);
        }
        other => panic!("vertices: {other:?}"),
    }

    let arrays: Vec<(String, Vec<f64>)> = piece
        .data
        .point
        .into_iter()
        .map(|attribute| match attribute {
            Attribute::DataArray(array) => {
                (array.name, array.data.cast_into().expect("f64 values"))
            }
            other => panic!("unexpected attribute {other:?}"),
        })
        .collect();
    assert_eq!(
        arrays,
        vec![
            ("radius".to_string(), radius.to_vec()),
            ("alpha".to_string(), alpha.to_vec()),
            ("pressure".to_string(), pressure.to_vec()),
        ]
    );

    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn mismatched_lengths_are_an_output_error() {
    let dir = temp_dir("mismatch");
    let path = dir.join("bad.vtk");
    let positions = [[0.0; 3], [1.0; 3]];
    let err = write_granules_vtk(&path, &positions, &[1.0, 1.0], &[0.5], &[0.0, 0.0])
        .expect_err("lengths differ");
    match &err {
        PowderError::Output { path: p, message } => {
            assert_eq!(p, &path);
            assert!(message.contains("alpha"), "{message}");
            assert!(message.contains('2') && message.contains('1'), "{message}");
        }
        other => panic!("wrong error {other:?}"),
    }
    assert!(!path.exists(), "nothing is written on a length mismatch");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unwritable_path_is_an_output_error() {
    let dir = temp_dir("unwritable");
    let path = dir.join("no-such-dir").join("granules.vtk");
    let err = write_granules_vtk(&path, &[[0.0; 3]], &[1.0], &[0.5], &[0.0])
        .expect_err("directory is missing");
    assert!(
        matches!(&err, PowderError::Output { path: p, .. } if p == &path),
        "{err:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
