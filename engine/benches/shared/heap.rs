//! A counting global allocator: live heap bytes of the whole program, and the bytes the engine
//! owns. Memory is attributed to the engine when allocated or freed inside [`in_engine`]: the
//! soak clones every input inside it (so what the engine keeps was allocated there) and drains
//! the outputs inside it (so what the engine hands out is freed there). The benches are single
//! threaded, so one flag is enough.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};

pub struct Counting;

static LIVE: AtomicI64 = AtomicI64::new(0);
static ENGINE: AtomicI64 = AtomicI64::new(0);
static ENGINE_BIG: AtomicI64 = AtomicI64::new(0);
static IN_ENGINE: AtomicBool = AtomicBool::new(false);

/// Allocations at least this large are counted apart: a collection's whole buffer (a `Vec`
/// doubling, a hash table resized), where growth shows as a step.
pub const BIG_BYTES: usize = 1 << 20;

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// `size` bytes allocated (`sign` 1) or freed (`sign` -1).
fn count(size: usize, sign: i64) {
    let delta = sign * size as i64;
    LIVE.fetch_add(delta, Ordering::Relaxed);
    if IN_ENGINE.load(Ordering::Relaxed) {
        ENGINE.fetch_add(delta, Ordering::Relaxed);
        if size >= BIG_BYTES {
            ENGINE_BIG.fetch_add(delta, Ordering::Relaxed);
        }
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator; only counters are added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if !p.is_null() {
            count(layout.size(), 1);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if !p.is_null() {
            count(layout.size(), 1);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        count(layout.size(), -1);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if !p.is_null() {
            count(layout.size(), -1);
            count(new_size, 1);
        }
        p
    }
}

/// Live heap bytes of the whole program (engine, simulator, bench).
pub fn live_bytes() -> i64 {
    LIVE.load(Ordering::Relaxed)
}

/// Bytes allocated inside [`in_engine`] and not yet freed.
pub fn engine_bytes() -> i64 {
    ENGINE.load(Ordering::Relaxed)
}

/// The part of [`engine_bytes`] in allocations of at least [`BIG_BYTES`].
pub fn engine_big_bytes() -> i64 {
    ENGINE_BIG.load(Ordering::Relaxed)
}

/// Run `f` with its allocations and frees counted as the engine's.
pub fn in_engine<R>(f: impl FnOnce() -> R) -> R {
    let was = IN_ENGINE.swap(true, Ordering::Relaxed);
    let r = f();
    IN_ENGINE.store(was, Ordering::Relaxed);
    r
}
