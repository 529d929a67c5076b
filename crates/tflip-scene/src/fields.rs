//! Tensor-field builders for the published experiments.
use crate::config::{Region, Rule, Scene};
use nalgebra::Vector3;
use tflip_grid::{Cell, GridDims, Tensor, TensorField};
use tflip_sim::rng::Rng;

fn in_region(r: Region, c: Cell) -> bool {
    match r {
        Region::All => true,
        Region::JLeI => c[1] <= c[0],
    }
}

/// Apply the scene's rules in order over an identity field.
pub fn build_tensor_field(scene: &Scene) -> TensorField {
    let dims = GridDims::new(scene.grid.size, scene.grid.h);
    let mut f = TensorField::identity(dims);
    for rule in &scene.rules {
        match rule {
            Rule::Box { min, max, tensor, region } => {
                for c in dims.cells().collect::<Vec<_>>() {
                    if (0..3).all(|d| c[d] >= min[d] && c[d] < max[d]) && in_region(*region, c) {
                        f.set(c, *tensor);
                    }
                }
            }
            Rule::Paraboloid { lambda3 } => paraboloid(&mut f, *lambda3),
            Rule::Circular { centre, k_min, k_max, eigenvalues, region } => {
                for c in dims.cells().collect::<Vec<_>>() {
                    if c[2] < *k_min || c[2] > *k_max || !in_region(*region, c) {
                        continue;
                    }
                    let r = Vector3::new(c[0] as f64 + 0.5 - centre[0], c[1] as f64 + 0.5 - centre[1], 0.0);
                    if r.norm() < 0.5 {
                        continue; // the axis itself: no tangent, identity
                    }
                    let e2 = r.normalize();
                    let e1 = Vector3::z().cross(&e2);
                    f.set(c, Tensor::from_eigen(*eigenvalues, e1, e2).expect("validated eigenvalues"));
                }
            }
            Rule::Tubes { k_min, k_max, background, count, radius, angles, seed } => {
                tubes(&mut f, *k_min, *k_max, *background, *count, *radius, *angles, *seed)
            }
        }
    }
    f
}

/// Eq. 5.1: `k = k0 + c [(i − N/2)²/a² + (j − M/2)²/b²]`, k0 = ⌊N/3⌋, a = N/3, b = M/3,
/// c = W/10; the cell at the rounded height of each column gets λ = (1, 1, λ3) with e3 the
/// surface normal.
fn paraboloid(f: &mut TensorField, lambda3: f64) {
    let d = f.dims;
    let (n, m, w) = (d.nx as f64, d.ny as f64, d.nz as f64);
    let (k0, a, b, c) = ((d.nx / 3) as f64, n / 3.0, m / 3.0, w / 10.0);
    for i in 0..d.nx as i64 {
        for j in 0..d.ny as i64 {
            let (x, y) = (i as f64 - n / 2.0, j as f64 - m / 2.0);
            let k = (k0 + c * (x * x / (a * a) + y * y / (b * b))).round() as i64;
            if k < 1 || k >= d.nz as i64 - 1 {
                continue;
            }
            let normal = Vector3::new(-2.0 * c * x / (a * a), -2.0 * c * y / (b * b), 1.0).normalize();
            let helper = if normal.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
            let e1 = helper.cross(&normal).normalize();
            let e2 = normal.cross(&e1);
            f.set([i, j, k], Tensor::from_eigen3([1.0, 1.0, lambda3], [e1, e2, normal]).expect("orthonormal frame"));
        }
    }
}

/// §5.1.4: isotropic `background` in `k_min..=k_max`, unit-isotropic tubes through it.
#[allow(clippy::too_many_arguments)]
fn tubes(f: &mut TensorField, k_min: i64, k_max: i64, background: Tensor, count: usize, radius: f64, angles: [f64; 2], seed: u64) {
    let d = f.dims;
    let mut rng = Rng::new(seed);
    let mut lines = Vec::new();
    for _ in 0..count {
        let top = Vector3::new(rng.uniform() * d.nx as f64, rng.uniform() * d.ny as f64, k_max as f64 + 1.0);
        let polar = (angles[0] + rng.uniform() * (angles[1] - angles[0])).to_radians();
        let az = rng.uniform() * std::f64::consts::TAU;
        let dir = Vector3::new(polar.sin() * az.cos(), polar.sin() * az.sin(), -polar.cos());
        lines.push((top, dir));
    }
    for c in d.cells().collect::<Vec<_>>() {
        if c[2] < k_min || c[2] > k_max {
            continue;
        }
        let x = Vector3::new(c[0] as f64 + 0.5, c[1] as f64 + 0.5, c[2] as f64 + 0.5);
        let in_tube = lines.iter().any(|(p, dir)| {
            let r = x - p;
            (r - dir * r.dot(dir)).norm() <= radius
        });
        f.set(c, if in_tube { Tensor::IDENTITY } else { background });
    }
}
