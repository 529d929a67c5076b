//! Table 1 of the thesis (AMD Ryzen 5 3600, 6 cores), with the scene file of each row.

/// One row of Table 1.
#[derive(Clone, Copy, Debug)]
pub struct Experiment {
    /// Row name as in the thesis.
    pub name: &'static str,
    /// Section.
    pub section: &'static str,
    /// Scene file under `scenes/`.
    pub scene: &'static str,
    pub grid: usize,
    /// Published particle count (as the text gives it; see `note`).
    pub particles: usize,
    pub tensor: &'static str,
    pub dt: f64,
    /// Published seconds per frame and total (h:mm:ss → seconds).
    pub seconds_per_frame: f64,
    pub total_seconds: f64,
    pub note: &'static str,
}

const fn hms(h: u32, m: u32, s: u32) -> f64 {
    (h * 3600 + m * 60 + s) as f64
}

pub const TABLE1: [Experiment; 10] = [
    Experiment {
        name: "pool",
        section: "5.1.1",
        scene: "pool.toml",
        grid: 64,
        particles: 491_520,
        tensor: "planar",
        dt: 0.03,
        seconds_per_frame: 21.43,
        total_seconds: hms(3, 34, 16),
        note: "",
    },
    Experiment {
        name: "cube",
        section: "5.1.1",
        scene: "cube.toml",
        grid: 64,
        particles: 185_220,
        tensor: "planar",
        dt: 0.01,
        seconds_per_frame: 9.94,
        total_seconds: hms(1, 39, 24),
        note: "Table 1 prints 85.220; the text says 185.220 = 21³·20",
    },
    Experiment {
        name: "dam",
        section: "5.1.2",
        scene: "dam.toml",
        grid: 45,
        particles: 126_000,
        tensor: "linear / planar",
        dt: 5e-3,
        seconds_per_frame: 3.67,
        total_seconds: hms(0, 36, 43),
        note: "",
    },
    Experiment {
        name: "cloth",
        section: "5.1.3",
        scene: "cloth_l3_02.toml",
        grid: 64,
        particles: 1_249_750,
        tensor: "planar",
        dt: 1e-3,
        seconds_per_frame: 99.31,
        total_seconds: hms(16, 33, 7),
        note: "emitted over 5 s; the scene starts empty",
    },
    Experiment {
        name: "isotropic",
        section: "5.1.4",
        scene: "isotropic.toml",
        grid: 64,
        particles: 327_680,
        tensor: "isotropic",
        dt: 0.01,
        seconds_per_frame: 9.22,
        total_seconds: hms(1, 32, 12),
        note: "",
    },
    Experiment {
        name: "projection",
        section: "5.2.1",
        scene: "projection_planar.toml",
        grid: 30,
        particles: 32_000,
        tensor: "planar",
        dt: 0.01,
        seconds_per_frame: 0.675,
        total_seconds: hms(0, 6, 45),
        note: "",
    },
    Experiment {
        name: "parameters",
        section: "5.2.2",
        scene: "parameters_d.toml",
        grid: 30,
        particles: 32_000,
        tensor: "linear",
        dt: 0.01,
        seconds_per_frame: 0.753,
        total_seconds: hms(0, 7, 32),
        note: "variant (d)",
    },
    Experiment {
        name: "discontinuous",
        section: "5.2.3",
        scene: "discontinuous.toml",
        grid: 30,
        particles: 32_000,
        tensor: "linear",
        dt: 0.01,
        seconds_per_frame: 1.108,
        total_seconds: hms(0, 11, 5),
        note: "",
    },
    Experiment {
        name: "previous (face)",
        section: "5.3",
        scene: "comparison_face.toml",
        grid: 30,
        particles: 32_000,
        tensor: "linear",
        dt: 0.01,
        seconds_per_frame: 1.156,
        total_seconds: hms(0, 11, 34),
        note: "",
    },
    Experiment {
        name: "new (face+edge)",
        section: "5.3",
        scene: "comparison_face_edge.toml",
        grid: 30,
        particles: 32_000,
        tensor: "linear",
        dt: 0.01,
        seconds_per_frame: 0.805,
        total_seconds: hms(0, 8, 3),
        note: "",
    },
];

/// Format seconds as h:mm:ss.
pub fn hms_string(s: f64) -> String {
    let s = s.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60)
}
