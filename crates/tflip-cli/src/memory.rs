//! The process keeps the memory it frees (glibc's malloc on Linux).
//!
//! glibc hands a freed block above its mmap threshold back to the kernel, and trims the top
//! of a heap once more than its trim threshold lies free there; both thresholds start small
//! (128 KiB, 256 KiB) and only grow as blocks are freed. The step allocates grid-sized
//! scratch every time (P2G's accumulators, the system's rows, an AMG level's matrices), so
//! with the defaults the same pages were returned and faulted in again, zeroed by the
//! kernel, step after step. Measured side by side with `TFLIP_MALLOC=default` (the same
//! binary, alternated `bench-step`): P2G on the face + edge 5.3 scene 3.8 → 2.5 ms per step,
//! the step 17 → 15 ms; see README "Memory".
//!
//! Set: blocks up to 32 MiB (glibc's largest mmap threshold on 64-bit) come from the heap,
//! and a heap is never trimmed, so freed memory is reused without a fault. The cost is a
//! resident size that stays at the run's peak. Arithmetic is untouched: the same bits.

/// The environment variable that keeps glibc's defaults (`TFLIP_MALLOC=default`), for
/// measuring the difference.
pub const ENV: &str = "TFLIP_MALLOC";

/// Apply the setting (see the module docs) unless [`ENV`] is `default`; returns whether it
/// was applied. Call before the first large allocation.
pub fn keep_freed_memory() -> Result<bool, String> {
    match std::env::var(ENV).as_deref() {
        Ok("default") => return Ok(false),
        Ok("") | Ok("keep") | Err(std::env::VarError::NotPresent) => {}
        Ok(o) => return Err(format!("{ENV}={o}: expected \"default\" (glibc's own) or \"keep\" (the default)")),
        Err(e) => return Err(format!("{ENV}: {e}")),
    }
    apply()
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn apply() -> Result<bool, String> {
    const MMAP_THRESHOLD: i32 = 32 << 20;
    // SAFETY: `mallopt` only sets malloc parameters; it is called before any thread is
    // started and takes plain integers.
    let ok = unsafe { libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1 && libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX) == 1 };
    if ok {
        Ok(true)
    } else {
        Err("mallopt refused the mmap or trim threshold".into())
    }
}

/// Other platforms: their allocator as it is.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn apply() -> Result<bool, String> {
    Ok(false)
}
