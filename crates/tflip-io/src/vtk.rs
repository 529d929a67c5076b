//! VTK XML: particles as an UnstructuredGrid of vertices (`.vtu`, read by ParaView, VTK and
//! meshio) and grid fields as ImageData cell data (`.vti`).
use std::path::Path;
use tflip_grid::{CellClass, CellClasses, TensorField};
use tflip_sim::particles::Particles;
use vtkio::model::*;

fn vtk(data: DataSet) -> Vtk {
    Vtk { version: Version::new(), byte_order: ByteOrder::LittleEndian, title: String::new(), file_path: None, data }
}

/// Particles with point arrays `velocity` (3 components, m/s) and `speed` (m/s).
pub fn write_particles(path: &Path, p: &Particles) -> Result<(), String> {
    let n = p.len();
    let points: Vec<f64> = p.x.iter().flatten().copied().collect();
    let vel: Vec<f64> = p.v.iter().flatten().copied().collect();
    let speed: Vec<f64> = p.v.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()).collect();
    let piece = UnstructuredGridPiece {
        points: points.into(),
        cells: Cells {
            cell_verts: VertexNumbers::XML { connectivity: (0..n as u64).collect(), offsets: (1..=n as u64).collect() },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes {
            point: vec![Attribute::vectors("velocity").with_data(vel), Attribute::scalars("speed", 1).with_data(speed)],
            cell: vec![],
        },
    };
    vtk(DataSet::inline(piece)).export(path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Grid cell data: `cell_class` (0 fluid, 1 empty, 2 solid), `pressure` (Pa), `divergence`
/// (1/s, 0 outside fluid) and `tensor` (9 components, row-major), x fastest.
pub fn write_grid(
    path: &Path,
    classes: &CellClasses,
    pressure: &[f64],
    divergence: &[f64],
    tensors: &TensorField,
) -> Result<(), String> {
    let d = classes.dims;
    let class: Vec<f64> = classes
        .classes
        .iter()
        .map(|c| match c {
            CellClass::Fluid => 0.0,
            CellClass::Empty => 1.0,
            CellClass::Solid => 2.0,
        })
        .collect();
    let t9: Vec<f64> = tensors.tensors.iter().flat_map(|t| { let m = *t.matrix(); (0..9).map(move |i| m[(i / 3, i % 3)]) }).collect();
    let ext = Extent::Ranges([0..=d.nx as i32, 0..=d.ny as i32, 0..=d.nz as i32]);
    let data = Attributes {
        point: vec![],
        cell: vec![
            Attribute::scalars("cell_class", 1).with_data(class),
            Attribute::scalars("pressure", 1).with_data(pressure.to_vec()),
            Attribute::scalars("divergence", 1).with_data(divergence.to_vec()),
            Attribute::tensors("tensor").with_data(t9),
        ],
    };
    vtk(DataSet::ImageData {
        extent: ext.clone(),
        origin: [0.0; 3],
        spacing: [d.h as f32; 3],
        meta: None,
        pieces: vec![Piece::Inline(Box::new(ImageDataPiece { extent: ext, data }))],
    })
    .export(path)
    .map_err(|e| format!("{}: {e}", path.display()))
}
