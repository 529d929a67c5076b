"""Compact NumPy/SciPy reference of tflip's anisotropic projections.

An independent formulation of the thesis's chapters 3 and 4 (see ../../docs/deviations.md
for the readings): the T-gradient G and the divergence D are assembled as global sparse
matrices over every face and edge component, and the T-Laplacian of the consistent methods
is the product D G; the face method's matrix is built from global sparse products of its
cell gradient (3.5) and neighbour Laplacian (3.6) followed by the Φ map (3.11) on the
nonzeros. The Rust side instead composes per-cell masks from point stencils.

`pulses.pulse_mask` is a second, independent construction of the interior masks: the
printed operators applied to unit pulses (Figure 5's construction), sharing no code with
the sparse assembly.
"""
from .grid import FLUID, EMPTY, SOLID, Grid
from .operators import gradient_matrix, divergence_matrix, face_method_rows, component_status
from .projection import assemble, project, block_mask
from .pulses import pulse_mask

__all__ = [
    "FLUID", "EMPTY", "SOLID", "Grid", "gradient_matrix", "divergence_matrix",
    "face_method_rows", "component_status", "assemble", "project", "block_mask", "pulse_mask",
]
