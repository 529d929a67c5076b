//! Lanes: a group of points the particle kernels compute together, one `f64` operation per
//! lane, so that the compiler can carry a group in vector registers while every point keeps
//! the bits it has alone. [`dispatch`] runs a kernel compiled for AVX2 where the CPU has it
//! (the same operations; only the instructions that carry them change).

/// The arithmetic the interpolation kernels are written in: `f64` for one point, [`Lanes`]
/// for several (each lane an `f64` operation, so a kernel gives every lane the bits it gives
/// that point alone).
pub trait Real: Copy + std::ops::Add<Output = Self> + std::ops::Sub<Output = Self> + std::ops::Mul<Output = Self> {
    fn splat(v: f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
}

/// Points the particle kernels process together ([`crate::layout::LaneStencil`]): 4, an AVX2 vector of `f64`.
pub const LANES: usize = 4;

/// One `f64` per point of a group of [`LANES`] points; every operation is lane by lane (an
/// IEEE operation per lane, so the compiler may use vector instructions without changing a
/// bit).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Lanes(pub [f64; LANES]);

impl Lanes {
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Lanes(std::array::from_fn(f))
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl std::ops::$tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                let mut r = [0.0; LANES];
                for l in 0..LANES {
                    r[l] = self.0[l] $op o.0[l];
                }
                Lanes(r)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);

impl Real for Lanes {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; LANES])
    }
}

/// A particle kernel over lanes, as a value: [`dispatch`] runs it compiled for AVX2 where
/// the CPU has it. (A trait rather than a closure: `run` is `#[inline(always)]` in each
/// implementation, so its body is compiled inside the AVX2 function; a closure was called,
/// not inlined, and ran the baseline build.)
pub trait Kernel {
    fn run(self);
}

/// Which build of the lane kernels [`dispatch`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// The AVX2 build where the CPU has it, else the baseline one (the default).
    Auto,
    /// The baseline build (x86-64's SSE2), for measuring the two and comparing their bits.
    Baseline,
}

static BASELINE: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Choose the build [`dispatch`] runs from now on (process-wide).
pub fn set_simd(s: Simd) {
    BASELINE.store(s == Simd::Baseline, std::sync::atomic::Ordering::Relaxed);
}

/// Whether [`dispatch`] runs the AVX2 build (the setting is [`Simd::Auto`] and the CPU has
/// AVX2).
#[inline(always)]
pub fn avx2_active() -> bool {
    #[cfg(target_arch = "x86_64")]
    if !BASELINE.load(std::sync::atomic::Ordering::Relaxed) {
        return std::arch::is_x86_feature_detected!("avx2");
    }
    false
}

/// `k.run()`, compiled a second time for AVX2 and run that way when the CPU has it (and
/// [`Simd::Auto`] is set). The kernel's arithmetic is the same IEEE operations either way
/// (Rust never contracts a multiply and an add into a fused one), so the results are the
/// same bits.
#[inline(always)]
pub fn dispatch(k: impl Kernel) {
    #[cfg(target_arch = "x86_64")]
    if avx2_active() {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { avx2(k) };
    }
    k.run()
}

/// `k.run()` with AVX2 enabled.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2(k: impl Kernel) {
    k.run()
}
