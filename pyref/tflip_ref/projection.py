"""T-Poisson assembly, solve and projection (the same conventions as the Rust side:
A = -(T-Laplacian) on fluid cells, A p~ = -d, p~ = dt p / rho, u <- u - G p~)."""
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .grid import EMPTY, FLUID, SOLID, Grid
from .operators import (NEUMANN, blocks, divergence_matrix, face_method_rows, gradient_matrix, uses_edges)

METHODS = ("face-edge", "faces-only", "face", "face-literal", "isotropic")


def assemble(grid, method):
    """Returns (A over fluid unknowns, unknown cell indices, G, D, status)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}, expected one of {METHODS}")
    G, status = gradient_matrix(grid, method)
    D = divergence_matrix(grid, method)
    cells = grid.cells()
    unknown = np.flatnonzero(grid.klass(cells) == FLUID)
    if method.startswith("face") and method not in ("face-edge", "faces-only"):
        fluid, rows, nb, vals = face_method_rows(grid, literal=(method == "face-literal"))
        cls = grid.klass(nb)
        centre = grid.index(fluid[rows])
        # Fold: solid (and outside) weights onto the centre, empty dropped (p = 0).
        col_cell = np.where(cls == SOLID, centre, grid.index(np.where(cls[:, None] == SOLID, 0, nb)))
        keep = cls != EMPTY
        pos = -np.ones(grid.num_cells, dtype=np.int64)
        pos[unknown] = np.arange(len(unknown))
        L = sp.coo_matrix((vals[keep], (rows[keep], pos[col_cell[keep]])), shape=(len(unknown),) * 2).tocsr()
    else:
        L = (D[unknown] @ G)[:, unknown]
    A = (-L).tocsr()
    A.sum_duplicates()
    A.eliminate_zeros()
    A.sort_indices()
    return A, unknown, G, D, status


def velocity_vector(grid, method, faces, edges):
    parts = [np.asarray(f, dtype=np.float64).ravel() for f in faces]
    if uses_edges(method):
        parts += [np.asarray(e, dtype=np.float64).ravel() for e in edges]
    return np.concatenate(parts)


def split_velocity(grid, method, u):
    sizes = [len(at) for _, _, _, at in blocks(grid, method)]
    out = np.split(u, np.cumsum(sizes)[:-1])
    return out[:3], out[3:]


def solve(A, b, solver="direct", rtol=1e-12):
    if solver == "direct":
        return spla.spsolve(A.tocsc(), b)
    if solver == "bicgstab-ilu":
        ilu = spla.spilu(A.tocsc(), drop_tol=0.0, fill_factor=1.0)
        M = spla.LinearOperator(A.shape, ilu.solve)
        x, info = spla.bicgstab(A, b, rtol=rtol, atol=0.0, maxiter=5000, M=M)
        if info != 0:
            raise RuntimeError(f"scipy bicgstab did not converge (info={info})")
        return x
    raise ValueError(f"unknown solver {solver!r}")


def project(n, h, classes, tensors, faces, edges, dt, rho, method, solver="direct", rtol=1e-12):
    """Project the velocity; returns a dict of NumPy arrays (see tflip-pyref)."""
    t0 = time.perf_counter()
    grid = Grid(n, h, classes, tensors)
    A, unknown, G, D, status = assemble(grid, method)
    t1 = time.perf_counter()
    u = velocity_vector(grid, method, faces, edges)
    u[status == NEUMANN] = 0.0  # static solids
    d_before = D[unknown] @ u
    x = solve(A, -d_before, solver, rtol) if len(unknown) else np.zeros(0)
    t2 = time.perf_counter()
    p_tilde = np.zeros(grid.num_cells)
    p_tilde[unknown] = x
    u = u - G @ p_tilde
    d_after = D[unknown] @ u
    f, e = split_velocity(grid, method, u)
    t3 = time.perf_counter()
    return {
        "seconds": np.array([t1 - t0, t2 - t1, t3 - t2]),
        "indptr": A.indptr.astype(np.int64), "indices": A.indices.astype(np.int64), "data": A.data,
        "unknown": unknown.astype(np.int64), "pressure": p_tilde * rho / dt,
        "faces": f, "edges": e, "div_before": d_before, "div_after": d_after,
        "status": status.astype(np.int64),
    }


def block_mask(tensors27, method, h=1.0):
    """The 27-weight mask at the centre of an all-fluid 3x3x3 block; tensors and weights are
    ordered by offset (di, dj, dk) with dk fastest, like `tflip mask`."""
    t = np.asarray(tensors27, dtype=np.float64).reshape(3, 3, 3, 3, 3)  # [di, dj, dk]
    tensors = t.transpose(2, 1, 0, 3, 4).reshape(27, 9)  # to x-fastest cell order
    grid = Grid((3, 3, 3), h, np.full(27, FLUID), tensors)
    A, unknown, *_ = assemble(grid, method)
    row = -A[13].toarray().ravel()  # centre cell (1,1,1) has linear index 13 too
    # column cell index i + 3 j + 9 k -> mask index 9 i + 3 j + k
    out = np.zeros(27)
    for c in range(27):
        i, j, k = c % 3, (c // 3) % 3, c // 9
        out[9 * i + 3 * j + k] = row[c]
    return out
