//! Output files as outside readers see them: VTK (the library ParaView is built on) and
//! meshio read every encoding tflip writes, the values are the state's (bit for bit in f64,
//! rounded to f32 otherwise), and the indices list exactly the files in place.
use tflip::scene::{self, Simulation};
use tflip_io::frame::{FrameWriter, OutputOptions};
use tflip_io::vtk::{Compression, Encoding, Format, Precision};

fn small_run(steps: usize) -> Simulation {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/discontinuous_small.toml");
    let mut sim = scene::build(scene::load(std::path::Path::new(path)).unwrap());
    for _ in 0..steps {
        sim.pipeline.step(&mut sim.state).unwrap();
    }
    sim
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("tflip-output-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn vtk_and_meshio_read_every_encoding_with_the_states_values() {
    if let Err(e) = tflip_pyref::versions() {
        panic!("{e}");
    }
    let sim = small_run(4);
    let st = &sim.state;
    let n = st.particles.len();
    let cells = st.classes.dims.num_cells();
    let pressure = &st.projection.as_ref().unwrap().cell_p;
    assert!(pressure.iter().any(|&p| p != 0.0), "the test needs a non-zero pressure");
    let mut cases = vec![];
    for precision in [Precision::F32, Precision::F64] {
        for compression in [Compression::Lzma, Compression::Zlib, Compression::Lz4, Compression::None] {
            for format in [Format::Raw, Format::Base64] {
                cases.push(Encoding { precision, compression, format });
            }
        }
    }
    for encoding in cases {
        let Encoding { precision, compression, format } = encoding;
        {
            let what = format!("{precision:?}/{compression:?}/{format:?}");
            let dir = tmp(&format!("{precision:?}{compression:?}{format:?}"));
            let mut w = FrameWriter::new(&dir, OutputOptions { encoding, grid_every: 1 }).unwrap();
            w.write_tensors(st).unwrap();
            w.write(1, st, sim.scene.projection.method).unwrap();
            let pf = dir.join("particles_00001.vtu");
            let gf = dir.join("grid_00001.vti");
            let raw = std::fs::read(&pf).unwrap().windows(29).any(|w| w == b"<AppendedData encoding=\"raw\">");
            assert_eq!(raw, format == Format::Raw, "{what}: the particle file's format");
            let (np, nc, arrays) = tflip_pyref::read_vtk(&pf).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!((np, nc), (n, n), "{what}");
            assert!(arrays.iter().any(|a| a.0 == "velocity" && a.2 == 3 && a.3 == n), "{what}: {arrays:?}");
            // The values, as the reader returns them (it widens to double).
            let exact = |v: f64| if precision == Precision::F64 { v } else { v as f32 as f64 };
            let x = tflip_pyref::read_vtk_values(&pf, "points").unwrap();
            let v = tflip_pyref::read_vtk_values(&pf, "velocity").unwrap();
            let want_x: Vec<f64> = st.particles.x.iter().flatten().map(|&a| exact(a)).collect();
            let want_v: Vec<f64> = st.particles.v.iter().flatten().map(|&a| exact(a)).collect();
            assert!(x == want_x, "{what}: positions differ");
            assert!(v == want_v, "{what}: velocities differ");
            let p = tflip_pyref::read_vtk_values(&gf, "pressure").unwrap();
            assert!(p == pressure.iter().map(|&a| exact(a)).collect::<Vec<_>>(), "{what}: pressure differs");
            let class = tflip_pyref::read_vtk_values(&gf, "cell_class").unwrap();
            assert_eq!(class.len(), cells, "{what}");
            assert_eq!(class.iter().filter(|&&c| c == 0.0).count(), st.fluid_cells(), "{what}: fluid cells");
            let (_, nc, arrays) = tflip_pyref::read_vtk(&gf).unwrap();
            assert_eq!(nc, cells);
            for name in ["cell_class", "pressure", "divergence"] {
                assert!(arrays.iter().any(|a| a.0 == name && a.1 == "cell" && a.3 == cells), "{what}: {name} missing in {arrays:?}");
            }
            let t = tflip_pyref::read_vtk_values(&dir.join("tensor.vti"), "tensor").unwrap();
            assert_eq!(t.len(), 9 * cells, "{what}");
            let t0 = st.tensors.tensors.iter().position(|t| *t != tflip::grid::Tensor::IDENTITY).expect("an anisotropic cell");
            let m = st.tensors.tensors[t0].matrix();
            assert_eq!(t[9 * t0 + 4], exact(m[(1, 1)]), "{what}: tensor values");
            // meshio reads the particles in the compressions it implements (lzma, zlib, none).
            if compression != Compression::Lz4 {
                let (mn, names, mx) = tflip_pyref::read_meshio(&pf).unwrap_or_else(|e| panic!("{what}: meshio: {e}"));
                assert_eq!(mn, n, "{what}");
                assert_eq!(names, vec!["velocity".to_string()], "{what}");
                assert!(mx == want_x, "{what}: meshio positions differ");
            }
            let pvd = std::fs::read_to_string(dir.join("particles.pvd")).unwrap();
            assert!(pvd.contains("file=\"particles_00001.vtu\""), "{pvd}");
            std::fs::remove_dir_all(&dir).ok();
        }
    }
}

/// The grid is written every `grid_every` written frames and only those are listed; the
/// particle index lists every written frame; no temporary file stays.
#[test]
fn grid_cadence_and_indices_list_only_written_files() {
    let mut sim = small_run(1);
    let dir = tmp("cadence");
    let mut w = FrameWriter::new(&dir, OutputOptions { encoding: Encoding::default(), grid_every: 2 }).unwrap();
    for frame in 1..=5 {
        sim.pipeline.step(&mut sim.state).unwrap();
        w.write(frame, &sim.state, sim.scene.projection.method).unwrap();
    }
    let mut names: Vec<String> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    let want = [
        "grid.pvd",
        "grid_00001.vti",
        "grid_00003.vti",
        "grid_00005.vti",
        "particles.pvd",
        "particles_00001.vtu",
        "particles_00002.vtu",
        "particles_00003.vtu",
        "particles_00004.vtu",
        "particles_00005.vtu",
    ];
    assert_eq!(names, want);
    let gp = std::fs::read_to_string(dir.join("grid.pvd")).unwrap();
    assert_eq!(gp.matches("<DataSet").count(), 3, "{gp}");
    assert!(!gp.contains("grid_00002"), "{gp}");
    let pp = std::fs::read_to_string(dir.join("particles.pvd")).unwrap();
    assert_eq!(pp.matches("<DataSet").count(), 5, "{pp}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `tflip render` reads a run's folder as the state held it: the regions it draws are the
/// tensor field's classes and the solids, and the picture from the files is the picture
/// from the state (f64 files).
#[test]
fn render_reads_a_runs_folder_as_the_state_holds_it() {
    use tflip_harness::render::{classify, rasterize, Region, RenderOptions, Scenery, Slice, View};
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/dam_small.toml");
    let mut sim = scene::build(scene::load(std::path::Path::new(path)).unwrap());
    for _ in 0..6 {
        sim.pipeline.step(&mut sim.state).unwrap();
    }
    let st = &sim.state;
    let dir = tmp("render");
    let enc = Encoding { precision: Precision::F64, ..Encoding::default() };
    let mut w = FrameWriter::new(&dir, OutputOptions { encoding: enc, grid_every: 1 }).unwrap();
    w.write_tensors(st).unwrap();
    w.write(1, st, sim.scene.projection.method).unwrap();
    let scenery = Scenery::load(&dir).unwrap();
    let d = st.classes.dims;
    assert_eq!((scenery.dims, scenery.h), (d.n(), d.h));
    let mut seen = [0usize; 5];
    for (c, r) in scenery.regions.iter().enumerate() {
        let want = match classify(&st.tensors.tensors[c]) {
            Region::Plain if st.classes.classes[c] == tflip_grid::CellClass::Solid => Region::Solid,
            r => r,
        };
        assert_eq!(*r, want, "cell {c}");
        seen[*r as usize] += 1;
    }
    assert!(seen.iter().all(|&n| n > 0), "the dam has plain, solid, planar, linear and gain cells: {seen:?}");
    let from_files = tflip_io::vtk::read_particles(&dir.join("particles_00001.vtu")).unwrap();
    let from_state = tflip_io::vtk::ParticleFrame { x: st.particles.x.clone(), v: st.particles.v.clone() };
    assert_eq!(from_files, from_state);
    for opts in [
        RenderOptions { view: View::X, ..Default::default() },
        RenderOptions { view: View::Y, slice: Some(Slice { axis: 1, index: 4 }), ..Default::default() },
    ] {
        let img = rasterize(&scenery, &from_files, &opts).unwrap();
        let speeds: std::collections::HashSet<[u8; 3]> = img.rgb.iter().copied().collect();
        assert!(speeds.len() > 10, "{opts:?}: the particles' speeds show as colours ({} colours)", speeds.len());
    }
    std::fs::remove_dir_all(&dir).ok();
}
