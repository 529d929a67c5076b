//! Cell classification: fluid, empty (air) and solid.
use crate::dims::{Cell, GridDims};
use crate::layout::Offset27;

/// What a cell holds. Solid cells carry `T = I` (thesis §5) and static velocity 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CellClass {
    /// Holds at least one particle; its pressure is an unknown.
    Fluid,
    /// Air: Dirichlet `p = 0` (eq. 3.16).
    Empty,
    /// Wall or obstacle: Neumann (eqs. 3.17, 4.10–4.11).
    Solid,
}

/// One class per cell; cells outside the grid are [`CellClass::Solid`].
#[derive(Clone, Debug, PartialEq)]
pub struct CellClasses {
    pub dims: GridDims,
    pub classes: Vec<CellClass>,
}

impl CellClasses {
    /// All cells of one class.
    pub fn filled(dims: GridDims, class: CellClass) -> Self {
        CellClasses { dims, classes: vec![class; dims.num_cells()] }
    }
    /// All fluid, with the outermost layer of cells solid (a closed box).
    pub fn closed_box(dims: GridDims, interior: CellClass) -> Self {
        let mut c = Self::filled(dims, interior);
        for cell in dims.cells() {
            let n = dims.n();
            let on_wall = (0..3).any(|a| cell[a] == 0 || cell[a] as usize == n[a] - 1);
            if on_wall {
                c.set(cell, CellClass::Solid);
            }
        }
        c
    }
    /// The class of a cell; solid outside the grid.
    #[inline]
    pub fn get(&self, c: Cell) -> CellClass {
        match self.dims.try_index(c) {
            Some(i) => self.classes[i],
            None => CellClass::Solid,
        }
    }
    /// The classes of the 3×3×3 block around `c`, by [`Offset27`] index: [`Self::get`] of
    /// each (solid outside the grid), read without bounds arithmetic per cell when the
    /// block lies inside the grid (the assembly reads one per row).
    #[inline]
    pub fn block(&self, c: Cell) -> [CellClass; 27] {
        let n = self.dims.n();
        if (0..3).all(|d| c[d] >= 1 && c[d] + 1 < n[d] as i64) {
            let (sx, sxy) = (self.dims.nx as i64, (self.dims.nx * self.dims.ny) as i64);
            let centre = self.dims.index(c) as i64;
            let block = &self.classes[(centre - 1 - sx - sxy) as usize..=(centre + 1 + sx + sxy) as usize];
            std::array::from_fn(|i| {
                let o = Offset27::new(i).offset();
                block[(1 + sx + sxy + o[0] + o[1] * sx + o[2] * sxy) as usize]
            })
        } else {
            std::array::from_fn(|i| self.get(Offset27::new(i).cell(c)))
        }
    }
    #[inline]
    pub fn is_fluid(&self, c: Cell) -> bool {
        self.get(c) == CellClass::Fluid
    }
    #[inline]
    pub fn is_solid(&self, c: Cell) -> bool {
        self.get(c) == CellClass::Solid
    }
    /// Set the class of an in-grid cell.
    pub fn set(&mut self, c: Cell, class: CellClass) {
        let i = self.dims.index(c);
        self.classes[i] = class;
    }
    /// Per cell row (along x, rows numbered `j + ny k`): the first and one past the last `i`
    /// of the cells of `class` (an empty range for a row without any).
    pub fn row_extents(&self, class: CellClass) -> RowExtents {
        RowExtents::of(&self.dims, &self.classes, |c| *c == class)
    }
    pub fn count(&self, class: CellClass) -> usize {
        self.classes.iter().filter(|&&c| c == class).count()
    }
}

/// Where the cells of one class lie in each cell row along x ([`CellClasses::row_extents`]):
/// per row the runs of such cells and their hull, a finer bound than the bounding box for
/// the walks over the samples that touch them ([`crate::Lattice::runs_touching`]).
#[derive(Clone, Debug, PartialEq)]
pub struct RowExtents {
    nx: usize,
    ny: usize,
    nz: usize,
    /// Per row, the first and one past the last `i` of its cells (the hull of its runs).
    rows: Vec<std::ops::Range<usize>>,
    /// Every row's runs of consecutive cells, maximal (no two touch), in increasing order;
    /// row `r`'s are `runs[first_run[r]..first_run[r + 1]]`.
    runs: Vec<std::ops::Range<usize>>,
    first_run: Vec<usize>,
}

/// Sort `v` by start and join the ranges that overlap or touch: the maximal runs of their
/// union, in increasing order.
pub(crate) fn merge_runs(v: &mut Vec<std::ops::Range<usize>>) {
    v.sort_unstable_by_key(|r| r.start);
    let mut out = 0;
    for i in 0..v.len() {
        let r = v[i].clone();
        if r.is_empty() {
            continue;
        }
        if out > 0 && r.start <= v[out - 1].end {
            v[out - 1].end = v[out - 1].end.max(r.end);
        } else {
            v[out] = r;
            out += 1;
        }
    }
    v.truncate(out);
}

impl RowExtents {
    /// Per cell row: the runs of the cells whose value in `per_cell` (one per cell, in
    /// cell-index order) is `wanted`, and their hull.
    pub fn of<T>(dims: &GridDims, per_cell: &[T], wanted: impl Fn(&T) -> bool) -> RowExtents {
        let nx = dims.nx;
        assert_eq!(per_cell.len(), dims.num_cells(), "row extents: one value per cell");
        let (mut runs, mut first_run) = (Vec::new(), Vec::with_capacity(dims.ny * dims.nz + 1));
        for row in per_cell.chunks(nx) {
            first_run.push(runs.len());
            // First whether the row holds a wanted cell at all, in a pass without an early
            // exit (which the compiler vectorizes): most rows of a sparse scene hold none.
            if !row.iter().fold(false, |any, c| any | wanted(c)) {
                continue;
            }
            let mut start = None;
            for (i, c) in row.iter().enumerate() {
                match (wanted(c), start) {
                    (true, None) => start = Some(i),
                    (false, Some(a)) => {
                        runs.push(a..i);
                        start = None;
                    }
                    _ => {}
                }
            }
            if let Some(a) = start {
                runs.push(a..nx);
            }
        }
        first_run.push(runs.len());
        Self::from_runs(dims.nx, dims.ny, dims.nz, runs, first_run)
    }
    /// The extents of the runs `runs` (row `r`'s at `first_run[r]..first_run[r + 1]`).
    fn from_runs(nx: usize, ny: usize, nz: usize, runs: Vec<std::ops::Range<usize>>, first_run: Vec<usize>) -> RowExtents {
        let rows = first_run
            .windows(2)
            .map(|w| match (runs[w[0]..w[1]].first(), runs[w[0]..w[1]].last()) {
                (Some(a), Some(b)) => a.start..b.end,
                _ => 0..0,
            })
            .collect();
        RowExtents { nx, ny, nz, rows, runs, first_run }
    }
    /// The extents of the cells at most one cell away, along each axis, from a cell of these
    /// (the 3×3×3 blocks around them, inside the grid): per row, the union of the runs of
    /// the rows `(j ± 1, k ± 1)`, each one cell wider on each side.
    pub fn dilated(&self) -> RowExtents {
        let (ny, nz) = (self.ny as i64, self.nz as i64);
        let (mut runs, mut first_run, mut row) = (Vec::new(), Vec::with_capacity(self.rows.len() + 1), Vec::new());
        for k in 0..nz {
            for j in 0..ny {
                first_run.push(runs.len());
                row.clear();
                for kk in k - 1..=k + 1 {
                    for jj in j - 1..=j + 1 {
                        row.extend(self.runs(jj, kk).iter().map(|r| r.start.saturating_sub(1)..(r.end + 1).min(self.nx)));
                    }
                }
                merge_runs(&mut row);
                runs.extend_from_slice(&row);
            }
        }
        first_run.push(runs.len());
        Self::from_runs(self.nx, self.ny, self.nz, runs, first_run)
    }
    /// Smallest and largest cell coordinates of the cells (inclusive), `None` if there are
    /// none.
    pub fn bounding_box(&self) -> Option<(Cell, Cell)> {
        let mut lo = [i64::MAX; 3];
        let mut hi = [i64::MIN; 3];
        for (r, x) in self.rows.iter().enumerate().filter(|(_, x)| !x.is_empty()) {
            let (j, k) = ((r % self.ny) as i64, (r / self.ny) as i64);
            lo = [lo[0].min(x.start as i64), lo[1].min(j), lo[2].min(k)];
            hi = [hi[0].max(x.end as i64 - 1), hi[1].max(j), hi[2].max(k)];
        }
        (lo[0] <= hi[0]).then_some((lo, hi))
    }
    /// The hull of the cells of row `(j, k)` (an empty range outside the grid).
    #[inline]
    pub fn row(&self, j: i64, k: i64) -> std::ops::Range<usize> {
        match self.row_index(j, k) {
            Some(r) => self.rows[r].clone(),
            None => 0..0,
        }
    }
    /// The runs of consecutive cells of row `(j, k)`, in increasing order (none outside the
    /// grid).
    #[inline]
    pub fn runs(&self, j: i64, k: i64) -> &[std::ops::Range<usize>] {
        match self.row_index(j, k) {
            Some(r) => &self.runs[self.run_positions(r)],
            None => &[],
        }
    }
    /// Every row's runs, row after row (rows numbered `j + ny k`), each row's in increasing
    /// order: for walks that number the runs (row `r`'s are at [`Self::run_positions`]).
    pub fn all_runs(&self) -> &[std::ops::Range<usize>] {
        &self.runs
    }
    /// Where row `r` (`j + ny k`)'s runs lie in [`Self::all_runs`].
    #[inline]
    pub fn run_positions(&self, r: usize) -> std::ops::Range<usize> {
        self.first_run[r]..self.first_run[r + 1]
    }
    #[inline]
    fn row_index(&self, j: i64, k: i64) -> Option<usize> {
        (j >= 0 && k >= 0 && (j as usize) < self.ny && (k as usize) < self.nz).then(|| j as usize + self.ny * k as usize)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Each cell of `dims` drawn with probability `density` (a linear congruential stream
    /// from `state`): the sets the run tests walk.
    pub(crate) fn random_cells(dims: &GridDims, density: f64, state: &mut u64) -> Vec<bool> {
        (0..dims.num_cells())
            .map(|_| {
                *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((*state >> 33) as f64 / (1u64 << 31) as f64) < density
            })
            .collect()
    }

    /// `block` is `get` at each of the 27 offsets, for every cell of grids with 1, 2, 3 and
    /// more cells per axis (blocks inside, on the border and straddling it).
    #[test]
    fn a_block_is_get_at_its_offsets() {
        for n in [[5, 4, 6], [3, 3, 3], [1, 2, 7], [2, 1, 1]] {
            let dims = GridDims::new(n, 1.0);
            let mut c = CellClasses::filled(dims, CellClass::Empty);
            for (i, v) in c.classes.iter_mut().enumerate() {
                *v = [CellClass::Fluid, CellClass::Empty, CellClass::Solid][(i * 7 + i / 3) % 3];
            }
            for cell in dims.cells() {
                let want: [CellClass; 27] = std::array::from_fn(|i| c.get(Offset27::new(i).cell(cell)));
                assert_eq!(c.block(cell), want, "{n:?}: {cell:?}");
            }
        }
    }

    /// The row extents, their runs and the bounding box derived from them are those of a
    /// walk over every cell, for sparse and dense patterns (and none).
    #[test]
    fn row_extents_runs_and_bounding_box_match_a_walk_over_the_cells() {
        let dims = GridDims::new([7, 5, 6], 1.0);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for density in [0.0, 0.02, 0.3, 1.0] {
            let mut c = CellClasses::filled(dims, CellClass::Empty);
            for v in c.classes.iter_mut() {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                if ((state >> 33) as f64 / (1u64 << 31) as f64) < density {
                    *v = CellClass::Fluid;
                }
            }
            let (mut lo, mut hi) = ([i64::MAX; 3], [i64::MIN; 3]);
            for cell in dims.cells().filter(|x| c.get(*x) == CellClass::Fluid) {
                for d in 0..3 {
                    lo[d] = lo[d].min(cell[d]);
                    hi[d] = hi[d].max(cell[d]);
                }
            }
            let rows = c.row_extents(CellClass::Fluid);
            assert_eq!(rows.bounding_box(), (lo[0] <= hi[0]).then_some((lo, hi)), "density {density}");
            for k in 0..6 {
                for j in 0..5 {
                    let fluid: Vec<usize> = (0..7).filter(|&i| c.get([i as i64, j, k]) == CellClass::Fluid).collect();
                    let want = fluid.first().map_or(0..0, |a| *a..fluid.last().unwrap() + 1);
                    assert_eq!(rows.row(j, k), want, "density {density}, row ({j}, {k})");
                    // The runs hold exactly the fluid cells, and no two touch.
                    let runs = rows.runs(j, k);
                    assert_eq!(runs.iter().flat_map(|r| r.clone()).collect::<Vec<_>>(), fluid, "density {density}, row ({j}, {k})");
                    assert!(runs.windows(2).all(|w| w[0].end < w[1].start), "density {density}, row ({j}, {k}): {runs:?}");
                }
            }
            assert_eq!(rows.row(-1, 0), 0..0);
            assert_eq!(rows.row(0, 6), 0..0);
            assert!(rows.runs(-1, 0).is_empty() && rows.runs(0, 6).is_empty());
        }
    }

    /// The dilated extents are the extents of the cells within one cell (3×3×3 blocks,
    /// clipped to the grid) of the given ones, for sparse and dense patterns (and none), on a
    /// grid one cell wide along an axis too.
    #[test]
    fn dilated_extents_are_the_extents_of_the_dilated_cells() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        for n in [[7, 5, 6], [1, 4, 3], [6, 1, 2]] {
            let dims = GridDims::new(n, 1.0);
            for density in [0.0, 0.01, 0.05, 0.3, 1.0] {
                let wanted = random_cells(&dims, density, &mut state);
                let near: Vec<bool> =
                    dims.cells().map(|c| (0..27).any(|o| dims.try_index(Offset27::new(o).cell(c)).is_some_and(|i| wanted[i]))).collect();
                let got = RowExtents::of(&dims, &wanted, |w| *w).dilated();
                assert_eq!(got, RowExtents::of(&dims, &near, |w| *w), "{n:?}, density {density}");
            }
        }
    }
}
