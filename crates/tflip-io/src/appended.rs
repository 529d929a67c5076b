//! VTK XML with raw appended data — the writer and reader of tflip's own `.vtu`/`.vti` files.
//!
//! vtkio 0.7 writes arrays only as base64 (a third larger than the bytes) and cannot read raw
//! appended data (its `binary` code is not behind a feature one can enable), so this module
//! writes the format VTK's own writers produce with `SetDataModeToAppended()` and
//! `EncodeAppendedDataOff()`: the XML header names each array and its byte offset, and the
//! arrays follow `<AppendedData encoding="raw">_` as `UInt64` headers and compressed blocks.
//! VTK (ParaView's reader) and meshio read these files in `tests/output.rs`; that is the
//! outside check of this writer. The reader here reads back what the writer writes (for
//! `tflip render` and the tests), not VTK files in general.
use crate::vtk::{Array, Compression, Content, Encoding, Precision, Values};
use rayon::prelude::*;
use std::io::{Read, Write};

/// Uncompressed bytes per compressed block (VTK's default is 32 KiB; larger blocks compress
/// a little better with LZMA, and a frame's blocks are compressed in parallel).
const BLOCK: usize = 128 * 1024;

/// The marker that opens the data section.
const APPENDED: &str = "<AppendedData encoding=\"raw\">";

fn compressor_name(c: Compression) -> Option<&'static str> {
    match c {
        Compression::None => None,
        Compression::Zlib => Some("vtkZLibDataCompressor"),
        Compression::Lz4 => Some("vtkLZ4DataCompressor"),
        Compression::Lzma => Some("vtkLZMADataCompressor"),
    }
}

/// The LZMA2 stream encoder for a block of `width`-byte values: preset 0, and for values wider
/// than a byte the literal coder's context taken from the byte's position in its value
/// instead of the previous byte (`lc = 0`, `lp = pb = log2 width`, within LZMA2's
/// `lc + lp ≤ 4`): a float's bytes differ in kind by position (sign and exponent, then ever
/// noisier mantissa bytes). On the 5.3 scene's particle arrays (`f32` positions and
/// velocities) that is 4–7 % fewer bytes than preset 0 alone in the same time. A byte array
/// keeps preset 0 as it is. Any xz decoder reads either (VTK's and meshio's in
/// `tests/output.rs`).
fn lzma_stream(width: usize) -> Result<xz2::stream::Stream, String> {
    use xz2::stream::{Check, Filters, LzmaOptions, Stream};
    let e = |e: xz2::stream::Error| format!("LZMA encoder: {e}");
    if width == 1 {
        return Stream::new_easy_encoder(0, Check::Crc64).map_err(e);
    }
    let bits = width.trailing_zeros().min(4);
    let mut opts = LzmaOptions::new_preset(0).map_err(e)?;
    opts.literal_context_bits(0).literal_position_bits(bits).position_bits(bits);
    let mut filters = Filters::new();
    filters.lzma2(&opts);
    Stream::new_stream_encoder(&filters, Check::Crc64).map_err(e)
}

fn compress_block(c: Compression, b: &[u8], width: usize) -> Result<Vec<u8>, String> {
    let io = |e: std::io::Error| e.to_string();
    match c {
        Compression::None => Ok(b.to_vec()),
        // Level 2 (zlib-rs): the size of level 6 on tflip's arrays in 60 % of its time.
        Compression::Zlib => {
            let mut e = flate2::write::ZlibEncoder::new(Vec::with_capacity(b.len() / 2), flate2::Compression::new(2));
            e.write_all(b).map_err(io)?;
            e.finish().map_err(io)
        }
        Compression::Lz4 => Ok(lz4_flex::block::compress(b)),
        // Preset 0: on the 5.3 scene's frames the size of presets 1–3 in 60 % of preset 1's
        // time; its literal coder set for the values' width (`lzma_stream`).
        Compression::Lzma => {
            let mut e = xz2::write::XzEncoder::new_stream(Vec::with_capacity(b.len() / 2), lzma_stream(width)?);
            e.write_all(b).map_err(io)?;
            e.finish().map_err(io)
        }
    }
}

/// The largest block a header may declare (tflip writes 128 KiB): a damaged header must not
/// make the reader allocate or inflate without bound.
const MAX_BLOCK: usize = 1 << 26;

fn decompress_block(c: Compression, b: &[u8], size: usize) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(size.min(1 << 24));
    // One byte more than the header says, so a longer stream is seen without inflating it all.
    let limit = size as u64 + 1;
    match c {
        Compression::None => out.extend_from_slice(b),
        Compression::Zlib => {
            flate2::read::ZlibDecoder::new(b).take(limit).read_to_end(&mut out).map_err(|e| e.to_string())?;
        }
        Compression::Lz4 => out = lz4_flex::block::decompress(b, size).map_err(|e| e.to_string())?,
        Compression::Lzma => {
            xz2::read::XzDecoder::new(b).take(limit).read_to_end(&mut out).map_err(|e| e.to_string())?;
        }
    }
    if out.len() != size {
        return Err(format!("a block decompressed to {} bytes, its header says {size}", out.len()));
    }
    Ok(out)
}

/// An array's VTK type name, bytes per value and bytes.
fn typed_bytes(v: &Values, p: Precision) -> (&'static str, usize, Vec<u8>) {
    match v {
        Values::Real(x) => match p {
            Precision::F32 => ("Float32", 4, x.iter().flat_map(|&a| (a as f32).to_le_bytes()).collect()),
            Precision::F64 => ("Float64", 8, x.iter().flat_map(|&a| a.to_le_bytes()).collect()),
        },
        Values::Bytes(b) => ("UInt8", 1, b.clone()),
        // Cell indices in 32 bits while they fit (half the bytes of VTK's default Int64).
        Values::Index(i) if i.iter().all(|&k| k <= i32::MAX as u64) => {
            ("Int32", 4, i.iter().flat_map(|&k| (k as i32).to_le_bytes()).collect())
        }
        Values::Index(i) => ("Int64", 8, i.iter().flat_map(|&k| (k as i64).to_le_bytes()).collect()),
    }
}

/// The appended bytes of each array: its `UInt64` header and its (compressed) blocks. The
/// blocks of all of a file's arrays are compressed in one parallel pass; the bytes do not
/// depend on the thread count.
fn encode_all(raws: &[(&[u8], usize)], c: Compression) -> Result<Vec<Vec<u8>>, String> {
    let le = |v: u64| v.to_le_bytes();
    if c == Compression::None {
        return Ok(raws.iter().map(|(raw, _)| [&le(raw.len() as u64)[..], raw].concat()).collect());
    }
    let blocks: Vec<(usize, &[u8], usize)> =
        raws.iter().enumerate().flat_map(|(i, &(raw, width))| raw.chunks(BLOCK).map(move |b| (i, b, width))).collect();
    let packed: Vec<(usize, Vec<u8>)> =
        blocks.par_iter().map(|&(i, b, width)| Ok((i, compress_block(c, b, width)?))).collect::<Result<_, String>>()?;
    Ok(raws
        .iter()
        .enumerate()
        .map(|(i, (raw, _))| {
            let mine: Vec<&Vec<u8>> = packed.iter().filter(|p| p.0 == i).map(|p| &p.1).collect();
            let mut out = Vec::with_capacity(24 + 8 * mine.len() + mine.iter().map(|b| b.len()).sum::<usize>());
            out.extend_from_slice(&le(mine.len() as u64));
            out.extend_from_slice(&le(BLOCK as u64));
            out.extend_from_slice(&le((raw.len() % BLOCK) as u64));
            for b in &mine {
                out.extend_from_slice(&le(b.len() as u64));
            }
            for b in mine {
                out.extend_from_slice(b);
            }
            out
        })
        .collect())
}

/// The header text around the arrays, and the arrays in the order they appear.
enum Part {
    Text(String),
    Array { name: &'static str, comps: usize, ty: &'static str, width: usize, raw: Vec<u8> },
}

/// The file's bytes.
pub(crate) fn write(content: &Content, enc: Encoding) -> Result<Vec<u8>, String> {
    let mut parts = Vec::new();
    let text = |parts: &mut Vec<Part>, s: String| parts.push(Part::Text(s));
    let array = |parts: &mut Vec<Part>, a: &Array| {
        let (ty, width, raw) = typed_bytes(&a.values, enc.precision);
        parts.push(Part::Array { name: a.name, comps: a.comps, ty, width, raw });
    };
    let kind = match content {
        Content::Particles { .. } => "UnstructuredGrid",
        Content::Image { .. } => "ImageData",
    };
    let compressor = compressor_name(enc.compression).map(|c| format!(" compressor=\"{c}\"")).unwrap_or_default();
    text(
        &mut parts,
        format!("<?xml version=\"1.0\"?>\n<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{compressor}>\n"),
    );
    match content {
        Content::Particles { points, point_data } => {
            let n = points.len() / 3;
            text(
                &mut parts,
                format!("  <UnstructuredGrid>\n    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n      <PointData>\n"),
            );
            for a in point_data {
                array(&mut parts, a);
            }
            text(&mut parts, "      </PointData>\n      <Points>\n".into());
            array(&mut parts, &Array { name: "Points", comps: 3, values: Values::Real(points.clone()) });
            text(&mut parts, "      </Points>\n      <Cells>\n".into());
            // One vertex cell per particle (ParaView draws cells; meshio reads vertices).
            for a in [
                Array { name: "connectivity", comps: 1, values: Values::Index((0..n as u64).collect()) },
                Array { name: "offsets", comps: 1, values: Values::Index((1..=n as u64).collect()) },
                Array { name: "types", comps: 1, values: Values::Bytes(vec![1; n]) },
            ] {
                array(&mut parts, &a);
            }
            text(&mut parts, "      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n".into());
        }
        Content::Image { dims, cell_data } => {
            let ext = format!("0 {} 0 {} 0 {}", dims.nx, dims.ny, dims.nz);
            let h = dims.h;
            text(
                &mut parts,
                format!(
                    "  <ImageData WholeExtent=\"{ext}\" Origin=\"0 0 0\" Spacing=\"{h} {h} {h}\">\n    <Piece Extent=\"{ext}\">\n      <PointData>\n      </PointData>\n      <CellData>\n"
                ),
            );
            for a in cell_data {
                array(&mut parts, a);
            }
            text(&mut parts, "      </CellData>\n    </Piece>\n  </ImageData>\n".into());
        }
    }
    let raws: Vec<(&[u8], usize)> =
        parts.iter().filter_map(|p| if let Part::Array { raw, width, .. } = p { Some((raw.as_slice(), *width)) } else { None }).collect();
    let encoded = encode_all(&raws, enc.compression)?;
    let mut head = String::new();
    let mut offset = 0;
    let mut next = encoded.iter();
    for p in &parts {
        match p {
            Part::Text(t) => head.push_str(t),
            Part::Array { name, comps, ty, .. } => {
                head.push_str(&format!(
                    "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{offset}\"/>\n"
                ));
                offset += next.next().map_or(0, Vec::len);
            }
        }
    }
    head.push_str("  ");
    head.push_str(APPENDED);
    head.push_str("\n   _");
    let mut out = head.into_bytes();
    out.reserve(offset + 32);
    for e in &encoded {
        out.extend_from_slice(e);
    }
    // meshio cuts the data at the last newline before `</AppendedData>`.
    out.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    Ok(out)
}

/// A file written by [`write`], parsed: its header's tags and the appended bytes.
pub(crate) struct RawFile {
    compression: Compression,
    /// (section, attributes) of every `DataArray`, and the other tags' attributes.
    tags: Vec<(String, Vec<(String, String)>)>,
    data: Vec<u8>,
}

/// Whether `bytes` is a raw-appended file (as opposed to base64, read by vtkio).
pub(crate) fn is_raw(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(1 << 16)];
    head.windows(APPENDED.len()).any(|w| w == APPENDED.as_bytes())
}

fn attributes(tag: &str) -> Result<Vec<(String, String)>, String> {
    let mut out = Vec::new();
    let mut rest = tag;
    while let Some(eq) = rest.find("=\"") {
        let key = rest[..eq].rsplit(|c: char| c.is_whitespace()).next().unwrap_or("").to_string();
        let after = &rest[eq + 2..];
        let end = after.find('"').ok_or_else(|| format!("unterminated attribute in <{tag}>"))?;
        out.push((key, after[..end].to_string()));
        rest = &after[end + 1..];
    }
    Ok(out)
}

impl RawFile {
    pub(crate) fn parse(bytes: Vec<u8>) -> Result<RawFile, String> {
        let at = bytes.windows(APPENDED.len()).position(|w| w == APPENDED.as_bytes()).ok_or("no raw appended data section")?;
        let head = std::str::from_utf8(&bytes[..at]).map_err(|_| "the XML header is not UTF-8")?;
        let underscore = bytes[at..].iter().position(|&b| b == b'_').ok_or("the appended data has no leading '_'")? + at;
        let mut tags = Vec::new();
        let mut section = String::new();
        for piece in head.split('<').skip(1) {
            let tag = piece.split('>').next().unwrap_or("").trim_end_matches('/');
            let name = tag.split_whitespace().next().unwrap_or("");
            match name {
                "DataArray" => tags.push((section.clone(), attributes(tag)?)),
                "Points" | "PointData" | "CellData" | "Cells" => section = name.to_string(),
                n if n.starts_with('/') => section.clear(),
                _ => tags.push((name.to_string(), attributes(tag)?)),
            }
        }
        let file = tags.iter().find(|t| t.0 == "VTKFile").ok_or("no <VTKFile> tag")?;
        let get = |k: &str| file.1.iter().find(|a| a.0 == k).map(|a| a.1.as_str());
        if get("header_type") != Some("UInt64") || get("byte_order") != Some("LittleEndian") {
            return Err("expected header_type=\"UInt64\" and byte_order=\"LittleEndian\" (tflip's own files)".into());
        }
        let compression = match get("compressor") {
            None => Compression::None,
            Some("vtkZLibDataCompressor") => Compression::Zlib,
            Some("vtkLZ4DataCompressor") => Compression::Lz4,
            Some("vtkLZMADataCompressor") => Compression::Lzma,
            Some(o) => return Err(format!("unknown compressor {o}")),
        };
        // A file is complete or it is an error: the closing tags are there and every array's
        // header and blocks lie inside the data.
        if !bytes.trim_ascii_end().ends_with(b"</AppendedData>\n</VTKFile>") {
            return Err("the file ends before </AppendedData></VTKFile> (cut short?)".into());
        }
        let data = bytes[underscore + 1..].to_vec();
        let f = RawFile { compression, tags, data };
        for (section, attrs) in f.tags.iter().filter(|t| matches!(t.0.as_str(), "Points" | "PointData" | "CellData" | "Cells")) {
            let name = attrs.iter().find(|a| a.0 == "Name").map_or("?", |a| a.1.as_str());
            let offset = attrs
                .iter()
                .find(|a| a.0 == "offset")
                .and_then(|a| a.1.parse().ok())
                .ok_or_else(|| format!("'{name}' in {section} has no offset"))?;
            f.blocks(offset).map_err(|e| format!("'{name}' in {section}: {e}"))?;
        }
        Ok(f)
    }

    /// An attribute of the first tag named `tag`.
    pub(crate) fn attribute(&self, tag: &str, key: &str) -> Option<&str> {
        self.tags.iter().find(|t| t.0 == tag)?.1.iter().find(|a| a.0 == key).map(|a| a.1.as_str())
    }

    /// The values and components of the array `name` in `section` (`Points`, `PointData`,
    /// `CellData`, `Cells`), as f64.
    pub(crate) fn array(&self, section: &str, name: &str) -> Result<(usize, Vec<f64>), String> {
        let (_, attrs) = self
            .tags
            .iter()
            .find(|t| t.0 == section && t.1.iter().any(|a| a.0 == "Name" && a.1 == name))
            .ok_or_else(|| format!("no array '{name}' in {section}"))?;
        let get = |k: &str| attrs.iter().find(|a| a.0 == k).map(|a| a.1.as_str());
        let comps: usize = get("NumberOfComponents").unwrap_or("1").parse().map_err(|_| format!("'{name}': bad NumberOfComponents"))?;
        let offset: usize =
            get("offset").ok_or_else(|| format!("'{name}' has no offset"))?.parse().map_err(|_| format!("'{name}': bad offset"))?;
        let bytes = self.bytes_at(offset).map_err(|e| format!("'{name}': {e}"))?;
        let width = |w: usize| {
            if bytes.len() % w != 0 {
                Err(format!("'{name}': {} bytes is not a whole number of values", bytes.len()))
            } else {
                Ok(bytes.chunks_exact(w))
            }
        };
        let values: Vec<f64> = match get("type").unwrap_or("") {
            "Float32" => width(4)?.map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
            "Float64" => width(8)?.map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect(),
            "Int32" => width(4)?.map(|c| i32::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
            "Int64" => width(8)?.map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f64).collect(),
            "UInt8" => bytes.iter().map(|&b| b as f64).collect(),
            o => return Err(format!("'{name}': unsupported type '{o}'")),
        };
        Ok((comps, values))
    }

    /// The `UInt64` header value at byte `i` of the data.
    fn u64_at(&self, i: usize) -> Result<usize, String> {
        let d = &self.data;
        let end = i.checked_add(8).filter(|&e| e <= d.len()).ok_or("the appended data ends inside a header")?;
        usize::try_from(u64::from_le_bytes(d[i..end].try_into().unwrap())).map_err(|e| e.to_string())
    }

    /// The stored blocks of the array at `offset` — (start, stored length, uncompressed
    /// length) each, one block when uncompressed — read from its header, checking that the
    /// header is sane and that every block lies inside the data.
    fn blocks(&self, offset: usize) -> Result<Vec<(usize, usize, usize)>, String> {
        let inside = |start: usize, len: usize| start.checked_add(len).is_some_and(|e| e <= self.data.len());
        let blocks = if self.compression == Compression::None {
            let n = self.u64_at(offset)?;
            vec![(offset + 8, n, n)]
        } else {
            let nb = self.u64_at(offset)?;
            let bs = self.u64_at(offset + 8)?;
            let last = self.u64_at(offset + 16)?;
            if nb > self.data.len() / 8 || bs == 0 || bs > MAX_BLOCK || last > bs {
                return Err(format!("a compression header of {nb} blocks of {bs} bytes (last {last})"));
            }
            let mut at = offset + 24 + 8 * nb;
            let mut out = Vec::with_capacity(nb);
            for k in 0..nb {
                let len = self.u64_at(offset + 24 + 8 * k)?;
                out.push((at, len, if k + 1 == nb && last > 0 { last } else { bs }));
                at = at.checked_add(len).ok_or("a block size overflows")?;
            }
            out
        };
        if blocks.iter().all(|&(start, len, _)| inside(start, len)) {
            Ok(blocks)
        } else {
            Err("the appended data ends inside the array".into())
        }
    }

    fn bytes_at(&self, offset: usize) -> Result<Vec<u8>, String> {
        let blocks = self.blocks(offset)?;
        let mut out = Vec::with_capacity(blocks.iter().map(|b| b.2).sum::<usize>().min(1 << 26));
        for (start, len, size) in blocks {
            out.extend(decompress_block(self.compression, &self.data[start..start + len], size)?);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A block of `f32` positions (particles jittered in their cells, walked cell by cell as
    /// a sorted frame holds them) takes fewer bytes through the width-aware LZMA encoder than
    /// through preset 0 alone, and both decode to the input. Fails if the encoder for 4-byte
    /// values is made the byte arrays' one.
    #[test]
    fn float_blocks_compress_with_the_literal_coder_set_for_their_width() {
        let mut rng = tflip_sim::rng::Rng::new(0x9e37_79b9_7f4a_7c15);
        let raw: Vec<u8> = (0..BLOCK / 12)
            .flat_map(|i| {
                let cell = [i / 8 % 30, i / 240 % 30, i / 7200];
                [0, 1, 2].map(|d| ((cell[d] as f64 + rng.uniform()) / 30.0) as f32)
            })
            .flat_map(f32::to_le_bytes)
            .collect();
        let wide = compress_block(Compression::Lzma, &raw, 4).unwrap();
        let plain = compress_block(Compression::Lzma, &raw, 1).unwrap();
        assert_eq!(decompress_block(Compression::Lzma, &wide, raw.len()).unwrap(), raw);
        assert_eq!(decompress_block(Compression::Lzma, &plain, raw.len()).unwrap(), raw);
        assert!(wide.len() * 100 < plain.len() * 98, "{} bytes against preset 0's {}", wide.len(), plain.len());
    }
}
