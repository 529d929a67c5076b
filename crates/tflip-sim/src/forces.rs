//! External accelerations applied to the grid velocities (step 5 of §3.4 / §4.3).
use tflip_grid::layout::{velocity_components, Storage};
use tflip_grid::{CellClass, CellClasses, StaggeredVelocity};

/// Add `dt · a(x)` to every stored component, `a` an acceleration field (m/s²).
pub fn add_acceleration(vel: &mut StaggeredVelocity, dt: f64, a: impl Fn([f64; 3]) -> [f64; 3] + Sync) {
    let dims = vel.faces.dims;
    for c in velocity_components(&dims, vel.layout()) {
        for (idx, u) in vel.component_mut(c.storage).iter_mut().enumerate() {
            *u += dt * a(c.lattice.position(idx))[c.comp.index()];
        }
    }
}

/// A static acceleration field (m/s²) sampled once at every stored component: the forces of
/// §5.2.1 and of the emitters are fixed in space, so a step is one multiply-add per sample
/// instead of a position, the field and a component pick ([`add_acceleration`], which
/// gives the same bits).
pub struct SampledAcceleration {
    comps: Vec<(Storage, Vec<f64>)>,
}

impl SampledAcceleration {
    pub fn new(dims: &tflip_grid::GridDims, layout: tflip_grid::Layout, a: impl Fn([f64; 3]) -> [f64; 3] + Sync) -> Self {
        let comps = velocity_components(dims, layout)
            .into_iter()
            .map(|c| (c.storage, (0..c.lattice.len()).map(|idx| a(c.lattice.position(idx))[c.comp.index()]).collect()))
            .collect();
        SampledAcceleration { comps }
    }
    /// `u += dt · a` at every sample.
    pub fn apply(&self, vel: &mut StaggeredVelocity, dt: f64) {
        for (storage, a) in &self.comps {
            let u = vel.component_mut(*storage);
            assert_eq!(u.len(), a.len(), "acceleration sampled on another layout");
            u.iter_mut().zip(a).for_each(|(u, a)| *u += dt * a);
        }
    }
}

/// Gravity, m/s² (a uniform [`add_acceleration`], without evaluating positions).
pub fn gravity(vel: &mut StaggeredVelocity, dt: f64, g: [f64; 3]) {
    for c in velocity_components(&vel.faces.dims, vel.layout()) {
        let du = dt * g[c.comp.index()];
        vel.component_mut(c.storage).iter_mut().for_each(|u| *u += du);
    }
}

/// The radial acceleration field of magnitude `strength` (m/s²) towards `centre` (m) (§5.2.1).
pub fn radial_field(centre: [f64; 3], strength: f64) -> impl Fn([f64; 3]) -> [f64; 3] + Sync {
    move |x| {
        let d = [centre[0] - x[0], centre[1] - x[1], centre[2] - x[2]];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n < 1e-12 {
            [0.0; 3]
        } else {
            d.map(|v| strength * v / n)
        }
    }
}

/// The push of §5.1.4, "uma pressão de 100 N/face imposta nas células superiores", as a
/// pressure (docs/deviations.md S4): `force / h²` pascals held, as a Dirichlet value, in the
/// empty cells right above the top surface of the body — the largest 6-connected group of
/// fluid cells (lowest cell index first on a tie); droplets, streams and puddles apart from it
/// are not pushed. Returns the pressure per cell (Pa; 0 elsewhere).
pub fn top_pressure(classes: &CellClasses, force: f64) -> Vec<f64> {
    let dims = classes.dims;
    let (n, [nx, ny, nz]) = (dims.num_cells(), dims.n());
    let plane = nx * ny;
    // The fluid cells as runs along x, numbered in cell-index order (row after row).
    let extents = classes.row_extents(CellClass::Fluid);
    let runs = extents.all_runs();
    // The 6-connected groups: runs of neighbouring rows (j − 1 and k − 1) that overlap along
    // x touch face to face; union–find over the runs.
    let mut parent: Vec<usize> = (0..runs.len()).collect();
    fn root(parent: &mut [usize], mut r: usize) -> usize {
        while parent[r] != r {
            parent[r] = parent[parent[r]];
            r = parent[r];
        }
        r
    }
    for k in 0..nz {
        for j in 0..ny {
            let row = j + ny * k;
            let earlier = [(j > 0).then(|| row - 1), (k > 0).then(|| row - ny)];
            for other in earlier.into_iter().flatten() {
                let (mine, theirs) = (extents.run_positions(row), extents.run_positions(other));
                let (mut a, mut b) = (mine.start, theirs.start);
                while a < mine.end && b < theirs.end {
                    if runs[a].start < runs[b].end && runs[b].start < runs[a].end {
                        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
                        parent[ra.max(rb)] = ra.min(rb);
                    }
                    if runs[a].end <= runs[b].end {
                        a += 1;
                    } else {
                        b += 1;
                    }
                }
            }
        }
    }
    // The largest group, the one holding the lowest cell index on a tie: runs are in
    // cell-index order and every root is its group's first run, so roots come up in the
    // order of their groups' lowest cells.
    let group: Vec<usize> = (0..runs.len()).map(|r| root(&mut parent, r)).collect();
    let mut size = vec![0usize; runs.len()];
    for (g, run) in group.iter().zip(runs) {
        size[*g] += run.len();
    }
    let best = (0..runs.len()).filter(|&r| group[r] == r).fold(None, |b: Option<usize>, r| match b {
        Some(b) if size[b] >= size[r] => Some(b),
        _ => Some(r),
    });
    let p = force / (dims.h * dims.h);
    let mut out = vec![0.0; n];
    // The cell above each of the body's cells (none above the top layer).
    for row in 0..ny * nz {
        for r in extents.run_positions(row).filter(|&r| Some(group[r]) == best) {
            for i in runs[r].clone().map(|x| nx * row + x).filter(|&i| i + plane < n) {
                if classes.classes[i + plane] == CellClass::Empty {
                    out[i + plane] = p;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use tflip_grid::GridDims;

    /// The push pressure of a breadth-first labelling of the 6-connected fluid groups in
    /// cell-index order (the first group of the largest size wins): on random classes of
    /// several densities (many equal-sized droplets at the lowest, one body at the highest)
    /// and grid shapes, `top_pressure` puts the same pressure in the same cells.
    #[test]
    fn the_push_is_on_the_largest_group_of_a_plain_labelling() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for n in [[6, 5, 7], [1, 6, 5], [7, 1, 1], [9, 8, 6]] {
            let dims = GridDims::new(n, 0.5);
            for density in [0.05, 0.2, 0.4, 0.6, 0.9] {
                let mut c = CellClasses::filled(dims, CellClass::Empty);
                for v in c.classes.iter_mut() {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    let r = (state >> 33) as f64 / (1u64 << 31) as f64;
                    *v = if r < density {
                        CellClass::Fluid
                    } else if r < density + 0.05 {
                        CellClass::Solid
                    } else {
                        CellClass::Empty
                    };
                }
                let mut label = vec![usize::MAX; dims.num_cells()];
                let (mut best, mut best_size) = (usize::MAX, 0);
                for s in 0..dims.num_cells() {
                    if c.classes[s] != CellClass::Fluid || label[s] != usize::MAX {
                        continue;
                    }
                    let (mut queue, mut size) = (std::collections::VecDeque::from([s]), 0);
                    label[s] = s;
                    while let Some(i) = queue.pop_front() {
                        size += 1;
                        for o in [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]] {
                            let cell = dims.cell(i);
                            if let Some(j) = dims.try_index([cell[0] + o[0], cell[1] + o[1], cell[2] + o[2]]) {
                                if c.classes[j] == CellClass::Fluid && label[j] == usize::MAX {
                                    label[j] = s;
                                    queue.push_back(j);
                                }
                            }
                        }
                    }
                    if size > best_size {
                        (best, best_size) = (s, size);
                    }
                }
                let want: Vec<f64> = (0..dims.num_cells())
                    .map(|i| {
                        let cell = dims.cell(i);
                        let below = dims.try_index([cell[0], cell[1], cell[2] - 1]);
                        let pushed = c.classes[i] == CellClass::Empty && below.is_some_and(|b| label[b] == best);
                        if pushed {
                            7.0 / 0.25
                        } else {
                            0.0
                        }
                    })
                    .collect();
                assert_eq!(top_pressure(&c, 7.0), want, "{n:?}, density {density}");
            }
        }
    }

    /// The sampled field adds the same bits as evaluating the field at every step.
    #[test]
    fn sampled_acceleration_is_add_acceleration() {
        let dims = GridDims::new([5, 4, 6], 0.7);
        for layout in [tflip_grid::Layout::Faces, tflip_grid::Layout::FacesEdges, tflip_grid::Layout::FacesEdgesCorners] {
            let mut a = StaggeredVelocity::zeros(dims, layout);
            for c in velocity_components(&dims, layout) {
                for (i, u) in a.component_mut(c.storage).iter_mut().enumerate() {
                    *u = ((i * 7919) % 101) as f64 * 0.013 - 0.6;
                }
            }
            let (mut b, orig) = (a.clone(), a.clone());
            let field = radial_field([1.3, 0.2, 2.9], 9.81);
            add_acceleration(&mut a, 0.01, &field);
            SampledAcceleration::new(&dims, layout, &field).apply(&mut b, 0.01);
            for c in velocity_components(&dims, layout) {
                let (x, y) = (a.component(c.storage), b.component(c.storage));
                assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()), "{:?}", c.storage);
                assert!(x.iter().zip(orig.component(c.storage)).any(|(p, o)| p != o), "the field adds nothing");
            }
        }
    }
}
