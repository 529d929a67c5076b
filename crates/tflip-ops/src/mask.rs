//! 27-weight T-Laplacian masks (eqs. 3.7–3.12 and 4.7–4.9), 1/m².
//!
//! Weights are indexed by the offset of the cell from the centre, numbered by
//! [`Offset27`] (dk fastest; the centre is 13), as in `tflip mask`.
//!
//! For the consistent methods the mask of a cell is computed as the divergence (eq. 3.10 or
//! 4.12) of the T-gradients (eqs. 4.3, 4.5) at its surface points, which is exactly what the
//! thesis's unit pulses (eq. 4.7) extract, since every operator is linear. The face method's
//! mask is the Φ-mapped 36-face pulse mask of chapter 3.
use crate::divergence::surface_terms;
use crate::gradient::raw_gradient_each;
use crate::method::{MaskScale, Method};
use crate::point::{BlockView, CellView, ComponentStatus, OpContext};
use nalgebra::Matrix3;
pub use tflip_grid::Offset27;
use tflip_grid::{offset, Axis, Cell, CellClass};

/// Index of the mask's centre weight.
pub const CENTRE: usize = Offset27::CENTRE.index();

/// The mask of cell `c` under the current cell classes, before boundary folding.
///
/// For consistent methods this already contains every boundary rule: Neumann points drop
/// out, solid neighbours get zero weight, empty neighbours keep a weight that multiplies
/// `p = 0`. For the face method it depends on the tensors only.
pub fn cell_mask(method: Method, ctx: &OpContext, c: Cell) -> [f64; 27] {
    match method {
        Method::Face(reading) => face_pulse_mask(ctx, c, reading.mask_scale),
        _ => composed_mask(method, ctx, c),
    }
}

/// Divergence ∘ T-gradient at cell `c`, restricted to free (non-Neumann) components.
/// Runs on a copy of the cell's 3x3x3 block (same definitions, local lookups).
fn composed_mask(method: Method, ctx: &OpContext, c: Cell) -> [f64; 27] {
    let block = BlockView::new(ctx, c);
    let ctx = &block;
    let mut m = [0.0; 27];
    let (terms, n) = surface_terms(method, ctx.h(), c);
    // Σ_terms coef T_m[comp][·] ∇q = Σ_points Σ_d (Σ_comps coef T_m[comp][d]) ∇_d q: by
    // linearity each point's raw gradient is generated once (an edge's two terms share it).
    let mut k = 0;
    while k < n {
        let point = terms[k].point;
        let mut end = k;
        while end < n && terms[end].point == point {
            end += 1;
        }
        let mut free = [(Axis::X, 0.0); 3];
        let mut nfree = 0;
        for t in &terms[k..end] {
            if t.active(ctx) && t.point.status(ctx, t.comp) == ComponentStatus::Free {
                free[nfree] = (t.comp, t.coef);
                nfree += 1;
            }
        }
        let free = &free[..nfree];
        k = end;
        if free.is_empty() {
            continue;
        }
        let t_m = if method == Method::Isotropic { Matrix3::identity() } else { point.tensor(ctx) };
        for d in Axis::ALL {
            let s: f64 = free.iter().map(|(comp, coef)| coef * t_m[(comp.index(), d.index())]).sum();
            if s != 0.0 {
                raw_gradient_each(method, ctx, &point, d, &mut |cell, w| {
                    m[Offset27::between(c, cell).expect("a mask stays in its block").index()] += s * w;
                });
            }
        }
    }
    m
}

/// Chapter 3 (linear in the six neighbours' tensors): apply the T-Laplacian of eq. 3.6 (cell T-gradients of eq. 3.5 at the six
/// neighbours, from face values) to unit pulses on the 36 faces, and map face weights to
/// cells with Φ (eq. 3.11): half to each incident cell inside the 3x3x3 block, all of it to
/// the only one inside.
pub fn face_pulse_mask(ctx: &impl CellView, c: Cell, scale: MaskScale) -> [f64; 27] {
    let h = ctx.h();
    let mut m = [0.0; 27];
    let in_block = |o: [i64; 3]| o.iter().all(|v| v.abs() <= 1);
    // Φ-mapped face value of the face between block offsets `lo` and `lo + e_d`, times w.
    let add_face = |m: &mut [f64; 27], lo: [i64; 3], d: Axis, w: f64| {
        let hi = offset(lo, d.unit());
        match (in_block(lo), in_block(hi)) {
            (true, true) => {
                m[Offset27::of(lo).index()] += 0.5 * w;
                m[Offset27::of(hi).index()] += 0.5 * w;
            }
            (true, false) => m[Offset27::of(lo).index()] += w,
            (false, true) => m[Offset27::of(hi).index()] += w,
            (false, false) => unreachable!("a neighbour's face always touches the block"),
        }
    };
    for a in Axis::ALL {
        for s in [1i64, -1] {
            let e = a.unit();
            let nb = [s * e[0], s * e[1], s * e[2]];
            let t = ctx.tensor(offset(c, nb));
            // Laplacian weight of G_a(nb): ±1/(2h); G_a = (1/h) Σ_d T[a][d] (q⁺_d − q⁻_d).
            let outer = s as f64 / (2.0 * h);
            for d in Axis::ALL {
                let w = outer * t[(a.index(), d.index())] / h;
                if w == 0.0 {
                    continue;
                }
                let below = offset(nb, [-d.unit()[0], -d.unit()[1], -d.unit()[2]]);
                add_face(&mut m, nb, d, w); // upper face of nb along d
                add_face(&mut m, below, d, -w); // lower face of nb along d
            }
        }
    }
    let k = match scale {
        MaskScale::Classical => 4.0,
        MaskScale::Literal => 1.0,
    };
    m.map(|v| v * k)
}

/// Apply the cell boundary conditions to a mask: empty neighbours are dropped (Dirichlet
/// `p = 0`, eq. 3.16) and solid neighbours' weights are added to the centre (the Neumann
/// ghost `p_solid = p_centre`; a no-op for consistent methods, whose solid weights are 0).
pub fn fold_boundary(mask: &[f64; 27], ctx: &impl CellView, c: Cell) -> [f64; 27] {
    fold_boundary_by(mask, &std::array::from_fn(|i| ctx.class(Offset27::new(i).cell(c))))
}

/// [`fold_boundary`] with the block's classes given (by [`Offset27`] index, as
/// [`tflip_grid::CellClasses::block`] reads them).
pub fn fold_boundary_by(mask: &[f64; 27], classes: &[CellClass; 27]) -> [f64; 27] {
    let mut out = *mask;
    for i in 0..27 {
        if i == CENTRE {
            continue;
        }
        match classes[i] {
            CellClass::Fluid => {}
            CellClass::Empty => out[i] = 0.0,
            CellClass::Solid => {
                out[CENTRE] += out[i];
                out[i] = 0.0;
            }
        }
    }
    out
}
