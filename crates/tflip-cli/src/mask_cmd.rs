//! `tflip mask`: one cell's mask, as JSON.
use clap::Args;
use nalgebra::Vector3;
use serde::Deserialize;
use tflip_grid::{CellClass, CellClasses, GridDims, Offset27, Tensor, TensorField};
use tflip_ops::mask::cell_mask;
use tflip_ops::{Method, OpContext};

#[derive(Args)]
pub struct MaskArgs {
    /// face-edge, faces-only, face, face-literal or isotropic.
    #[arg(long)]
    method: Method,
    /// JSON file `{"tensors": [27 3x3 matrices]}`, each 9 numbers row-major or 3 rows of 3,
    /// ordered by offset (di, dj, dk) with dk fastest: index (di+1)*9 + (dj+1)*3 + (dk+1).
    #[arg(long, conflicts_with_all = ["eigenvalues", "e1", "e2"])]
    tensors: Option<std::path::PathBuf>,
    /// Uniform block: eigenvalues λ1,λ2,λ3.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    eigenvalues: Option<Vec<f64>>,
    /// Uniform block: first eigenvector x,y,z (unit).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_value = "1,0,0")]
    e1: Vec<f64>,
    /// Uniform block: second eigenvector x,y,z (unit, orthogonal to e1); e3 = e1 × e2.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_value = "0,1,0")]
    e2: Vec<f64>,
    /// Cell size h in metres (weights scale as 1/h²).
    #[arg(long, default_value_t = 1.0)]
    h: f64,
}

/// One matrix: flat row-major or nested rows.
#[derive(Deserialize)]
#[serde(untagged)]
enum Matrix {
    Flat([f64; 9]),
    Rows([[f64; 3]; 3]),
}

impl Matrix {
    fn row_major(&self) -> [f64; 9] {
        match self {
            Matrix::Flat(m) => *m,
            Matrix::Rows(r) => std::array::from_fn(|i| r[i / 3][i % 3]),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TensorFile {
    tensors: Vec<Matrix>,
}

fn block_tensors(a: &MaskArgs) -> Result<[Tensor; 27], String> {
    if let Some(path) = &a.tensors {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let f: TensorFile = serde_json::from_str(&text).map_err(|e| {
            format!("{}: {e} (expected {{\"tensors\": [27 matrices, each 9 numbers row-major or 3 rows of 3]}})", path.display())
        })?;
        if f.tensors.len() != 27 {
            return Err(format!("{}: expected 27 tensors, found {}", path.display(), f.tensors.len()));
        }
        let mut out = [Tensor::IDENTITY; 27];
        for (i, m) in f.tensors.iter().enumerate() {
            let off = Offset27::new(i).offset();
            out[i] = Tensor::from_row_major(m.row_major()).map_err(|e| format!("{}: tensor {i} (offset {off:?}): {e}", path.display()))?;
        }
        return Ok(out);
    }
    let Some(l) = &a.eigenvalues else {
        return Err("give either --tensors FILE.json or --eigenvalues a,b,c [--e1 x,y,z --e2 x,y,z]".into());
    };
    for (name, v) in [("--eigenvalues", l), ("--e1", &a.e1), ("--e2", &a.e2)] {
        if v.len() != 3 {
            return Err(format!("{name} takes 3 comma-separated numbers, got {}", v.len()));
        }
    }
    let v = |x: &Vec<f64>| Vector3::new(x[0], x[1], x[2]);
    let t = Tensor::from_eigen([l[0], l[1], l[2]], v(&a.e1), v(&a.e2)).map_err(|e| e.to_string())?;
    Ok([t; 27])
}

/// The mask of the centre of an all-fluid 3x3x3 block.
pub fn block_mask(method: Method, h: f64, tensors: &[Tensor; 27]) -> [f64; 27] {
    let dims = GridDims::new([3, 3, 3], h);
    let classes = CellClasses::filled(dims, CellClass::Fluid);
    let field = TensorField::from_fn(dims, |c| tensors[Offset27::between([1, 1, 1], c).expect("a 3×3×3 grid").index()]);
    cell_mask(method, &OpContext::new(&classes, &field), [1, 1, 1])
}

pub fn run(a: MaskArgs) -> Result<(), String> {
    if !(a.h > 0.0 && a.h.is_finite()) {
        return Err(format!("--h must be positive, got {}", a.h));
    }
    let tensors = block_tensors(&a)?;
    let w = block_mask(a.method, a.h, &tensors);
    if let Some(i) = w.iter().position(|x| !x.is_finite()) {
        return Err(format!(
            "weight {i} is {}: --h {:e} with these tensors gives weights beyond floating point (they scale as 1/h²); use a larger h",
            w[i], a.h
        ));
    }
    println!("{}", serde_json::json!({ "weights": w.to_vec() }));
    Ok(())
}
