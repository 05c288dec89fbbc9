//! Which layer and stage the run is in now, readable without allocating:
//! the binary's allocator names them when memory runs out mid-stage
//! (`main.rs`, `ReportingAllocator`).

use super::Stage;
use std::sync::atomic::{AtomicU32, AtomicU8, Ordering};

static LAYER: AtomicU32 = AtomicU32::new(0);
static STAGE: AtomicU8 = AtomicU8::new(0);

const NAMES: [&str; 5] = ["(no stage)", "deposit", "alpha", "melt", "surface"];

/// The run enters `stage` of `layer`.
pub fn enter(layer: u32, stage: Stage) {
    LAYER.store(layer, Ordering::Relaxed);
    let i = match stage {
        Stage::Deposit => 1,
        Stage::Alpha => 2,
        Stage::Melt => 3,
        Stage::Surface => 4,
    };
    STAGE.store(i, Ordering::Relaxed);
}

/// The run left its stages (done or failed).
pub fn leave() {
    LAYER.store(0, Ordering::Relaxed);
    STAGE.store(0, Ordering::Relaxed);
}

/// The layer (0: none) and the stage's name now.
pub fn now() -> (u32, &'static str) {
    let i = usize::from(STAGE.load(Ordering::Relaxed));
    (LAYER.load(Ordering::Relaxed), NAMES.get(i).copied().unwrap_or(NAMES[0]))
}

/// The system allocator, except that an allocation that fails ends the
/// process with exit code 2 and one line naming the layer, the stage and
/// the size, instead of Rust's abort (and backtrace). The binary installs
/// it as its global allocator; the message is written from a stack buffer,
/// as nothing may allocate then. `run_scene` first tries the plan's memory
/// in one block (through the system allocator, failing gently), so this
/// catches what the plan did not count, or a limit that lets the plan's
/// block through but not the many blocks a run holds.
pub struct ReportingAllocator;

/// Exit code of a run that ran out of memory (as for a plan that does not
/// fit: the input asks for more than the machine has).
pub const EXIT_OUT_OF_MEMORY: i32 = 2;

fn out_of_memory(bytes: usize) -> ! {
    use std::io::Write;
    let (layer, stage) = now();
    let mut buf = [0u8; 512];
    let mut w = std::io::Cursor::new(&mut buf[..]);
    let mib = bytes as f64 / (1024.0 * 1024.0);
    let _ = if layer > 0 { write!(w, "error: layer {layer}, stage {stage}: ") } else { write!(w, "error: {stage}: ") };
    let _ = writeln!(
        w,
        "out of memory: could not allocate {bytes} bytes ({mib:.1} MiB): the machine, or a limit on the process \
         (ulimit -v, a container), gives less than the run needs; what the run directory holds stays valid (the \
         last checkpoint included): free memory or use larger cells (mesh.cell_size), then rerun with --resume"
    );
    let n = usize::try_from(w.position()).unwrap_or(0).min(buf.len());
    let _ = std::io::stderr().write_all(&buf[..n]);
    std::process::exit(EXIT_OUT_OF_MEMORY)
}

// SAFETY: every call is forwarded to the system allocator with the same
// arguments; only a null result (failure) is handled, by ending the process.
unsafe impl std::alloc::GlobalAlloc for ReportingAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        // SAFETY: the caller's contract for `alloc` is passed on unchanged.
        let p = unsafe { std::alloc::System.alloc(layout) };
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: std::alloc::Layout) -> *mut u8 {
        // SAFETY: as for `alloc`.
        let p = unsafe { std::alloc::System.alloc_zeroed(layout) };
        if p.is_null() {
            out_of_memory(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: `ptr` came from this allocator, that is from `System`.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        // SAFETY: as for `dealloc`; the caller's contract for `realloc` holds.
        let p = unsafe { std::alloc::System.realloc(ptr, layout, new_size) };
        if p.is_null() {
            out_of_memory(new_size);
        }
        p
    }
}
