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

/// Particles read back from a [`write_particles`] file (positions and velocities, f64
/// whatever the file's precision).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleFrame {
    pub x: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
}

/// One cell array of an ImageData file written by [`write_grid`] or [`write_tensors`]:
/// the grid's cell counts and spacing, and `components` values per cell, x fastest.
#[derive(Clone, Debug, PartialEq)]
pub struct CellArray {
    pub dims: [usize; 3],
    pub h: f64,
    pub components: usize,
    pub data: Vec<f64>,
}

fn import(path: &Path) -> Result<DataSet, String> {
    let mut vtk = Vtk::import(path).map_err(|e| format!("{}: {e}", path.display()))?;
    vtk.load_all_pieces().map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(vtk.data)
}

fn triples(path: &Path, what: &str, b: &IOBuffer) -> Result<Vec<[f64; 3]>, String> {
    let v: Vec<f64> = b.cast_into().ok_or_else(|| format!("{}: {what} is not numeric", path.display()))?;
    if !v.len().is_multiple_of(3) {
        return Err(format!("{}: {what} has {} values, not a multiple of 3", path.display(), v.len()));
    }
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Read a particle file written by [`write_particles`] (points and the `velocity` array).
pub fn read_particles(path: &Path) -> Result<ParticleFrame, String> {
    let DataSet::UnstructuredGrid { pieces, .. } = import(path)? else {
        return Err(format!("{}: not an UnstructuredGrid", path.display()));
    };
    let mut out = ParticleFrame::default();
    for piece in pieces {
        let Piece::Inline(p) = piece else {
            return Err(format!("{}: a piece was not loaded", path.display()));
        };
        let x = triples(path, "points", &p.points)?;
        let vel = p.data.point.iter().find_map(|a| match a {
            Attribute::DataArray(d) if d.name == "velocity" => Some(&d.data),
            _ => None,
        });
        let v = triples(path, "velocity", vel.ok_or_else(|| format!("{}: no point array 'velocity'", path.display()))?)?;
        if v.len() != x.len() {
            return Err(format!("{}: {} points but {} velocities", path.display(), x.len(), v.len()));
        }
        out.x.extend(x);
        out.v.extend(v);
    }
    Ok(out)
}

/// Read the cell array `name` of an ImageData file written by [`write_grid`] or
/// [`write_tensors`].
pub fn read_cell_array(path: &Path, name: &str) -> Result<CellArray, String> {
    let DataSet::ImageData { extent, spacing, pieces, .. } = import(path)? else {
        return Err(format!("{}: not an ImageData", path.display()));
    };
    let Extent::Ranges(r) = extent else {
        return Err(format!("{}: extent is not given as ranges", path.display()));
    };
    let dims = [0, 1, 2].map(|a| (r[a].end() - r[a].start()).max(0) as usize);
    if spacing[0] != spacing[1] || spacing[1] != spacing[2] || spacing[0].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(format!("{}: spacing {spacing:?} is not one positive cell size", path.display()));
    }
    let [Piece::Inline(p)] = pieces.as_slice() else {
        return Err(format!("{}: expected one loaded piece", path.display()));
    };
    let (comps, data) = p
        .data
        .cell
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == name => Some((d.elem.num_comp(), &d.data)),
            _ => None,
        })
        .ok_or_else(|| format!("{}: no cell array '{name}'", path.display()))?;
    let data: Vec<f64> = data.cast_into().ok_or_else(|| format!("{}: '{name}' is not numeric", path.display()))?;
    let cells = dims.iter().product::<usize>();
    if data.len() != cells * comps as usize {
        return Err(format!("{}: '{name}' has {} values for {cells} cells × {comps}", path.display(), data.len()));
    }
    Ok(CellArray { dims, h: spacing[0] as f64, components: comps as usize, data })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tflip_grid::{GridDims, Tensor};

    fn encodings() -> Vec<Encoding> {
        let mut e = vec![];
        for precision in [Precision::F32, Precision::F64] {
            for compression in [Compression::None, Compression::Zlib, Compression::Lz4] {
                e.push(Encoding { precision, compression });
            }
        }
        e
    }

    #[test]
    fn particles_read_back_as_written() {
        let dir = std::env::temp_dir().join(format!("tflip-vtk-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut p = Particles::default();
        for i in 0..37 {
            let f = i as f64;
            p.x.push([0.1 * f, 1.0 + 0.3 * f, 2.0 - 0.01 * f]);
            p.v.push([f.sin(), -f, 0.5 * f]);
        }
        for enc in encodings() {
            let path = dir.join("p.vtu");
            write_particles(&path, &p, enc).unwrap();
            let back = read_particles(&path).unwrap();
            let round = |a: &[[f64; 3]]| -> Vec<[f64; 3]> {
                a.iter().map(|v| v.map(|c| if enc.precision == Precision::F32 { c as f32 as f64 } else { c })).collect()
            };
            assert_eq!(back.x, round(&p.x), "{enc:?}");
            assert_eq!(back.v, round(&p.v), "{enc:?}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn cell_arrays_read_back_as_written() {
        let dir = std::env::temp_dir().join(format!("tflip-vti-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let d = GridDims::new([3, 4, 5], 0.25);
        let t = TensorField::from_fn(d, |c| Tensor::isotropic(1.0 + (c[0] + 3 * c[1] + 12 * c[2]) as f64).unwrap());
        let path = dir.join("t.vti");
        write_tensors(&path, &t, Encoding { precision: Precision::F64, compression: Compression::Zlib }).unwrap();
        let back = read_cell_array(&path, "tensor").unwrap();
        assert_eq!((back.dims, back.h, back.components), ([3, 4, 5], 0.25, 9));
        for (c, m) in t.tensors.iter().enumerate() {
            let m = m.matrix();
            assert_eq!(back.data[9 * c..9 * c + 9], (0..9).map(|i| m[(i / 3, i % 3)]).collect::<Vec<_>>()[..]);
        }
        assert!(read_cell_array(&path, "pressure").unwrap_err().contains("no cell array 'pressure'"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
