"""Solve an exported tflip system (tflip export-system) with PyAMG's smoothed aggregation.

Usage: python pyamg_solve.py DIR TOL
Prints one JSON line: setup and solve seconds, iterations, true relative residual.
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
    a = sp.csr_matrix(scipy.io.mmread(f"{d}/matrix.mtx"))
    b = np.asarray(scipy.io.mmread(f"{d}/rhs.mtx")).ravel()
    sym = abs(a - a.T).max() <= 1e-12 * abs(a).max()
    t0 = time.perf_counter()
    ml = pyamg.smoothed_aggregation_solver(a, symmetry="symmetric" if sym else "nonsymmetric", max_coarse=400)
    t1 = time.perf_counter()
    residuals = []
    x = ml.solve(b, tol=tol, accel="cg" if sym else "bicgstab", maxiter=2000, residuals=residuals)
    t2 = time.perf_counter()
    rel = float(np.linalg.norm(b - a @ x) / np.linalg.norm(b))
    print(json.dumps({"setup_s": t1 - t0, "solve_s": t2 - t1, "iterations": len(residuals) - 1,
                      "rel_residual": rel, "accel": "cg" if sym else "bicgstab",
                      "levels": len(ml.levels), "operator_complexity": float(ml.operator_complexity())}))


if __name__ == "__main__":
    main()
