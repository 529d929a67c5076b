"""Masks by the thesis's own construction: unit pulses through the printed operators.

Written from the seed's equations (chapter 3: 3.5-3.9 and the Φ map of 3.11; chapter 4:
4.2-4.7) and ../../docs/deviations.md, not from tflip's Rust code nor from operators.py: no
sparse assembly and no per-difference emission. Each operator below is the printed formula
evaluated on a field stored in a dict (cell or face position -> value), and the mask of the
centre of a 3x3x3 block is what the operator returns for each unit pulse. Interior blocks
only (all 27 cells fluid), so no boundary rule enters.

Positions are in doubled coordinates: cell (i, j, k) of the block (0..2) is (2i, 2j, 2k);
the face between two cells is the midpoint (one odd coordinate); the edge shared by four
cells has two odd coordinates.
"""
import itertools

import numpy as np

AXES = (0, 1, 2)
CENTRE = (2, 2, 2)


def _add(p, d, s=1):
    q = list(p)
    q[d] += s
    return tuple(q)


def _cells():
    return [tuple(2 * np.array(c)) for c in itertools.product(range(3), repeat=3)]


def _tensor(tensors, cell):
    """tensors[(di, dj, dk)] by block cell in doubled coordinates."""
    return tensors[tuple(c // 2 for c in cell)]


def _to_mask(values):
    """{cell (doubled): weight} -> 27 weights ordered (di, dj, dk), dk fastest."""
    out = np.zeros(27)
    for (x, y, z), w in values.items():
        out[9 * (x // 2) + 3 * (y // 2) + z // 2] += w
    return out


# --- chapter 4: face and edge T-gradients of a cell field, divergence over 18 points ------

def _face_gradient(q, face, axis, h):
    """(4.2): normal component from the two incident cells; each tangential component the
    mean of the incident cells' central differences."""
    lo, hi = _add(face, axis, -1), _add(face, axis, 1)
    g = np.zeros(3)
    g[axis] = (q(hi) - q(lo)) / h
    for d in AXES:
        if d != axis:
            g[d] = sum((q(_add(c, d, 2)) - q(_add(c, d, -2))) / (2 * h) for c in (lo, hi)) / 2
    return g


def _edge_cells(edge, along):
    a, b = [d for d in AXES if d != along]
    return [_add(_add(edge, a, sa), b, sb) for sa in (-1, 1) for sb in (-1, 1)], a, b


def _edge_gradient(q, edge, along, h):
    """(4.4): the two in-plane components from the two pairs of cells across the edge (mean);
    the component along the edge, the mean of the four cells' central differences."""
    cells, a, b = _edge_cells(edge, along)
    g = np.zeros(3)
    for d in (a, b):
        pairs = [(_add(c, d, 2), c) for c in cells if c[d] < edge[d]]
        g[d] = sum(q(p) - q(m) for p, m in pairs) / (len(pairs) * h)
    g[along] = sum((q(_add(c, along, 2)) - q(_add(c, along, -2))) / (2 * h) for c in cells) / 4
    return g


def _chapter4_laplacian(q, tensors, h, with_edges):
    """(4.6): (1/3h) Σ_faces T_m ∇q · n + (1/(3h√2)) Σ_edges T_m ∇q · n over the centre
    cell's surface points, T_m the mean of the incident cells' tensors; faces only (D8):
    (1/h) Σ_faces."""
    total = 0.0
    face_w = 1 / (3 * h) if with_edges else 1 / h
    for axis in AXES:
        for s in (-1, 1):
            face = _add(CENTRE, axis, s)
            t = (_tensor(tensors, _add(face, axis, -1)) + _tensor(tensors, _add(face, axis, 1))) / 2
            n = np.zeros(3)
            n[axis] = s
            total += face_w * (t @ _face_gradient(q, face, axis, h)) @ n
    if with_edges:
        for along in AXES:
            a, b = [d for d in AXES if d != along]
            for sa, sb in itertools.product((-1, 1), repeat=2):
                edge = _add(_add(CENTRE, a, sa), b, sb)
                cells, _, _ = _edge_cells(edge, along)
                t = sum(_tensor(tensors, c) for c in cells) / 4
                n = np.zeros(3)
                n[a], n[b] = sa / np.sqrt(2), sb / np.sqrt(2)
                total += (t @ _edge_gradient(q, edge, along, h)) @ n / (3 * h * np.sqrt(2))
    return total


def _isotropic_laplacian(q, h):
    return sum(q(_add(CENTRE, d, s)) - q(CENTRE) for d in AXES for s in (-2, 2)) / h ** 2


# --- chapter 3: the face-value T-Laplacian (3.5)-(3.6), pulses (3.7)-(3.9), Φ (3.11) -----

def _chapter3_face_laplacian(g, tensors, h):
    """(3.6) at the centre from (3.5) at its six neighbours, on face values g(face)."""
    total = 0.0
    for axis in AXES:
        for s in (-1, 1):
            cell = _add(CENTRE, axis, 2 * s)
            t = _tensor(tensors, cell)
            diffs = np.array([g(_add(cell, d, 1)) - g(_add(cell, d, -1)) for d in AXES]) / h
            total += s * (t @ diffs)[axis] / (2 * h)
    return total


def _chapter3_mask(tensors, h):
    faces = sorted({_add(_add(CENTRE, axis, 2 * s), d, t) for axis in AXES for s in (-1, 1) for d in AXES for t in (-1, 1)})
    assert len(faces) == 36
    cells = set(_cells())
    out = {}
    for f in faces:
        w = _chapter3_face_laplacian(lambda x: 1.0 if x == f else 0.0, tensors, h)  # (3.7)-(3.8)
        axis = next(d for d in AXES if f[d] % 2)
        incident = [c for c in (_add(f, axis, -1), _add(f, axis, 1)) if c in cells]
        for c in incident:  # Φ: half to each incident cell in the block, all if only one is
            out[c] = out.get(c, 0.0) + w / len(incident)
    return _to_mask(out)


def pulse_mask(tensors27, method, h=1.0):
    """The 27-weight mask at the centre of an all-fluid 3x3x3 block, tensors and weights
    ordered by offset (di, dj, dk) with dk fastest (as `tflip mask`)."""
    t = np.asarray(tensors27, dtype=np.float64).reshape(27, 3, 3)
    tensors = {c: t[9 * c[0] + 3 * c[1] + c[2]] for c in itertools.product(range(3), repeat=3)}
    if method in ("face", "face-literal"):
        m = _chapter3_mask(tensors, h)
        # D1: the literal mask is 1/4 of the 7-point stencil for T = I; `face` restores it.
        return 4 * m if method == "face" else m
    out = {}
    for c in _cells():
        pulse = lambda x, c=c: 1.0 if x == c else 0.0  # noqa: E731
        if method == "isotropic":
            out[c] = _isotropic_laplacian(pulse, h)
        elif method in ("face-edge", "faces-only"):
            out[c] = _chapter4_laplacian(pulse, tensors, h, method == "face-edge")
        else:
            raise ValueError(f"unknown method {method}")
    return _to_mask(out)
