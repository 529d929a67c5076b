//! VTK XML: particles as an UnstructuredGrid of vertices (`.vtu`, read by ParaView, VTK and
//! meshio) and grid fields as ImageData cell data (`.vti`). Arrays are binary, by default
//! raw appended after the XML header ([`crate::appended`], the format of VTK's own writers)
//! and compressed with LZMA, in f32 by default or f64 for exact output ([`Encoding`]);
//! `--vtk-format base64` writes them inline as base64 through vtkio instead (a third larger,
//! but the file is valid XML, for tools that parse it as such). What a file holds is built
//! once (`Content`) and serialised by either writer. Every file is written atomically
//! ([`crate::atomic`]).
use crate::appended;
use crate::atomic::write_atomic;
use crate::IoError;
use std::path::Path;
use tflip_grid::{CellClass, CellClasses, GridDims, TensorField};
use tflip_sim::particles::Particles;
use vtkio::model::*;
use vtkio::xml::Compressor;

/// An output option's one spelling: `name()` and `FromStr` read the same table.
macro_rules! spelled {
    ($(#[$doc:meta])* $t:ident { $($(#[$vdoc:meta])* $v:ident = $s:literal),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum $t {
            $($(#[$vdoc])* $v),+
        }
        impl $t {
            const SPELLINGS: &'static [($t, &'static str)] = &[$(($t::$v, $s)),+];
            pub fn name(self) -> &'static str {
                Self::SPELLINGS.iter().find(|(v, _)| *v == self).map(|(_, s)| *s).expect("every variant is spelled")
            }
        }
        impl std::str::FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                Self::SPELLINGS.iter().find(|(_, n)| *n == s).map(|(v, _)| *v).ok_or_else(|| {
                    let names: Vec<&str> = Self::SPELLINGS.iter().map(|(_, n)| *n).collect();
                    let (last, rest) = names.split_last().expect("a spelled enum has variants");
                    format!("expected {} or {last}, got '{s}'", rest.join(", "))
                })
            }
        }
    };
}

spelled! {
    /// Floating-point width of the written arrays.
    Precision { F32 = "f32", F64 = "f64" }
}

spelled! {
    /// Compression of the binary arrays. VTK and ParaView read all four; meshio reads all but
    /// LZ4.
    Compression { None = "none", Zlib = "zlib", Lz4 = "lz4", Lzma = "lzma" }
}

spelled! {
    /// Where the binary arrays go.
    Format {
        /// Raw bytes appended after the XML header (VTK's `appended` + `raw`).
        Raw = "raw",
        /// Base64 inside each `DataArray` (vtkio's writer; valid XML, a third larger).
        Base64 = "base64",
    }
}

/// How arrays are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Encoding {
    pub precision: Precision,
    pub compression: Compression,
    pub format: Format,
}

impl Default for Encoding {
    fn default() -> Self {
        Encoding { precision: Precision::F32, compression: Compression::Lzma, format: Format::Raw }
    }
}

/// The values of one array.
pub(crate) enum Values {
    /// Written at the encoding's precision.
    Real(Vec<f64>),
    Bytes(Vec<u8>),
    /// Cell indices.
    Index(Vec<u64>),
}

/// A named array of `comps` components per point or cell.
pub(crate) struct Array {
    pub name: &'static str,
    pub comps: usize,
    pub values: Values,
}

/// What one file holds, whichever writer serialises it.
pub(crate) enum Content {
    /// Points (x, y, z per particle), one vertex cell each, and point arrays.
    Particles { points: Vec<f64>, point_data: Vec<Array> },
    /// Cell arrays of the grid, x fastest.
    Image { dims: GridDims, cell_data: Vec<Array> },
}

impl Encoding {
    fn buffer(&self, v: Vec<f64>) -> IOBuffer {
        match self.precision {
            Precision::F64 => v.into(),
            Precision::F32 => v.into_iter().map(|x| x as f32).collect::<Vec<f32>>().into(),
        }
    }

    /// vtkio's model of `content` (the base64 format).
    fn dataset(&self, content: Content) -> DataSet {
        let attribute = |a: Array| {
            let data: IOBuffer = match a.values {
                Values::Real(v) => self.buffer(v),
                Values::Bytes(b) => b.into(),
                Values::Index(i) => i.into(),
            };
            match a.comps {
                3 => Attribute::vectors(a.name),
                9 => Attribute::tensors(a.name),
                c => Attribute::scalars(a.name, c as u32),
            }
            .with_data(data)
        };
        match content {
            Content::Particles { points, point_data } => {
                let n = points.len() / 3;
                let piece = UnstructuredGridPiece {
                    points: self.buffer(points),
                    cells: Cells {
                        cell_verts: VertexNumbers::XML { connectivity: (0..n as u64).collect(), offsets: (1..=n as u64).collect() },
                        types: vec![CellType::Vertex; n],
                    },
                    data: Attributes { point: point_data.into_iter().map(attribute).collect(), cell: vec![] },
                };
                DataSet::inline(piece)
            }
            Content::Image { dims: d, cell_data } => {
                let ext = Extent::Ranges([0..=d.nx as i32, 0..=d.ny as i32, 0..=d.nz as i32]);
                let data = Attributes { point: vec![], cell: cell_data.into_iter().map(attribute).collect() };
                DataSet::ImageData {
                    extent: ext.clone(),
                    origin: [0.0; 3],
                    spacing: [d.h as f32; 3],
                    meta: None,
                    pieces: vec![Piece::Inline(Box::new(ImageDataPiece { extent: ext, data }))],
                }
            }
        }
    }

    /// Serialise `content` and write it to `path` atomically; returns the bytes written.
    fn write(&self, path: &Path, content: Content) -> Result<u64, IoError> {
        let encode = |message: String| IoError::Encode { path: path.to_path_buf(), message };
        let bytes = match self.format {
            Format::Raw => appended::write(&content, *self).map_err(encode)?,
            Format::Base64 => {
                let data = self.dataset(content);
                let vtk = Vtk { version: Version::new(), byte_order: ByteOrder::LittleEndian, title: String::new(), file_path: None, data };
                // zlib level 2 (zlib-rs backend, Cargo.toml): the size of level 6 on tflip's
                // arrays in 60 % of its time; LZ4's level is ignored by vtkio.
                let (c, level) = match self.compression {
                    Compression::None => (Compressor::None, 0),
                    Compression::Zlib => (Compressor::ZLib, 2),
                    Compression::Lz4 => (Compressor::LZ4, 1),
                    Compression::Lzma => (Compressor::LZMA, 0),
                };
                let xml = vtk.try_into_xml_format(c, level).map_err(|e| encode(e.to_string()))?;
                xml.to_string().into_bytes()
            }
        };
        write_atomic(path, &bytes)?;
        Ok(bytes.len() as u64)
    }
}

/// Particles with the point array `velocity` (3 components, m/s); returns the bytes written.
/// (Speed is |velocity|, which ParaView colours by directly.)
pub fn write_particles(path: &Path, p: &Particles, enc: Encoding) -> Result<u64, IoError> {
    let points = p.x.iter().flatten().copied().collect();
    let vel = Array { name: "velocity", comps: 3, values: Values::Real(p.v.iter().flatten().copied().collect()) };
    enc.write(path, Content::Particles { points, point_data: vec![vel] })
}

/// Grid cell data of one frame: `cell_class` (0 fluid, 1 empty, 2 solid, as bytes),
/// `pressure` (Pa) and `divergence` (1/s, 0 outside fluid), x fastest; returns the bytes
/// written.
pub fn write_grid(path: &Path, classes: &CellClasses, pressure: &[f64], divergence: &[f64], enc: Encoding) -> Result<u64, IoError> {
    let class: Vec<u8> = classes
        .classes
        .iter()
        .map(|c| match c {
            CellClass::Fluid => 0,
            CellClass::Empty => 1,
            CellClass::Solid => 2,
        })
        .collect();
    let cell_data = vec![
        Array { name: "cell_class", comps: 1, values: Values::Bytes(class) },
        Array { name: "pressure", comps: 1, values: Values::Real(pressure.to_vec()) },
        Array { name: "divergence", comps: 1, values: Values::Real(divergence.to_vec()) },
    ];
    enc.write(path, Content::Image { dims: classes.dims, cell_data })
}

/// The static tensor field as cell data `tensor` (9 components, row-major), written once per
/// run; returns the bytes written.
pub fn write_tensors(path: &Path, tensors: &TensorField, enc: Encoding) -> Result<u64, IoError> {
    let t9: Vec<f64> = tensors
        .tensors
        .iter()
        .flat_map(|t| {
            let m = *t.matrix();
            (0..9).map(move |i| m[(i / 3, i % 3)])
        })
        .collect();
    let cell_data = vec![Array { name: "tensor", comps: 9, values: Values::Real(t9) }];
    enc.write(path, Content::Image { dims: tensors.dims, cell_data })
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

fn import(path: &Path) -> Result<DataSet, IoError> {
    let mut vtk = Vtk::import(path).map_err(|e| IoError::content(path, e.to_string()))?;
    vtk.load_all_pieces().map_err(|e| IoError::content(path, e.to_string()))?;
    Ok(vtk.data)
}

/// The file at `path` parsed as a raw-appended file, or `None` for a base64 one.
fn raw_file(path: &Path) -> Result<Option<appended::RawFile>, IoError> {
    let bytes = std::fs::read(path).map_err(IoError::read(path))?;
    if !appended::is_raw(&bytes) {
        return Ok(None);
    }
    appended::RawFile::parse(bytes).map(Some).map_err(|e| IoError::content(path, e))
}

fn triples(path: &Path, what: &str, v: Vec<f64>) -> Result<Vec<[f64; 3]>, IoError> {
    if !v.len().is_multiple_of(3) {
        return Err(IoError::content(path, format!("{what} has {} values, not a multiple of 3", v.len())));
    }
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

fn numbers(path: &Path, what: &str, b: &IOBuffer) -> Result<Vec<f64>, IoError> {
    b.cast_into().ok_or_else(|| IoError::content(path, format!("{what} is not numeric")))
}

/// Read a particle file written by [`write_particles`] (points and the `velocity` array).
pub fn read_particles(path: &Path) -> Result<ParticleFrame, IoError> {
    let at = |e: String| IoError::content(path, e);
    let mut out = ParticleFrame::default();
    if let Some(f) = raw_file(path)? {
        out.x = triples(path, "points", f.array("Points", "Points").map_err(at)?.1)?;
        out.v = triples(path, "velocity", f.array("PointData", "velocity").map_err(at)?.1)?;
    } else {
        let DataSet::UnstructuredGrid { pieces, .. } = import(path)? else {
            return Err(at("not an UnstructuredGrid".into()));
        };
        for piece in pieces {
            let Piece::Inline(p) = piece else {
                return Err(at("a piece was not loaded".into()));
            };
            let x = triples(path, "points", numbers(path, "points", &p.points)?)?;
            let vel = p.data.point.iter().find_map(|a| match a {
                Attribute::DataArray(d) if d.name == "velocity" => Some(&d.data),
                _ => None,
            });
            let vel = vel.ok_or_else(|| at("no point array 'velocity'".into()))?;
            out.x.extend(x);
            out.v.extend(triples(path, "velocity", numbers(path, "velocity", vel)?)?);
        }
    }
    if out.v.len() != out.x.len() {
        return Err(at(format!("{} points but {} velocities", out.x.len(), out.v.len())));
    }
    Ok(out)
}

/// Read the cell array `name` of an ImageData file written by [`write_grid`] or
/// [`write_tensors`].
pub fn read_cell_array(path: &Path, name: &str) -> Result<CellArray, IoError> {
    let at = |e: String| IoError::content(path, e);
    let (dims, spacing, comps, data) = if let Some(f) = raw_file(path)? {
        let nums = |k: &str| -> Result<Vec<f64>, IoError> {
            let v = f.attribute("ImageData", k).ok_or_else(|| at(format!("ImageData has no {k}")))?;
            v.split_whitespace().map(|t| t.parse::<f64>().map_err(|_| at(format!("{k}: '{v}' is not numbers")))).collect()
        };
        let (ext, spacing) = (nums("WholeExtent")?, nums("Spacing")?);
        if ext.len() != 6 || spacing.len() != 3 {
            return Err(at("WholeExtent needs 6 numbers and Spacing 3".into()));
        }
        let dims = [0, 1, 2].map(|a| (ext[2 * a + 1] - ext[2 * a]).max(0.0) as usize);
        let (comps, data) = f.array("CellData", name).map_err(at)?;
        (dims, [spacing[0], spacing[1], spacing[2]], comps, data)
    } else {
        let DataSet::ImageData { extent, spacing, pieces, .. } = import(path)? else {
            return Err(at("not an ImageData".into()));
        };
        let Extent::Ranges(r) = extent else {
            return Err(at("extent is not given as ranges".into()));
        };
        let dims = [0, 1, 2].map(|a| (r[a].end() - r[a].start()).max(0) as usize);
        let [Piece::Inline(p)] = pieces.as_slice() else {
            return Err(at("expected one loaded piece".into()));
        };
        let (comps, data) = p
            .data
            .cell
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == name => Some((d.elem.num_comp() as usize, &d.data)),
                _ => None,
            })
            .ok_or_else(|| at(format!("no cell array '{name}'")))?;
        (dims, spacing.map(|s| s as f64), comps, numbers(path, name, data)?)
    };
    if spacing[0] != spacing[1] || spacing[1] != spacing[2] || spacing[0].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(at(format!("spacing {spacing:?} is not one positive cell size")));
    }
    let cells = dims.iter().product::<usize>();
    if data.len() != cells * comps {
        return Err(at(format!("'{name}' has {} values for {cells} cells × {comps}", data.len())));
    }
    Ok(CellArray { dims, h: spacing[0], components: comps, data })
}

#[cfg(test)]
mod tests {
    use super::*;
    use tflip_grid::{GridDims, Tensor};

    fn encodings() -> Vec<Encoding> {
        let mut e = vec![];
        for precision in [Precision::F32, Precision::F64] {
            for compression in [Compression::None, Compression::Zlib, Compression::Lz4, Compression::Lzma] {
                for format in [Format::Raw, Format::Base64] {
                    e.push(Encoding { precision, compression, format });
                }
            }
        }
        e
    }

    fn particles(n: usize) -> Particles {
        let mut p = Particles::default();
        for i in 0..n {
            let f = i as f64;
            p.x.push([0.1 * f, 1.0 + 0.3 * f, 2.0 - 0.01 * f]);
            p.v.push([f.sin(), -f, 0.5 * f]);
        }
        p
    }

    /// Every encoding reads back to the values written, for no particles, a few, and enough
    /// for several compression blocks (an array of exactly 4 blocks, and one with a partial
    /// last block); the bytes of sin() contain every byte value, '<', '_' and '\n' included.
    #[test]
    fn particles_read_back_as_written() {
        let dir = std::env::temp_dir().join(format!("tflip-vtk-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let block_f64 = 128 * 1024 / 24;
        for n in [0, 37, 4 * 128 * 1024 / 12, 3 * block_f64 + 5] {
            let p = particles(n);
            for enc in encodings() {
                let path = dir.join("p.vtu");
                write_particles(&path, &p, enc).unwrap();
                let back = read_particles(&path).unwrap_or_else(|e| panic!("{n} {enc:?}: {e}"));
                let round = |a: &[[f64; 3]]| -> Vec<[f64; 3]> {
                    a.iter().map(|v| v.map(|c| if enc.precision == Precision::F32 { c as f32 as f64 } else { c })).collect()
                };
                assert!(back.x == round(&p.x), "{n} {enc:?}");
                assert!(back.v == round(&p.v), "{n} {enc:?}");
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// One spelling per option: `name()` parses back, and a wrong one lists them all.
    #[test]
    fn options_parse_their_names() {
        for e in encodings() {
            assert_eq!(e.precision.name().parse::<Precision>(), Ok(e.precision));
            assert_eq!(e.compression.name().parse::<Compression>(), Ok(e.compression));
            assert_eq!(e.format.name().parse::<Format>(), Ok(e.format));
        }
        assert_eq!("f16".parse::<Precision>(), Err("expected f32 or f64, got 'f16'".to_string()));
        assert_eq!("gz".parse::<Compression>(), Err("expected none, zlib, lz4 or lzma, got 'gz'".to_string()));
        assert_eq!("xml".parse::<Format>(), Err("expected raw or base64, got 'xml'".to_string()));
    }

    /// A cut or damaged raw file is an error naming the file, never a panic or short data.
    #[test]
    fn damaged_raw_files_are_errors() {
        let dir = std::env::temp_dir().join(format!("tflip-vtk-damaged-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.vtu");
        for compression in [Compression::None, Compression::Zlib, Compression::Lz4, Compression::Lzma] {
            write_particles(&path, &particles(5000), Encoding { compression, ..Encoding::default() }).unwrap();
            let whole = std::fs::read(&path).unwrap();
            let data_at = whole.windows(4).position(|w| w == b"   _").unwrap() + 4;
            for cut in [data_at + 10, data_at + 100, whole.len() / 2, whole.len() - 40] {
                std::fs::write(&path, &whole[..cut]).unwrap();
                let e = read_particles(&path).expect_err(&format!("{compression:?} cut at {cut}"));
                assert!(matches!(&e, IoError::Content { .. }) && e.path() == path, "{e:?}");
                assert!(e.to_string().starts_with(&path.display().to_string()), "{e}");
            }
            if compression != Compression::None {
                // A header declaring huge blocks (or more blocks than the data holds) is refused
                // before anything is allocated for them.
                for (at, value) in [(8, u64::MAX / 3), (8, 1 << 40), (0, u64::MAX)] {
                    let mut bad = whole.clone();
                    bad[data_at + at..data_at + at + 8].copy_from_slice(&value.to_le_bytes());
                    std::fs::write(&path, &bad).unwrap();
                    assert!(read_particles(&path).is_err(), "{compression:?}: header word {at} = {value}");
                }
            }
            let mut flipped = whole.clone();
            let mid = data_at + (whole.len() - data_at) / 3;
            flipped[mid] ^= 0x5a;
            std::fs::write(&path, &flipped).unwrap();
            // A flipped byte of a compressed stream is caught by the decoder or its size check;
            // uncompressed, it is a changed value (raw bytes carry no checksum).
            if compression != Compression::None {
                if let Ok(p) = read_particles(&path) {
                    assert!(p != read_particles_of(&whole, &dir), "{compression:?}: a flipped byte went unnoticed");
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn read_particles_of(bytes: &[u8], dir: &Path) -> ParticleFrame {
        let p = dir.join("whole.vtu");
        std::fs::write(&p, bytes).unwrap();
        read_particles(&p).unwrap()
    }

    #[test]
    fn cell_arrays_read_back_as_written() {
        let dir = std::env::temp_dir().join(format!("tflip-vti-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let d = GridDims::new([3, 4, 5], 0.25);
        let t = TensorField::from_fn(d, |c| Tensor::isotropic(1.0 + (c[0] + 3 * c[1] + 12 * c[2]) as f64).unwrap());
        let path = dir.join("t.vti");
        for format in [Format::Raw, Format::Base64] {
            write_tensors(&path, &t, Encoding { precision: Precision::F64, compression: Compression::Zlib, format }).unwrap();
            let back = read_cell_array(&path, "tensor").unwrap();
            assert_eq!((back.dims, back.h, back.components), ([3, 4, 5], 0.25, 9));
            for (c, m) in t.tensors.iter().enumerate() {
                let m = m.matrix();
                assert_eq!(back.data[9 * c..9 * c + 9], (0..9).map(|i| m[(i / 3, i % 3)]).collect::<Vec<_>>()[..]);
            }
            let e = read_cell_array(&path, "pressure").unwrap_err().to_string();
            assert!(e.contains("no cell array 'pressure'") || e.contains("no array 'pressure'"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
