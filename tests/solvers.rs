//! Every solver against the direct LU on the same systems, and the typed failures.
mod common;
use common::{box_classes, Rng};
use tflip::grid::{GridDims, TensorField};
use tflip::linsolve::{CsrMatrix, SolveError, SolverKind, SolverParams};
use tflip::ops::{Method, OpContext};
use tflip::projection::assemble;

const REL_TOL: f64 = 1e-12;
/// Cross-solver tier: two solutions with relative residual ≤ 1e-12 of systems with
/// condition numbers ~1e3–1e5 differ by at most ~cond × 1e-12 relative.
const AGREEMENT_TOL: f64 = 1e-6;

fn system(method: Method, field: &TensorField, dims: GridDims) -> CsrMatrix {
    let classes = box_classes(dims, 7);
    assemble(method, &OpContext::new(&classes, field)).matrix
}

/// The face + edge system of an `n`³ box with a random SPD tensor per cell (eigenvalues in
/// [0.05, 3]).
fn random_face_edge_system(n: usize, seed: u64) -> CsrMatrix {
    let dims = GridDims::new([n, n, n], 1.0);
    let mut rng = Rng::new(seed);
    let field = TensorField::from_fn(dims, |_| rng.spd(0.05, 3.0));
    system(Method::FaceEdge, &field, dims)
}

fn rhs(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    (0..n).map(|_| rng.range(-1.0, 1.0)).collect()
}

fn rel_diff(x: &[f64], y: &[f64]) -> f64 {
    let num = x.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    num / y.iter().map(|b| b * b).sum::<f64>().sqrt()
}

fn check_against_lu(name: &str, a: &CsrMatrix, kinds: &[SolverKind]) {
    let b = rhs(a.nrows, 17);
    let mut x_lu = vec![0.0; a.nrows];
    let lu = SolverKind::SparseLu.build(SolverParams::default()).solve(a, &b, &mut x_lu).unwrap();
    assert!(lu.rel_residual <= 1e-12, "{name}: LU residual {:e}", lu.rel_residual);
    for &k in kinds {
        let s = k.build(SolverParams { rel_tol: REL_TOL, max_iters: 5000 });
        let mut x = vec![0.0; a.nrows];
        let info = s.solve(a, &b, &mut x).unwrap_or_else(|e| panic!("{name} {}: {e}", k.name()));
        let d = rel_diff(&x, &x_lu);
        assert!(info.rel_residual <= REL_TOL, "{name} {}: residual {:e}", k.name(), info.rel_residual);
        assert!(d <= AGREEMENT_TOL, "{name} {}: differs from LU by {d:e}", k.name());
    }
}

#[test]
fn iterative_solvers_agree_with_lu() {
    let dims = GridDims::new([9, 9, 9], 1.0);
    let mut rng = Rng::new(2);
    let rotated = TensorField::from_fn(dims, |_| rng.spd(0.05, 3.0));
    let aligned = TensorField::from_fn(dims, |_| rng.diagonal(0.01, 6.0));
    // Unsymmetric systems: BiCGSTAB only.
    let bicgstab = [SolverKind::BicgstabIlu0, SolverKind::BicgstabMilu0];
    check_against_lu("face-edge rotated", &system(Method::FaceEdge, &rotated, dims), &bicgstab);
    check_against_lu("face axis-aligned", &system(Method::FACE, &aligned, dims), &bicgstab);
    // Symmetric positive definite systems: all of them.
    let all = [SolverKind::BicgstabIlu0, SolverKind::BicgstabMilu0, SolverKind::PcgIc0, SolverKind::PcgJacobi, SolverKind::PcgMilu0];
    check_against_lu("face-edge axis-aligned", &system(Method::FaceEdge, &aligned, dims), &all);
    check_against_lu("faces-only axis-aligned", &system(Method::FacesOnly, &aligned, dims), &all);
    check_against_lu("isotropic", &system(Method::Isotropic, &rotated, dims), &all);
}

#[test]
fn too_few_iterations_is_no_convergence() {
    let dims = GridDims::new([10, 10, 10], 1.0);
    let a = system(Method::FaceEdge, &TensorField::identity(dims), dims);
    let b = rhs(a.nrows, 5);
    for k in [SolverKind::BicgstabIlu0, SolverKind::BicgstabMilu0, SolverKind::PcgIc0, SolverKind::PcgJacobi, SolverKind::PcgMilu0] {
        let mut x = vec![0.0; a.nrows];
        match k.build(SolverParams { rel_tol: 1e-12, max_iters: 2 }).solve(&a, &b, &mut x) {
            Err(SolveError::NoConvergence { iterations, rel_residual, .. }) => {
                assert_eq!(iterations, 2, "{}", k.name());
                assert!(rel_residual > 1e-12);
            }
            other => panic!("{}: expected NoConvergence, got {other:?}", k.name()),
        }
    }
}

/// PCG on a non-SPD system must not return success unless its true residual is reached.
#[test]
fn pcg_on_an_indefinite_system_fails_loudly() {
    let dims = GridDims::new([9, 9, 9], 1.0);
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let t = common::eig([1.0, 0.01, 0.01], [r, r, 0.0], [0.0, 0.0, 1.0]);
    let a = system(Method::FACE, &TensorField::uniform(dims, t), dims);
    let b = rhs(a.nrows, 3);
    for k in [SolverKind::PcgIc0, SolverKind::PcgJacobi, SolverKind::PcgMilu0] {
        let mut x = vec![0.0; a.nrows];
        let out = k.build(SolverParams { rel_tol: 1e-10, max_iters: 3000 }).solve(&a, &b, &mut x);
        match out {
            Err(_) => {}
            Ok(info) => assert!(a.rel_residual(&x, &b) <= 1e-10, "{}: Ok with residual {:e}", k.name(), info.rel_residual),
        }
    }
}

#[test]
fn non_finite_input_is_reported() {
    let dims = GridDims::new([6, 6, 6], 1.0);
    let a = system(Method::FaceEdge, &TensorField::identity(dims), dims);
    let mut b = rhs(a.nrows, 1);
    b[3] = f64::NAN;
    for k in SolverKind::ALL {
        let mut x = vec![0.0; a.nrows];
        let out = k.build(SolverParams::default()).solve(&a, &b, &mut x);
        assert!(matches!(out, Err(SolveError::NonFinite { .. })), "{}: got {out:?}", k.name());
    }
}

#[test]
fn dimension_mismatch_is_reported() {
    let dims = GridDims::new([5, 5, 5], 1.0);
    let a = system(Method::FaceEdge, &TensorField::identity(dims), dims);
    let b = vec![1.0; a.nrows + 1];
    for k in SolverKind::ALL {
        let mut x = vec![0.0; a.nrows];
        let out = k.build(SolverParams::default()).solve(&a, &b, &mut x);
        assert!(matches!(out, Err(SolveError::Dimension(_))), "{}: got {out:?}", k.name());
    }
}

/// A warm start converges to the same solution, from the exact solution in no iteration,
/// from a nearby guess in fewer iterations than from zero; a non-finite guess is ignored.
#[test]
fn warm_start_reaches_the_same_solution_with_fewer_iterations() {
    let dims = GridDims::new([12, 12, 12], 1.0);
    let field = TensorField::identity(dims);
    for (method, kind) in [
        (Method::FaceEdge, SolverKind::BicgstabIlu0),
        (Method::FaceEdge, SolverKind::BicgstabMilu0),
        (Method::Isotropic, SolverKind::PcgIc0),
    ] {
        let a = system(method, &field, dims);
        let b = rhs(a.nrows, 5);
        let s = kind.build(SolverParams { rel_tol: 1e-10, max_iters: 5000 });
        let mut cold = vec![0.0; a.nrows];
        let c = s.solve(&a, &b, &mut cold).unwrap();
        let mut exact = cold.clone();
        let w0 = s.solve_from_guess(&a, &b, &mut exact).unwrap();
        assert_eq!(w0.iterations, 0, "{method}: the converged solution needs no iteration");
        let mut rng = Rng::new(8);
        let mut near: Vec<f64> = cold.iter().map(|v| v * (1.0 + 1e-4 * rng.range(-1.0, 1.0))).collect();
        let w = s.solve_from_guess(&a, &b, &mut near).unwrap();
        assert!(w.iterations < c.iterations, "{method}: warm {} vs cold {} iterations", w.iterations, c.iterations);
        assert!(w.rel_residual <= 1e-10 && rel_diff(&near, &cold) < 1e-6);
        let mut bad = vec![f64::NAN; a.nrows];
        let nb = s.solve_from_guess(&a, &b, &mut bad).unwrap();
        assert_eq!(nb.iterations, c.iterations, "{method}: a NaN guess must fall back to the cold start");
        assert_eq!(bad, cold);
    }
}

/// The AMG-preconditioned solvers against LU on every method's systems, on a box big enough
/// for a real hierarchy (≥ 2 levels: the multigrid is exercised, not just its coarse LU).
#[test]
fn amg_solvers_agree_with_lu_on_every_method() {
    let dims = GridDims::new([16, 16, 16], 1.0);
    let classes = box_classes(dims, 14);
    let mut rng = Rng::new(4);
    let rotated = TensorField::from_fn(dims, |_| rng.spd(0.05, 3.0));
    let aligned = TensorField::from_fn(dims, |_| rng.diagonal(0.01, 6.0));
    let planar = TensorField::uniform(dims, common::eig([1.0, 1.0, 1e-3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]));
    let sys = |m: Method, f: &TensorField| assemble(m, &OpContext::new(&classes, f)).matrix;
    for (name, a, spd) in [
        ("face-edge rotated", sys(Method::FaceEdge, &rotated), false),
        ("face-edge planar 1e-3", sys(Method::FaceEdge, &planar), true),
        ("face-edge axis-aligned", sys(Method::FaceEdge, &aligned), true),
        ("faces-only axis-aligned", sys(Method::FacesOnly, &aligned), true),
        ("face axis-aligned", sys(Method::FACE, &aligned), false),
        ("isotropic", sys(Method::Isotropic, &rotated), true),
    ] {
        let levels = tflip::linsolve::Amg::new(&a).unwrap_or_else(|e| panic!("{name}: {e}")).sizes();
        assert!(levels.len() >= 2, "{name}: hierarchy {levels:?} has no coarse level");
        let kinds: &[SolverKind] = if spd { &[SolverKind::BicgstabAmg, SolverKind::PcgAmg] } else { &[SolverKind::BicgstabAmg] };
        check_against_lu(name, &a, kinds);
    }
}

#[test]
fn amg_refuses_a_non_positive_diagonal_with_a_typed_error() {
    let dims = GridDims::new([12, 12, 12], 1.0);
    let mut a = system(Method::Isotropic, &TensorField::identity(dims), dims);
    let p = a.row_ptr[5] + a.col_idx[a.row_ptr[5]..a.row_ptr[6]].iter().position(|&c| c == 5).unwrap();
    a.vals[p] = -1.0;
    let b = rhs(a.nrows, 2);
    for k in [SolverKind::BicgstabAmg, SolverKind::PcgAmg] {
        let mut x = vec![0.0; a.nrows];
        let out = k.build(SolverParams::default()).solve(&a, &b, &mut x);
        assert!(matches!(out, Err(SolveError::Factorization(_))), "{}: got {out:?}", k.name());
    }
}

#[test]
fn amg_solves_give_the_same_bits_for_1_and_2_threads() {
    let a = random_face_edge_system(18, 6);
    let b = rhs(a.nrows, 9);
    let run = |t: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap().install(|| {
            let mut x = vec![0.0; a.nrows];
            let info = SolverKind::BicgstabAmg.build(SolverParams { rel_tol: 1e-10, max_iters: 500 }).solve(&a, &b, &mut x).unwrap();
            (info.iterations, x.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
        })
    };
    assert_eq!(run(1), run(2));
}

/// The AMG cycle runs in `f32`, whose range (1e-38 … 3e38) is far narrower than `f64`'s: a
/// right-hand side scaled by 2^-133 (1e-40) or 2^130 (1e39) must still be solved, in the same
/// iterations and with the same bits scaled (the cycle is linear, and a power-of-two scaling
/// is exact); so must the matrix scaled by 2^-140 or 2^140 (`A' = s A`: the solution `x / s`,
/// bit for bit, the hierarchy being built from `A'` brought back to `A`'s range).
#[test]
fn amg_solves_a_system_at_any_scale() {
    let dims = GridDims::new([14, 14, 14], 1.0);
    let isotropic = system(Method::Isotropic, &TensorField::identity(dims), dims);
    let params = SolverParams { rel_tol: 1e-10, max_iters: 200 };
    for (a, k) in [(random_face_edge_system(16, 3), SolverKind::BicgstabAmg), (isotropic, SolverKind::PcgAmg)] {
        assert!(tflip::linsolve::Amg::new(&a).unwrap().sizes().len() >= 2, "{}: the cycle must have a level", k.name());
        let b = rhs(a.nrows, 5);
        let mut x = vec![0.0; a.nrows];
        let base = k.build(params).solve(&a, &b, &mut x).unwrap_or_else(|e| panic!("{}: {e}", k.name()));
        for scale in [2f64.powi(-133), 2f64.powi(130)] {
            let bs: Vec<f64> = b.iter().map(|v| v * scale).collect();
            let mut xs = vec![0.0; a.nrows];
            let info = k.build(params).solve(&a, &bs, &mut xs).unwrap_or_else(|e| panic!("{} at scale {scale:e}: {e}", k.name()));
            assert_eq!(info.iterations, base.iterations, "{} at scale {scale:e}", k.name());
            assert!(xs.iter().zip(&x).all(|(p, q)| *p == q * scale), "{} at scale {scale:e}: not the scaled solution", k.name());
        }
        for scale in [2f64.powi(-140), 2f64.powi(140)] {
            let as_ = CsrMatrix { vals: a.vals.iter().map(|v| v * scale).collect(), ..a.clone() };
            let mut xs = vec![0.0; a.nrows];
            let info = k.build(params).solve(&as_, &b, &mut xs).unwrap_or_else(|e| panic!("{}, matrix at scale {scale:e}: {e}", k.name()));
            assert_eq!(info.iterations, base.iterations, "{}, matrix at scale {scale:e}", k.name());
            assert!(xs.iter().zip(&x).all(|(p, q)| *p == q / scale), "{}, matrix at scale {scale:e}: not the solution / scale", k.name());
        }
    }
}

/// The Krylov solvers around an AMG multiply by its finest level's compact copy of the
/// matrix instead of making their own: that copy's product is the matrix's, bit for bit.
#[test]
fn the_amg_fine_operator_is_the_system_matrix() {
    let a = random_face_edge_system(30, 8);
    let x = rhs(a.nrows, 4);
    let amg = tflip::linsolve::Amg::new(&a).unwrap();
    assert!(amg.sizes().len() > 2, "a hierarchy of more than one level: {:?}", amg.sizes());
    let (mut y, mut want) = (vec![0.0; a.nrows], vec![0.0; a.nrows]);
    amg.fine_operator().expect("the finest level's compact copy").mul_vec(&x, &mut y);
    a.mul_vec(&x, &mut want);
    assert!(y.iter().zip(&want).all(|(p, q)| p.to_bits() == q.to_bits()));
}

/// The multigrid property: PCG + AMG needs nearly the same number of iterations as the grid
/// is refined (8× the unknowns per doubling), on the isotropic Poisson matrix and on
/// strongly anisotropic ones (a planar field with λ = 1e-3 and 1e-5 across the layers, a
/// rotated linear field). IC(0) on the same systems needs at least 1.8× more iterations at
/// 48³ than at 12³ (it must: the sizes are then large enough to tell the two apart; it runs
/// only that far, a cap of 1.8× its 12³ count).
#[test]
fn amg_iterations_stay_nearly_flat_as_the_grid_is_refined() {
    let planar = |l: f64| common::eig([1.0, 1.0, l], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let linear = common::eig([1.0, 0.01, 0.01], [s, s, 0.0], [-s, s, 0.0]);
    let cases: [(&str, Method, tflip::grid::Tensor); 4] = [
        ("isotropic", Method::Isotropic, tflip::grid::Tensor::IDENTITY),
        ("face-edge planar 1e-3", Method::FaceEdge, planar(1e-3)),
        ("face-edge planar 1e-5", Method::FaceEdge, planar(1e-5)),
        ("face-edge rotated linear 1e-2", Method::FaceEdge, linear),
    ];
    for (name, method, t) in cases {
        let solve = |n: usize, kind: SolverKind, max_iters: usize| {
            let dims = GridDims::new([n, n, n], 1.0);
            let classes = box_classes(dims, n as i64 - 2);
            let a = assemble(method, &OpContext::new(&classes, &TensorField::uniform(dims, t))).matrix;
            let b = rhs(a.nrows, 3);
            let mut x = vec![0.0; a.nrows];
            kind.build(SolverParams { rel_tol: 1e-10, max_iters }).solve(&a, &b, &mut x).map(|i| i.iterations)
        };
        let amg: Vec<usize> =
            [12, 24, 48].iter().map(|&n| solve(n, SolverKind::PcgAmg, 2000).unwrap_or_else(|e| panic!("{name} {n}³: {e}"))).collect();
        let ic0_small = solve(12, SolverKind::PcgIc0, 2000).unwrap();
        let ic0_large = solve(48, SolverKind::PcgIc0, (1.8 * ic0_small as f64) as usize);
        eprintln!("{name}: PCG+AMG {amg:?}, PCG+IC(0) {ic0_small} at 12³, {ic0_large:?} at 48³");
        assert!(
            matches!(ic0_large, Err(SolveError::NoConvergence { .. })),
            "{name}: IC(0) {ic0_small} → {ic0_large:?} does not grow: the sizes tell nothing"
        );
        assert!(amg[2] <= 25, "{name}: {} AMG iterations at 48³ ({amg:?})", amg[2]);
        assert!(amg[2] as f64 <= 1.5 * amg[0] as f64, "{name}: AMG iterations grow with the grid: {amg:?}");
    }
}

/// MILU(0) against ILU(0) under refinement (12³ → 24³, BiCGSTAB to 1e-10 from zero). On the
/// 7-point Laplacian, an M-matrix, the modified factorization lowers the preconditioned
/// condition number from O(h⁻²) to O(h⁻¹) (Gustafsson 1978): fewer iterations, and a count
/// that grows more slowly as the grid is refined. On a strongly anisotropic face + edge
/// system (uniform planar λ3 = 1e-3) moving nearly all of the dropped fill (τ → 1) costs
/// more iterations than ILU(0) (τ = 0.97: 303 against 199 at 24³); τ = 0.9 must not.
#[test]
fn milu_needs_fewer_iterations_than_ilu_and_they_grow_more_slowly_with_the_grid() {
    // (ILU(0), MILU(0)) iterations on one assembled system.
    let iterations = |n: usize, method: Method, field: TensorField| {
        let dims = GridDims::new([n, n, n], 1.0);
        let a = assemble(method, &OpContext::new(&box_classes(dims, n as i64 - 2), &field)).matrix;
        let b = rhs(a.nrows, 3);
        [SolverKind::BicgstabIlu0, SolverKind::BicgstabMilu0].map(|kind| {
            let mut x = vec![0.0; a.nrows];
            kind.build(SolverParams { rel_tol: 1e-10, max_iters: 5000 }).solve(&a, &b, &mut x).unwrap().iterations as f64
        })
    };
    let [c12, c24] = [12, 24].map(|n| iterations(n, Method::Isotropic, TensorField::identity(GridDims::new([n, n, n], 1.0))));
    let (ilu, milu) = ([c12[0], c24[0]], [c12[1], c24[1]]);
    assert!(milu[1] < ilu[1], "7-point 24³: MILU(0) {} iterations, ILU(0) {}", milu[1], ilu[1]);
    let growth = |c: [f64; 2]| c[1] / c[0];
    assert!(growth(milu) < growth(ilu), "growth 12³ → 24³: MILU(0) {milu:?}, ILU(0) {ilu:?}");
    let planar = TensorField::uniform(GridDims::new([24, 24, 24], 1.0), common::eig([1.0, 1.0, 1e-3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]));
    let [i, m] = iterations(24, Method::FaceEdge, planar);
    assert!(m <= i, "face + edge planar 24³: MILU(0) {m} iterations, ILU(0) {i}");
}
