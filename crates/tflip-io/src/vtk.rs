//! VTK XML: particles as an UnstructuredGrid of vertices (`.vtu`, read by ParaView, VTK and
//! meshio) and grid fields as ImageData cell data (`.vti`). Arrays are base64 binary,
//! compressed with zlib by default (the one compressor VTK, ParaView and meshio all read),
//! in f32 by default or f64 for exact output ([`Encoding`]). Every file is written
//! atomically ([`crate::atomic`]).
use crate::atomic::write_atomic;
use std::path::Path;
use tflip_grid::{CellClass, CellClasses, TensorField};
use tflip_sim::particles::Particles;
use vtkio::model::*;
use vtkio::xml::Compressor;

/// Floating-point width of the written arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    F32,
    F64,
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "f32" => Ok(Precision::F32),
            "f64" => Ok(Precision::F64),
            o => Err(format!("expected f32 or f64, got '{o}'")),
        }
    }
}

/// Compression of the binary arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compression {
    None,
    Zlib,
    Lz4,
}

impl std::str::FromStr for Compression {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Compression::None),
            "zlib" => Ok(Compression::Zlib),
            "lz4" => Ok(Compression::Lz4),
            o => Err(format!("expected none, zlib or lz4, got '{o}'")),
        }
    }
}

/// How arrays are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Encoding {
    pub precision: Precision,
    pub compression: Compression,
}

impl Default for Encoding {
    fn default() -> Self {
        Encoding { precision: Precision::F32, compression: Compression::Zlib }
    }
}

impl Encoding {
    fn buffer(&self, v: Vec<f64>) -> IOBuffer {
        match self.precision {
            Precision::F64 => v.into(),
            Precision::F32 => v.into_iter().map(|x| x as f32).collect::<Vec<f32>>().into(),
        }
    }
    /// Serialise `data` and write it to `path` atomically; returns the bytes written.
    fn write(&self, path: &Path, data: DataSet) -> Result<u64, String> {
        let vtk = Vtk { version: Version::new(), byte_order: ByteOrder::LittleEndian, title: String::new(), file_path: None, data };
        // zlib level 2 (zlib-rs backend, Cargo.toml): the size of level 6 on tflip's arrays
        // (0.78 MB per 30³ frame) in 60 % of its time; LZ4's level is ignored by vtkio.
        let (c, level) = match self.compression {
            Compression::None => (Compressor::None, 0),
            Compression::Zlib => (Compressor::ZLib, 2),
            Compression::Lz4 => (Compressor::LZ4, 1),
        };
        let xml = vtk.try_into_xml_format(c, level).map_err(|e| format!("{}: {e}", path.display()))?;
        let text = xml.to_string();
        write_atomic(path, text.as_bytes())?;
        Ok(text.len() as u64)
    }
}

/// Particles with the point array `velocity` (3 components, m/s); returns the bytes written.
/// (Speed is |velocity|, which ParaView colours by directly.)
pub fn write_particles(path: &Path, p: &Particles, enc: Encoding) -> Result<u64, String> {
    let n = p.len();
    let points = enc.buffer(p.x.iter().flatten().copied().collect());
    let vel = enc.buffer(p.v.iter().flatten().copied().collect());
    let piece = UnstructuredGridPiece {
        points,
        cells: Cells {
            cell_verts: VertexNumbers::XML { connectivity: (0..n as u64).collect(), offsets: (1..=n as u64).collect() },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes { point: vec![Attribute::vectors("velocity").with_data(vel)], cell: vec![] },
    };
    enc.write(path, DataSet::inline(piece))
}

fn image(d: tflip_grid::GridDims, cell: Vec<Attribute>) -> DataSet {
    let ext = Extent::Ranges([0..=d.nx as i32, 0..=d.ny as i32, 0..=d.nz as i32]);
    DataSet::ImageData {
        extent: ext.clone(),
        origin: [0.0; 3],
        spacing: [d.h as f32; 3],
        meta: None,
        pieces: vec![Piece::Inline(Box::new(ImageDataPiece { extent: ext, data: Attributes { point: vec![], cell } }))],
    }
}

/// Grid cell data of one frame: `cell_class` (0 fluid, 1 empty, 2 solid, as bytes),
/// `pressure` (Pa) and `divergence` (1/s, 0 outside fluid), x fastest; returns the bytes
/// written.
pub fn write_grid(path: &Path, classes: &CellClasses, pressure: &[f64], divergence: &[f64], enc: Encoding) -> Result<u64, String> {
    let class: Vec<u8> = classes
        .classes
        .iter()
        .map(|c| match c {
            CellClass::Fluid => 0,
            CellClass::Empty => 1,
            CellClass::Solid => 2,
        })
        .collect();
    let cell = vec![
        Attribute::scalars("cell_class", 1).with_data(class),
        Attribute::scalars("pressure", 1).with_data(enc.buffer(pressure.to_vec())),
        Attribute::scalars("divergence", 1).with_data(enc.buffer(divergence.to_vec())),
    ];
    enc.write(path, image(classes.dims, cell))
}

/// The static tensor field as cell data `tensor` (9 components, row-major), written once per
/// run; returns the bytes written.
pub fn write_tensors(path: &Path, tensors: &TensorField, enc: Encoding) -> Result<u64, String> {
    let t9: Vec<f64> = tensors
        .tensors
        .iter()
        .flat_map(|t| {
            let m = *t.matrix();
            (0..9).map(move |i| m[(i / 3, i % 3)])
        })
        .collect();
    enc.write(path, image(tensors.dims, vec![Attribute::tensors("tensor").with_data(enc.buffer(t9))]))
}
