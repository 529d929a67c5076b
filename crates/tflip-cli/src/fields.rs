//! The benchmark boxes: all fluid inside solid walls, the top interior layer empty (a free
//! surface, so the pressure is determined), with the fields of the experiments.
use nalgebra::Vector3;
use tflip_grid::{CellClass, CellClasses, GridDims, Tensor, TensorField};

pub const FIELDS: [&str; 3] = ["planar", "linear-rotated", "discontinuous"];

pub fn bench_classes(n: usize) -> CellClasses {
    let dims = GridDims::new([n; 3], 1.0);
    let mut c = CellClasses::closed_box(dims, CellClass::Fluid);
    for i in 1..n as i64 - 1 {
        for j in 1..n as i64 - 1 {
            c.set([i, j, n as i64 - 2], CellClass::Empty);
        }
    }
    c
}

/// planar: λ = (1, 1, 0.1), e3 = z everywhere (5.1.1). linear-rotated: λ = (1, 0.1, 0.1),
/// e1 = (1,1,1)/√3 (not axis-aligned). discontinuous: λ = (1, 0.1, 0.1), e1 = y where j ≤ i,
/// identity elsewhere (5.3).
pub fn bench_field(name: &str, dims: GridDims) -> Result<TensorField, String> {
    let lin = |e1: Vector3<f64>, e2: Vector3<f64>| Tensor::from_eigen([1.0, 0.1, 0.1], e1, e2).unwrap();
    Ok(match name {
        "planar" => TensorField::uniform(dims, Tensor::from_eigen([1.0, 1.0, 0.1], Vector3::x(), Vector3::y()).unwrap()),
        "linear-rotated" => {
            let e1 = Vector3::new(1.0, 1.0, 1.0).normalize();
            let e2 = Vector3::new(1.0, -1.0, 0.0).normalize();
            TensorField::uniform(dims, lin(e1, e2))
        }
        "discontinuous" => {
            let t = lin(Vector3::y(), Vector3::z());
            TensorField::from_fn(dims, |c| if c[1] <= c[0] { t } else { Tensor::IDENTITY })
        }
        _ => return Err(format!("unknown field '{name}' (expected one of {FIELDS:?})")),
    })
}
