//! Particle ↔ grid transfers.
//!
//! * P2G (eq. 2.44, and 4.15 for edges): each stored component is the hat-kernel weighted
//!   average of the particles' velocity component (0 where no particle contributes).
//! * G2P (eq. 2.50 as the text describes it, METHOD.md §2):
//!   `u_p ← (1−α)(u_p + û_new − û_saved) + α û_new`.
//! * Velocity at a point: trilinear from the face lattice of each component; for the face +
//!   edge layout the mean of the face lattice and the two edge lattices that store the
//!   component (docs/deviations.md S1).
use crate::kernel::Lattice;
use crate::particles::Particles;
use rayon::prelude::*;
use tflip_grid::{Axis, EdgeField, FaceField, GridDims, StaggeredVelocity};

/// One scatter job: a lattice and the components it stores.
struct Job {
    lattice: Lattice,
    comps: Vec<Axis>,
}

/// Particles to faces (and edges when `with_edges`). Each lattice is scattered serially in
/// particle order, lattices in parallel: deterministic for any thread count.
pub fn particles_to_grid(dims: &GridDims, p: &Particles, with_edges: bool) -> StaggeredVelocity {
    let mut jobs: Vec<Job> = Axis::ALL.iter().map(|&a| Job { lattice: Lattice::faces(dims, a), comps: vec![a] }).collect();
    if with_edges {
        for e in Axis::ALL {
            let (a, b) = e.others();
            jobs.push(Job { lattice: Lattice::edges(dims, e), comps: vec![a, b] });
        }
    }
    let results: Vec<Vec<Vec<f64>>> = jobs
        .par_iter()
        .map(|job| {
            let n = job.lattice.len();
            let mut num = vec![vec![0.0; n]; job.comps.len()];
            let mut den = vec![0.0; n];
            for (x, v) in p.x.iter().zip(&p.v) {
                let (idx, w) = job.lattice.stencil(*x);
                for q in 0..8 {
                    if w[q] == 0.0 {
                        continue;
                    }
                    den[idx[q]] += w[q];
                    for (s, c) in job.comps.iter().enumerate() {
                        num[s][idx[q]] += w[q] * v[c.index()];
                    }
                }
            }
            for s in num.iter_mut() {
                for (u, d) in s.iter_mut().zip(&den) {
                    *u = if *d > 0.0 { *u / d } else { 0.0 };
                }
            }
            num
        })
        .collect();
    let mut faces = FaceField::zeros(*dims);
    let mut it = results.into_iter();
    for a in 0..3 {
        faces.face_u[a] = it.next().unwrap().pop().unwrap();
    }
    let edges = with_edges.then(|| {
        let mut e = EdgeField::zeros(*dims);
        for along in 0..3 {
            let mut r = it.next().unwrap();
            e.edge_u[along][1] = r.pop().unwrap();
            e.edge_u[along][0] = r.pop().unwrap();
        }
        e
    });
    StaggeredVelocity { faces, edges }
}

/// Velocity at a point (m/s).
pub fn sample_velocity(vel: &StaggeredVelocity, x: [f64; 3]) -> [f64; 3] {
    let dims = &vel.faces.dims;
    let mut u = [0.0; 3];
    for a in Axis::ALL {
        let mut s = Lattice::faces(dims, a).interpolate(&vel.faces.face_u[a.index()], x);
        if let Some(e) = &vel.edges {
            for along in Axis::ALL {
                if let Some(slot) = EdgeField::slot(along, a) {
                    s += Lattice::edges(dims, along).interpolate(&e.edge_u[along.index()][slot], x);
                }
            }
            s /= 3.0;
        }
        u[a.index()] = s;
    }
    u
}

/// FLIP/PIC update of the particle velocities from the new and the saved grid.
pub fn grid_to_particles(p: &mut Particles, new: &StaggeredVelocity, saved: &StaggeredVelocity, alpha: f64) {
    p.v.par_iter_mut().zip(p.x.par_iter()).for_each(|(v, x)| {
        let un = sample_velocity(new, *x);
        let uo = sample_velocity(saved, *x);
        for d in 0..3 {
            *v.get_mut(d).unwrap() = (1.0 - alpha) * (v[d] + un[d] - uo[d]) + alpha * un[d];
        }
    });
}
