//! Symmetric positive-definite 3x3 tensors and per-cell tensor fields (thesis §2.1, eq. 2.1).
use crate::cells::{CellClass, CellClasses};
use crate::dims::{Cell, GridDims};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::fmt;

/// Relative asymmetry `max|T − Tᵀ| / max|T|` above which a matrix is refused. Looser than
/// round-off of a recomposed `Q diag(λ) Qᵀ` (~1e-16) and far below any intended asymmetry.
pub const SYMMETRY_TOL: f64 = 1e-10;
/// `max|e_i·e_j − δ_ij|` above which given eigenvectors are refused as non-orthonormal.
pub const ORTHONORMAL_TOL: f64 = 1e-9;

/// Why a tensor was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum TensorError {
    NonFinite,
    NotSymmetric { asymmetry: f64 },
    NotPositiveDefinite { min_eigenvalue: f64 },
    NonPositiveEigenvalue { index: usize, value: f64 },
    NonOrthonormalEigenvectors { deviation: f64 },
}

impl fmt::Display for TensorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TensorError::NonFinite => write!(f, "tensor has a NaN or infinite entry"),
            TensorError::NotSymmetric { asymmetry } => {
                write!(f, "tensor is not symmetric (relative asymmetry {asymmetry:.3e} > {SYMMETRY_TOL:e})")
            }
            TensorError::NotPositiveDefinite { min_eigenvalue } => {
                write!(f, "tensor is not positive definite (smallest eigenvalue {min_eigenvalue:.6e})")
            }
            TensorError::NonPositiveEigenvalue { index, value } => {
                write!(f, "eigenvalue λ{} = {value} must be positive and finite", index + 1)
            }
            TensorError::NonOrthonormalEigenvectors { deviation } => {
                write!(f, "eigenvectors are not orthonormal (max |e_i·e_j − δ_ij| = {deviation:.3e} > {ORTHONORMAL_TOL:e})")
            }
        }
    }
}
impl std::error::Error for TensorError {}

/// A validated SPD tensor `T = Σ λ_i e_i e_iᵀ` (dimensionless).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tensor(Matrix3<f64>);

/// Westin's linear / planar / spherical measures, the normalized coefficients of eq. 2.1:
/// `c_l = (λ1−λ2)/tr`, `c_p = 2(λ2−λ3)/tr`, `c_s = 3λ3/tr`, with `λ1 ≥ λ2 ≥ λ3`;
/// they sum to 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WestinMeasures {
    pub linear: f64,
    pub planar: f64,
    pub spherical: f64,
}

impl Tensor {
    pub const IDENTITY: Tensor = Tensor(Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0));

    /// Validate a full matrix: finite, symmetric to `SYMMETRY_TOL`, positive definite.
    /// The stored matrix is the symmetrized `(M + Mᵀ)/2`.
    pub fn from_matrix(m: Matrix3<f64>) -> Result<Tensor, TensorError> {
        if m.iter().any(|v| !v.is_finite()) {
            return Err(TensorError::NonFinite);
        }
        let scale = m.amax();
        let asym = (m - m.transpose()).amax() / if scale > 0.0 { scale } else { 1.0 };
        if asym > SYMMETRY_TOL {
            return Err(TensorError::NotSymmetric { asymmetry: asym });
        }
        let s = 0.5 * (m + m.transpose());
        let min = SymmetricEigen::new(s).eigenvalues.min();
        if !(min > 0.0) {
            return Err(TensorError::NotPositiveDefinite { min_eigenvalue: min });
        }
        Ok(Tensor(s))
    }

    /// Row-major 3x3, as in the CLI's JSON.
    pub fn from_row_major(r: [f64; 9]) -> Result<Tensor, TensorError> {
        Self::from_matrix(Matrix3::from_row_slice(&r))
    }

    /// `T = Σ λ_i e_i e_iᵀ` from eigenvalues and the first two eigenvectors; `e3 = e1 × e2`.
    /// The eigenvectors must be orthonormal (they are not normalized for you).
    pub fn from_eigen(lambda: [f64; 3], e1: Vector3<f64>, e2: Vector3<f64>) -> Result<Tensor, TensorError> {
        Self::from_eigen3(lambda, [e1, e2, e1.cross(&e2)])
    }

    /// `T = Σ λ_i e_i e_iᵀ` from three eigenpairs.
    pub fn from_eigen3(lambda: [f64; 3], e: [Vector3<f64>; 3]) -> Result<Tensor, TensorError> {
        for (index, &value) in lambda.iter().enumerate() {
            if !(value > 0.0 && value.is_finite()) {
                return Err(TensorError::NonPositiveEigenvalue { index, value });
            }
        }
        if e.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(TensorError::NonFinite);
        }
        let mut dev: f64 = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                let target = if i == j { 1.0 } else { 0.0 };
                dev = dev.max((e[i].dot(&e[j]) - target).abs());
            }
        }
        if dev > ORTHONORMAL_TOL {
            return Err(TensorError::NonOrthonormalEigenvectors { deviation: dev });
        }
        let mut t = Matrix3::zeros();
        for i in 0..3 {
            t += lambda[i] * e[i] * e[i].transpose();
        }
        Ok(Tensor(0.5 * (t + t.transpose())))
    }

    /// `λ I`, `λ > 0` (a gain for `λ > 1`).
    pub fn isotropic(lambda: f64) -> Result<Tensor, TensorError> {
        Self::from_eigen3([lambda; 3], [Vector3::x(), Vector3::y(), Vector3::z()])
    }

    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.0
    }

    /// Eigenvalues sorted in decreasing order.
    pub fn eigenvalues_desc(&self) -> [f64; 3] {
        let ev = SymmetricEigen::new(self.0).eigenvalues;
        let mut l = [ev[0], ev[1], ev[2]];
        l.sort_by(|a, b| b.total_cmp(a));
        l
    }

    pub fn westin(&self) -> WestinMeasures {
        let [l1, l2, l3] = self.eigenvalues_desc();
        let tr = l1 + l2 + l3;
        WestinMeasures { linear: (l1 - l2) / tr, planar: 2.0 * (l2 - l3) / tr, spherical: 3.0 * l3 / tr }
    }

    pub fn is_identity(&self) -> bool {
        self.0 == Matrix3::identity()
    }
}

/// One tensor per cell. Lookups outside the grid return the identity, and so do lookups
/// through [`TensorField::effective`] for solid cells (solid cells carry `T = I`, thesis §5).
#[derive(Clone, Debug, PartialEq)]
pub struct TensorField {
    pub dims: GridDims,
    pub tensors: Vec<Tensor>,
}

impl TensorField {
    pub fn identity(dims: GridDims) -> Self {
        TensorField { dims, tensors: vec![Tensor::IDENTITY; dims.num_cells()] }
    }
    pub fn uniform(dims: GridDims, t: Tensor) -> Self {
        TensorField { dims, tensors: vec![t; dims.num_cells()] }
    }
    /// Build from a function of the cell.
    pub fn from_fn(dims: GridDims, mut f: impl FnMut(Cell) -> Tensor) -> Self {
        TensorField { dims, tensors: dims.cells().map(&mut f).collect() }
    }
    /// The stored tensor; identity outside the grid.
    #[inline]
    pub fn get(&self, c: Cell) -> &Matrix3<f64> {
        match self.dims.try_index(c) {
            Some(i) => &self.tensors[i].0,
            None => &Tensor::IDENTITY.0,
        }
    }
    /// The tensor the method uses at `c`: identity in solid cells and outside the grid.
    #[inline]
    pub fn effective(&self, classes: &CellClasses, c: Cell) -> &Matrix3<f64> {
        if classes.get(c) == CellClass::Solid {
            &Tensor::IDENTITY.0
        } else {
            self.get(c)
        }
    }
    pub fn set(&mut self, c: Cell, t: Tensor) {
        let i = self.dims.index(c);
        self.tensors[i] = t;
    }
    /// True when every tensor is exactly the identity.
    pub fn is_identity(&self) -> bool {
        self.tensors.iter().all(Tensor::is_identity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_invalid_tensors() {
        let mut m = Matrix3::identity();
        m[(0, 1)] = 0.5;
        assert!(matches!(Tensor::from_matrix(m), Err(TensorError::NotSymmetric { .. })));
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, -0.1, 1.0));
        assert!(matches!(Tensor::from_matrix(m), Err(TensorError::NotPositiveDefinite { .. })));
        let m = Matrix3::from_diagonal(&Vector3::new(1.0, 0.0, 1.0));
        assert!(matches!(Tensor::from_matrix(m), Err(TensorError::NotPositiveDefinite { .. })));
        let mut m = Matrix3::identity();
        m[(2, 2)] = f64::NAN;
        assert_eq!(Tensor::from_matrix(m), Err(TensorError::NonFinite));
        let e = Tensor::from_eigen([1.0, 1.0, 1.0], Vector3::x(), Vector3::new(0.1, 1.0, 0.0));
        assert!(matches!(e, Err(TensorError::NonOrthonormalEigenvectors { .. })));
        let e = Tensor::from_eigen([1.0, 0.0, 1.0], Vector3::x(), Vector3::y());
        assert!(matches!(e, Err(TensorError::NonPositiveEigenvalue { index: 1, .. })));
        let e = Tensor::from_eigen([1.0, 1.0, f64::INFINITY], Vector3::x(), Vector3::y());
        assert!(matches!(e, Err(TensorError::NonPositiveEigenvalue { index: 2, .. })));
        // The error names what is wrong.
        let msg = Tensor::from_matrix(Matrix3::from_diagonal(&Vector3::new(1.0, -2.0, 1.0))).unwrap_err().to_string();
        assert!(msg.contains("not positive definite") && msg.contains("-2"), "{msg}");
    }

    #[test]
    fn eigen_construction_recomposes_and_westin_sums_to_one() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let t = Tensor::from_eigen([1.0, 0.1, 0.1], Vector3::new(s, s, 0.0), Vector3::new(-s, s, 0.0)).unwrap();
        let m = t.matrix();
        assert!((m[(0, 0)] - 0.55).abs() < 1e-15 && (m[(0, 1)] - 0.45).abs() < 1e-15 && (m[(2, 2)] - 0.1).abs() < 1e-15);
        let l = t.eigenvalues_desc();
        assert!((l[0] - 1.0).abs() < 1e-14 && (l[2] - 0.1).abs() < 1e-14);
        let w = t.westin();
        assert!((w.linear + w.planar + w.spherical - 1.0).abs() < 1e-14);
        assert!((w.linear - 0.9 / 1.2).abs() < 1e-14 && w.planar.abs() < 1e-14);
        let p = Tensor::from_eigen([1.0, 1.0, 0.1], Vector3::x(), Vector3::y()).unwrap().westin();
        assert!((p.planar - 1.8 / 2.1).abs() < 1e-14 && p.linear.abs() < 1e-14);
        let i = Tensor::IDENTITY.westin();
        assert!((i.spherical - 1.0).abs() < 1e-15);
    }

    #[test]
    fn solid_cells_and_outside_carry_identity() {
        let dims = GridDims::new([3, 3, 3], 1.0);
        let t = Tensor::isotropic(6.0).unwrap();
        let field = TensorField::uniform(dims, t);
        let mut classes = CellClasses::filled(dims, CellClass::Fluid);
        classes.set([1, 1, 1], CellClass::Solid);
        assert_eq!(field.effective(&classes, [1, 1, 1]), &Matrix3::identity());
        assert_eq!(field.effective(&classes, [0, 1, 1]), t.matrix());
        assert_eq!(field.effective(&classes, [-1, 1, 1]), &Matrix3::identity());
    }
}
