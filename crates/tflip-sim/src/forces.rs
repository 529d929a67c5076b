//! External accelerations applied to the grid velocities (step 5 of §3.4 / §4.3).
use tflip_grid::layout::velocity_components;
use tflip_grid::{Axis, CellClass, CellClasses, StaggeredVelocity};

/// Add `dt · a(x)` to every stored component, `a` an acceleration field (m/s²).
pub fn add_acceleration(vel: &mut StaggeredVelocity, dt: f64, a: impl Fn([f64; 3]) -> [f64; 3] + Sync) {
    let dims = vel.faces.dims;
    for c in velocity_components(&dims, vel.edges.is_some()) {
        for (idx, u) in vel.component_mut(c.storage).iter_mut().enumerate() {
            *u += dt * a(c.lattice.position(idx))[c.comp.index()];
        }
    }
}

/// Gravity, m/s² (a uniform [`add_acceleration`], without evaluating positions).
pub fn gravity(vel: &mut StaggeredVelocity, dt: f64, g: [f64; 3]) {
    for c in velocity_components(&vel.faces.dims, vel.edges.is_some()) {
        let du = dt * g[c.comp.index()];
        vel.component_mut(c.storage).iter_mut().for_each(|u| *u += du);
    }
}

/// A radial acceleration of magnitude `strength` (m/s²) towards `centre` (m) (§5.2.1).
pub fn radial(vel: &mut StaggeredVelocity, dt: f64, centre: [f64; 3], strength: f64) {
    add_acceleration(vel, dt, |x| {
        let d = [centre[0] - x[0], centre[1] - x[1], centre[2] - x[2]];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n < 1e-12 {
            [0.0; 3]
        } else {
            d.map(|v| strength * v / n)
        }
    });
}

/// The push of §5.1.4: a force `force` (N) per face on the top face of every fluid cell
/// whose upper neighbour is empty, i.e. an acceleration `force / (ρ h³)` downwards on that
/// face (docs/deviations.md S4). Only faces are pushed; edge velocities follow through the
/// projection.
pub fn top_push(vel: &mut StaggeredVelocity, classes: &CellClasses, dt: f64, force: f64, rho: f64) {
    let dims = classes.dims;
    let acc = force / (rho * dims.h.powi(3));
    for c in dims.cells() {
        let up = [c[0], c[1], c[2] + 1];
        if classes.get(c) == CellClass::Fluid && classes.get(up) == CellClass::Empty {
            let idx = vel.faces.index(Axis::Z, up).expect("top face inside the grid");
            vel.faces.face_u[2][idx] -= dt * acc;
        }
    }
}
