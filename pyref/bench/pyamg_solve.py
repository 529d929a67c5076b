"""Solve an exported tflip system (tflip export-system) with PyAMG's smoothed aggregation.

Usage: python pyamg_solve.py DIR TOL [REPEAT]
Prints one JSON line: setup and solve seconds, iterations, true relative residual. With
REPEAT > 1 the hierarchy is built and the system solved REPEAT times, and the seconds are
those of the fastest total (setup + solve), as tflip bench-system --repeat reports its own.
The Krylov accelerator matches tflip's choice for the matrix: CG when it is symmetric,
BiCGSTAB otherwise (PyAMG's `accel`), one V-cycle per preconditioner application.
"""
import json
import sys
import time

import numpy as np
import pyamg
import scipy.io
import scipy.sparse as sp


def main():
    d, tol = sys.argv[1], float(sys.argv[2])
    repeat = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    if repeat < 1:
        sys.exit(f"REPEAT must be at least 1, not {repeat}")
    a = sp.csr_matrix(scipy.io.mmread(f"{d}/matrix.mtx"))
    b = np.asarray(scipy.io.mmread(f"{d}/rhs.mtx")).ravel()
    sym = abs(a - a.T).max() <= 1e-12 * abs(a).max()
    best = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        ml = pyamg.smoothed_aggregation_solver(a, symmetry="symmetric" if sym else "nonsymmetric", max_coarse=400)
        t1 = time.perf_counter()
        residuals = []
        x = ml.solve(b, tol=tol, accel="cg" if sym else "bicgstab", maxiter=2000, residuals=residuals)
        t2 = time.perf_counter()
        if best is None or t2 - t0 < best[1] - best[0] + best[2] - best[1]:
            best = (t0, t1, t2)
    t0, t1, t2 = best
    rel = float(np.linalg.norm(b - a @ x) / np.linalg.norm(b))
    print(json.dumps({"setup_s": t1 - t0, "solve_s": t2 - t1, "iterations": len(residuals) - 1,
                      "rel_residual": rel, "accel": "cg" if sym else "bicgstab",
                      "levels": len(ml.levels), "operator_complexity": float(ml.operator_complexity())}))


if __name__ == "__main__":
    main()
