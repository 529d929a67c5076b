//! Pictures of a run's frames to set beside the thesis's Figures 8–25: the particles of a
//! frame seen orthographically along one axis, coloured by speed on the thesis's scale
//! (blue 0 m/s → red 25 m/s, the hue running through cyan, green and yellow), over the
//! run's tensor regions (planar, linear, isotropic gain) and solids. Everything is read
//! from the run's folder (`particles_NNNNN.vtu`, `particles.pvd`, `tensor.vti`, a
//! `grid_NNNNN.vti` for the solids), so no scene file or ParaView is needed.
use crate::plot::register_font;
use crate::HarnessError;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use tflip_grid::Tensor;
use tflip_io::pvd::Pvd;
use tflip_io::vtk::{read_cell_array, read_particles, ParticleFrame};
use tflip_sim::particles::cell_of;

/// The axis looked along. The picture's axes: along x — y right, z up (camera on +x); along
/// y — x right, z up (camera on −y); along z — x right, y up (camera on +z). Each keeps a
/// right-handed frame, so a picture is never mirrored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    X,
    Y,
    Z,
}

impl View {
    /// The view along `axis` (0, 1, 2).
    pub fn along(axis: usize) -> View {
        [View::X, View::Y, View::Z][axis]
    }
    /// (right, up, depth) axis indices.
    fn axes(self) -> (usize, usize, usize) {
        match self {
            View::X => (1, 2, 0),
            View::Y => (0, 2, 1),
            View::Z => (0, 1, 2),
        }
    }
    /// Whether a larger depth coordinate is nearer the camera.
    fn camera_on_plus(self) -> bool {
        !matches!(self, View::Y)
    }
    fn name(self) -> char {
        ['x', 'y', 'z'][self.axes().2]
    }
}

impl std::str::FromStr for View {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "x" => Ok(View::X),
            "y" => Ok(View::Y),
            "z" => Ok(View::Z),
            o => Err(format!("view: expected x, y or z, got '{o}'")),
        }
    }
}

/// One layer of cells across the view, `i=32` (x), `j=…` (y) or `k=…` (z): only the
/// particles and regions in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Slice {
    pub axis: usize,
    pub index: usize,
}

impl std::str::FromStr for Slice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("slice: expected i=N, j=N or k=N, got '{s}'");
        let (a, n) = s.split_once('=').ok_or_else(bad)?;
        let axis = ["i", "j", "k"].iter().position(|x| *x == a.trim()).ok_or_else(bad)?;
        let index = n.trim().parse().map_err(|_| bad())?;
        Ok(Slice { axis, index })
    }
}

impl std::fmt::Display for Slice {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}={}", ["i", "j", "k"][self.axis], self.index)
    }
}

/// What a picture shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    pub view: View,
    pub slice: Option<Slice>,
    /// Pixels per cell edge (`None`: about 640 pixels across the larger side).
    pub pixels_per_cell: Option<usize>,
    /// The speed drawn red (the thesis's figures: 25 m/s).
    pub max_speed: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { view: View::Y, slice: None, pixels_per_cell: None, max_speed: 25.0 }
    }
}

/// What a cell is drawn as behind the particles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Region {
    Plain,
    Solid,
    Planar,
    Linear,
    /// Isotropic (or nearly so) and not the identity: a gain λ > 1 or a damping λ < 1.
    Gain,
}

impl Region {
    /// The tint of the background and the colour of the outline.
    fn colours(self) -> ([u8; 3], [u8; 3]) {
        match self {
            Region::Plain => ([255, 255, 255], [255, 255, 255]),
            Region::Solid => ([175, 175, 175], [90, 90, 90]),
            Region::Planar => ([222, 214, 240], [110, 70, 170]),
            Region::Linear => ([212, 238, 212], [40, 130, 40]),
            Region::Gain => ([248, 236, 196], [190, 140, 0]),
        }
    }
    const LEGEND: [(Region, &'static str); 4] =
        [(Region::Planar, "planar"), (Region::Linear, "linear"), (Region::Gain, "gain"), (Region::Solid, "solid")];
}

/// The static part of every picture of a run: the grid and each cell's region.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenery {
    pub dims: [usize; 3],
    pub h: f64,
    /// One per cell, x fastest.
    pub regions: Vec<Region>,
}

impl Scenery {
    /// Regions from the run's `tensor.vti` and, when the run wrote one, the solids of its
    /// first `grid_NNNNN.vti` (solids do not move).
    pub fn load(dir: &Path) -> Result<Scenery, HarnessError> {
        let t = read_cell_array(&dir.join("tensor.vti"), "tensor")?;
        if t.components != 9 {
            return Err(format!("{}: 'tensor' has {} components, not 9", dir.join("tensor.vti").display(), t.components).into());
        }
        let mut regions = Vec::with_capacity(t.data.len() / 9);
        for (c, r) in t.data.chunks_exact(9).enumerate() {
            let r: [f64; 9] = r.try_into().expect("chunks of 9");
            let tensor = Tensor::from_row_major(r).map_err(|e| format!("{}: cell {c}: {e}", dir.join("tensor.vti").display()))?;
            regions.push(classify(&tensor));
        }
        // A run with `--grid none` has no grid index: no solids drawn. One that has an index
        // must be readable.
        let index = dir.join("grid.pvd");
        let grid = if index.is_file() { Pvd::read(&index)?.entries.first().map(|e| dir.join(&e.1)) } else { None };
        if let Some(g) = grid {
            let class = read_cell_array(&g, "cell_class")?;
            if class.dims != t.dims {
                return Err(format!("{}: grid {:?} differs from the tensor field's {:?}", g.display(), class.dims, t.dims).into());
            }
            for (r, c) in regions.iter_mut().zip(&class.data) {
                if *c == 2.0 && *r == Region::Plain {
                    *r = Region::Solid;
                }
            }
        }
        Ok(Scenery { dims: t.dims, h: t.h, regions })
    }

    fn region(&self, c: [usize; 3]) -> Region {
        self.regions[c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])]
    }
}

/// A cell's region from its tensor (Westin measures: the largest names it).
pub fn classify(t: &Tensor) -> Region {
    if t.is_identity() {
        return Region::Plain;
    }
    let w = t.westin();
    if w.spherical >= w.planar && w.spherical >= w.linear {
        Region::Gain
    } else if w.planar >= w.linear {
        Region::Planar
    } else {
        Region::Linear
    }
}

/// The thesis's speed scale: hue 240° (blue) at 0 through 0° (red) at `max` and above.
pub fn speed_colour(speed: f64, max: f64) -> [u8; 3] {
    let s = if speed.is_finite() { (speed / max).clamp(0.0, 1.0) } else { 1.0 };
    let hue = 4.0 * (1.0 - s); // sextants of the hue circle: 4 = blue, 0 = red
    let f = hue - hue.floor();
    let (up, down) = ((255.0 * f).round() as u8, (255.0 * (1.0 - f)).round() as u8);
    match hue.floor() as u32 {
        0 => [255, up, 0],
        1 => [down, 255, 0],
        2 => [0, 255, up],
        3 => [0, down, 255],
        _ => [0, 0, 255],
    }
}

/// An RGB picture, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[u8; 3]>,
}

impl Image {
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        self.rgb[x + self.width * y]
    }
}

/// Pixels per cell edge for `opts` on `scenery`.
fn scale(scenery: &Scenery, opts: &RenderOptions) -> usize {
    let (r, u, _) = opts.view.axes();
    opts.pixels_per_cell.unwrap_or_else(|| (640 / scenery.dims[r].max(scenery.dims[u]).max(1)).max(2))
}

/// The picture area of one frame: regions as tinted backgrounds, particles (nearest drawn
/// last) as squares coloured by speed, region outlines on top. Particles outside the grid
/// or the slice are not drawn.
pub fn rasterize(scenery: &Scenery, particles: &ParticleFrame, opts: &RenderOptions) -> Result<Image, HarnessError> {
    let (r, u, d) = opts.view.axes();
    let dims = scenery.dims;
    if let Some(s) = opts.slice {
        if s.axis != d {
            return Err(format!(
                "slice {s} is not a layer across the view along {}: use --view {}",
                opts.view.name(),
                ['x', 'y', 'z'][s.axis]
            )
            .into());
        }
        if s.index >= dims[s.axis] {
            return Err(format!("slice {s} is outside the grid ({} cells along that axis)", dims[s.axis]).into());
        }
    }
    if !(opts.max_speed > 0.0) {
        return Err(format!("the speed drawn red must be positive, got {}", opts.max_speed).into());
    }
    let px = scale(scenery, opts);
    let (w, h) = (dims[r] * px, dims[u] * px);
    // The region of each picture column: the nearest non-plain cell along the view axis
    // within the slice; the tensor regions before the solids.
    let depths: Vec<usize> = {
        let mut v: Vec<usize> = (0..dims[d]).collect();
        if opts.view.camera_on_plus() {
            v.reverse();
        }
        v
    };
    let mut column = vec![Region::Plain; dims[r] * dims[u]];
    for b in 0..dims[u] {
        for a in 0..dims[r] {
            let mut best = Region::Plain;
            for &k in &depths {
                let mut c = [0; 3];
                (c[r], c[u], c[d]) = (a, b, k);
                if opts.slice.is_some_and(|s| c[s.axis] != s.index) {
                    continue;
                }
                match scenery.region(c) {
                    Region::Plain => {}
                    Region::Solid => {
                        if best == Region::Plain {
                            best = Region::Solid;
                        }
                    }
                    t => {
                        best = t;
                        break;
                    }
                }
            }
            column[a + dims[r] * b] = best;
        }
    }
    let col_at = |x: usize, y: usize| column[x / px + dims[r] * (dims[u] - 1 - y / px)];
    let mut img = Image { width: w, height: h, rgb: (0..w * h).map(|i| col_at(i % w, i / w).colours().0).collect() };

    // Particles, far to near.
    let hh = scenery.h;
    let mut order: Vec<(f64, usize)> = Vec::with_capacity(particles.x.len());
    for (i, x) in particles.x.iter().enumerate() {
        let cell = cell_of(*x, hh);
        if (0..3).any(|a| cell[a] < 0 || cell[a] as usize >= dims[a]) {
            continue;
        }
        if opts.slice.is_some_and(|s| cell[s.axis] as usize != s.index) {
            continue;
        }
        let near = if opts.view.camera_on_plus() { x[d] } else { -x[d] };
        order.push((near, i));
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let dot = px.div_ceil(5).clamp(1, 4) as i64;
    for &(_, i) in &order {
        let x = particles.x[i];
        let v = particles.v[i];
        let colour = speed_colour((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt(), opts.max_speed);
        let cx = (x[r] / hh * px as f64).floor() as i64;
        let cy = h as i64 - 1 - (x[u] / hh * px as f64).floor() as i64;
        for y in cy - dot / 2..cy - dot / 2 + dot {
            for xx in cx - dot / 2..cx - dot / 2 + dot {
                if (0..w as i64).contains(&xx) && (0..h as i64).contains(&y) {
                    img.rgb[xx as usize + w * y as usize] = colour;
                }
            }
        }
    }
    // Outlines: a pixel on the edge of a region column whose neighbour differs.
    for y in 0..h {
        for x in 0..w {
            let here = col_at(x, y);
            if here == Region::Plain {
                continue;
            }
            let edge = (x % px == 0 && x > 0 && col_at(x - 1, y) != here)
                || (x % px == px - 1 && x + 1 < w && col_at(x + 1, y) != here)
                || (y % px == 0 && y > 0 && col_at(x, y - 1) != here)
                || (y % px == px - 1 && y + 1 < h && col_at(x, y + 1) != here)
                || x == 0
                || y == 0
                || x + 1 == w
                || y + 1 == h;
            if edge {
                img.rgb[x + w * y] = here.colours().1;
            }
        }
    }
    Ok(img)
}

/// The frames a run folder holds, with their times, from `particles.pvd`.
pub fn frames(dir: &Path) -> Result<Vec<(usize, f64, PathBuf)>, HarnessError> {
    let pvd = Pvd::read(&dir.join("particles.pvd"))?;
    pvd.entries
        .iter()
        .map(|(t, f)| {
            let n = tflip_io::frame::frame_of(f)
                .ok_or_else(|| format!("{}: '{f}' is not a frame file", dir.join("particles.pvd").display()))?;
            Ok((n, *t, dir.join(f)))
        })
        .collect()
}

/// The file name of a picture: `frame_00022_y.png`, `frame_00022_y_j32.png`.
pub fn picture_name(frame: usize, opts: &RenderOptions) -> String {
    let slice = opts.slice.map(|s| format!("_{}{}", ["i", "j", "k"][s.axis], s.index)).unwrap_or_default();
    format!("frame_{frame:05}_{}{slice}.png", opts.view.name())
}

const MARGIN: usize = 12;
const TITLE: usize = 44;
const BAR: usize = 120;

/// Write the picture of one frame as PNG at `out` (atomically): a two-line title, the
/// picture, the speed bar and the region legend.
pub fn write_picture(out: &Path, title: [&str; 2], img: &Image, max_speed: f64) -> Result<(), HarnessError> {
    register_font()?;
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let (w, h) = (img.width + 2 * MARGIN + BAR, (img.height + TITLE + 2 * MARGIN).max(TITLE + MARGIN + 300)); // room for the bar and legend
    let draw = |target: &Path| -> Result<(), String> {
        let root = BitMapBackend::new(target, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        for (n, line) in title.iter().enumerate() {
            root.draw_text(line, &("sans-serif", 14).into_font().color(&BLACK), (MARGIN as i32, 6 + 17 * n as i32)).map_err(|e| err(&e))?;
        }
        let (x0, y0) = (MARGIN as i32, (TITLE + MARGIN) as i32);
        for y in 0..img.height {
            for x in 0..img.width {
                let [r, g, b] = img.pixel(x, y);
                root.draw_pixel((x0 + x as i32, y0 + y as i32), &RGBColor(r, g, b)).map_err(|e| err(&e))?;
            }
        }
        root.draw(&Rectangle::new([(x0 - 1, y0 - 1), (x0 + img.width as i32, y0 + img.height as i32)], BLACK.stroke_width(1)))
            .map_err(|e| err(&e))?;
        // Speed bar.
        let (bx, bh) = (x0 + img.width as i32 + 16, 180);
        let text = ("sans-serif", 13).into_font().color(&BLACK);
        root.draw_text("speed (m/s)", &text, (bx, y0)).map_err(|e| err(&e))?;
        let top = y0 + 20;
        for y in 0..bh {
            let [r, g, b] = speed_colour(max_speed * (1.0 - y as f64 / (bh - 1) as f64), max_speed);
            root.draw(&Rectangle::new([(bx, top + y), (bx + 18, top + y + 1)], RGBColor(r, g, b).filled())).map_err(|e| err(&e))?;
        }
        for k in 0..=5 {
            let y = top + ((bh - 1) as f64 * (1.0 - k as f64 / 5.0)).round() as i32;
            root.draw(&PathElement::new(vec![(bx + 18, y), (bx + 23, y)], BLACK)).map_err(|e| err(&e))?;
            root.draw_text(&format!("{:.0}", max_speed * k as f64 / 5.0), &text, (bx + 26, y - 6)).map_err(|e| err(&e))?;
        }
        // Region legend.
        for (n, (region, name)) in Region::LEGEND.iter().enumerate() {
            let y = top + bh + 16 + 18 * n as i32;
            let (fill, line) = region.colours();
            root.draw(&Rectangle::new([(bx, y), (bx + 18, y + 12)], RGBColor(fill[0], fill[1], fill[2]).filled())).map_err(|e| err(&e))?;
            root.draw(&Rectangle::new([(bx, y), (bx + 18, y + 12)], RGBColor(line[0], line[1], line[2]).stroke_width(1)))
                .map_err(|e| err(&e))?;
            root.draw_text(name, &text, (bx + 24, y)).map_err(|e| err(&e))?;
        }
        root.present().map_err(|e| err(&e))
    };
    tflip_io::atomic::produce_atomic(out, draw).map_err(Into::into)
}

/// Render `which` frames (all when `None`) of the run in `dir` into `out`; returns the
/// pictures written. Progress goes to stderr, one line per picture.
pub fn render(dir: &Path, which: Option<&[usize]>, opts: &RenderOptions, out: &Path) -> Result<Vec<PathBuf>, HarnessError> {
    for f in ["particles.pvd", "tensor.vti"] {
        if !dir.join(f).is_file() {
            return Err(format!("{}: no {f}; not the folder of a `tflip run` that wrote VTK output", dir.display()).into());
        }
    }
    let all = frames(dir)?;
    let scenery = Scenery::load(dir)?;
    let chosen: Vec<&(usize, f64, PathBuf)> = match which {
        None => all.iter().collect(),
        Some(list) => list
            .iter()
            .map(|n| {
                all.iter().find(|f| f.0 == *n).ok_or_else(|| {
                    let have = match (all.first(), all.last()) {
                        (Some(a), Some(b)) => format!("frames {}..={}", a.0, b.0),
                        _ => "no frames".into(),
                    };
                    format!("{}: frame {n} was not written (the run has {have})", dir.display())
                })
            })
            .collect::<Result<_, _>>()?,
    };
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let run = dir.canonicalize().ok().and_then(|p| p.file_name().map(|s| s.to_string_lossy().into_owned())).unwrap_or_default();
    let mut written = vec![];
    for (k, (n, t, file)) in chosen.iter().enumerate() {
        let particles = read_particles(file)?;
        let img = rasterize(&scenery, &particles, opts)?;
        let (r, u, _) = opts.view.axes();
        let slice = opts.slice.map(|s| format!(", slice {s}")).unwrap_or_default();
        let first = format!("{run}  frame {n}  t = {t:.3} s  {} particles", particles.x.len());
        let second = format!("view along {} ({} right, {} up{slice})", opts.view.name(), ['x', 'y', 'z'][r], ['x', 'y', 'z'][u]);
        let path = out.join(picture_name(*n, opts));
        write_picture(&path, [&first, &second], &img, opts.max_speed)?;
        eprintln!("[{}/{}] {}", k + 1, chosen.len(), path.display());
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenery() -> Scenery {
        // 4 × 3 × 2 cells of h = 0.5; cell (1, 0, 0) planar, (2, *, 1) solid.
        let dims = [4, 3, 2];
        let mut regions = vec![Region::Plain; 24];
        regions[1] = Region::Planar;
        for j in 0..3 {
            regions[2 + 4 * (j + 3)] = Region::Solid;
        }
        Scenery { dims, h: 0.5, regions }
    }

    fn opts(view: View) -> RenderOptions {
        RenderOptions { view, slice: None, pixels_per_cell: Some(10), max_speed: 25.0 }
    }

    #[test]
    fn the_speed_scale_runs_blue_to_red() {
        assert_eq!(speed_colour(0.0, 25.0), [0, 0, 255]);
        assert_eq!(speed_colour(12.5, 25.0), [0, 255, 0]);
        assert_eq!(speed_colour(25.0, 25.0), [255, 0, 0]);
        assert_eq!(speed_colour(80.0, 25.0), [255, 0, 0]);
        assert_eq!(speed_colour(f64::NAN, 25.0), [255, 0, 0]);
        assert_eq!(speed_colour(-1.0, 25.0), [0, 0, 255]);
    }

    #[test]
    fn particles_land_where_they_are_with_their_speed() {
        let s = scenery();
        // A slow particle in the middle of cell (0, 1, 1) and a fast one in (3, 2, 0).
        let p = ParticleFrame { x: vec![[0.25, 0.75, 0.75], [1.75, 1.25, 0.25]], v: vec![[0.0; 3], [0.0, 0.0, -30.0]] };
        let img = rasterize(&s, &p, &opts(View::Y)).unwrap();
        assert_eq!((img.width, img.height), (40, 20));
        // View along y: x right, z up; (x, z) = (0.25, 0.75) is pixel (5, 20 - 1 - 15).
        assert_eq!(img.pixel(5, 4), [0, 0, 255]);
        assert_eq!(img.pixel(35, 14), [255, 0, 0]);
        // Along z the second particle is at (x, y) = (1.75, 1.25): pixel (35, 30 - 1 - 25).
        let img = rasterize(&s, &p, &opts(View::Z)).unwrap();
        assert_eq!((img.width, img.height), (40, 30));
        assert_eq!(img.pixel(35, 4), [255, 0, 0]);
        assert_eq!(img.pixel(5, 14), [0, 0, 255]);
    }

    #[test]
    fn the_nearest_particle_is_drawn_on_top() {
        let s = scenery();
        // Two particles on one ray along y; the camera is on −y, so the smaller y wins.
        let p = ParticleFrame { x: vec![[0.25, 0.25, 0.25], [0.25, 1.25, 0.25]], v: vec![[0.0; 3], [25.0, 0.0, 0.0]] };
        let img = rasterize(&s, &p, &opts(View::Y)).unwrap();
        assert_eq!(img.pixel(5, 14), [0, 0, 255]);
        let swapped = ParticleFrame { x: vec![p.x[1], p.x[0]], v: vec![p.v[1], p.v[0]] };
        assert_eq!(rasterize(&s, &swapped, &opts(View::Y)).unwrap().pixel(5, 14), [0, 0, 255]);
        // Along x the camera is on +x: the larger x wins.
        let p = ParticleFrame { x: vec![[0.25, 0.25, 0.25], [1.25, 0.25, 0.25]], v: vec![[0.0; 3], [25.0, 0.0, 0.0]] };
        assert_eq!(rasterize(&s, &p, &opts(View::X)).unwrap().pixel(5, 14), [255, 0, 0]);
    }

    #[test]
    fn regions_and_slices() {
        let s = scenery();
        let none = ParticleFrame::default();
        let img = rasterize(&s, &none, &opts(View::Y)).unwrap();
        let (planar, solid) = (Region::Planar.colours(), Region::Solid.colours());
        // Cell (1, 0, 0) is planar: column x = 1, z = 0 → pixels 10..20 × 10..20; its inside is
        // tinted, its border outlined; (2, *, 1) is solid: x = 2, z = 1 → 20..30 × 0..10.
        assert_eq!(img.pixel(15, 15), planar.0);
        assert_eq!(img.pixel(10, 15), planar.1);
        assert_eq!(img.pixel(25, 5), solid.0);
        assert_eq!(img.pixel(5, 5), [255, 255, 255]);
        // The slice j = 1 holds the solid but not the planar cell (which is at j = 0).
        let sliced = RenderOptions { slice: Some(Slice { axis: 1, index: 1 }), ..opts(View::Y) };
        let img = rasterize(&s, &none, &sliced).unwrap();
        assert_eq!(img.pixel(15, 15), [255, 255, 255]);
        assert_eq!(img.pixel(25, 5), solid.0);
        // A particle outside the slice is not drawn.
        let p = ParticleFrame { x: vec![[0.25, 0.25, 0.25]], v: vec![[0.0; 3]] };
        assert_eq!(rasterize(&s, &p, &sliced).unwrap().pixel(5, 14), [255, 255, 255]);
        assert!(rasterize(&s, &none, &RenderOptions { slice: Some(Slice { axis: 1, index: 3 }), ..opts(View::Y) })
            .unwrap_err()
            .to_string()
            .contains("outside the grid"));
        assert!(rasterize(&s, &none, &RenderOptions { slice: Some(Slice { axis: 0, index: 1 }), ..opts(View::Y) })
            .unwrap_err()
            .to_string()
            .contains("use --view x"));
    }

    #[test]
    fn tensors_are_classified_by_their_largest_westin_measure() {
        use nalgebra::Vector3;
        let (x, y) = (Vector3::x(), Vector3::y());
        assert_eq!(classify(&Tensor::IDENTITY), Region::Plain);
        assert_eq!(classify(&Tensor::isotropic(6.0).unwrap()), Region::Gain);
        assert_eq!(classify(&Tensor::from_eigen([1.0, 1.0, 1e-5], x, y).unwrap()), Region::Planar);
        assert_eq!(classify(&Tensor::from_eigen([1.0, 1e-2, 1e-2], x, y).unwrap()), Region::Linear);
    }

    #[test]
    fn options_parse() {
        assert_eq!("i=32".parse::<Slice>().unwrap(), Slice { axis: 0, index: 32 });
        assert_eq!("k = 3".parse::<Slice>().unwrap(), Slice { axis: 2, index: 3 });
        assert!("x=3".parse::<Slice>().is_err());
        assert!("j=-1".parse::<Slice>().is_err());
        assert!("w".parse::<View>().unwrap_err().contains("expected x, y or z"));
        let o = RenderOptions { view: View::X, slice: Some(Slice { axis: 1, index: 7 }), ..Default::default() };
        assert_eq!(picture_name(22, &o), "frame_00022_x_j7.png");
    }
}
