//! The hot path allocates nothing: stepping a vector env (without an episode end) makes no
//! heap allocation on the threads that step it, with or without feature maps, in the thesis
//! and the game profile (detection model and game scenes). Only the pool's
//! threads are counted: the test harness's own threads may allocate while the test runs.
//!
//! With one stepping thread the count is exactly zero. With two, rayon's work stealing goes
//! through crossbeam-epoch, which allocates a ~2 KiB bag now and then (a thread's first pin, a
//! full garbage bag): a few allocations per hundreds of steps, independent of the simulation,
//! so that case is bounded rather than zero — a per-step allocation would show 500+.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use lookout_sim::{EnvConfig, Profile};
use lookout_sim::VecEnv;

struct CountingAllocator;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// Id of the pool whose threads are counted (0: none). Pools of earlier measurements wind
/// down in the background and must not count.
static MEASURED_POOL: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Id of the pool this thread belongs to (0: not a pool thread).
    static POOL_ID: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let pool = POOL_ID.with(Cell::get);
        if pool != 0 && pool == MEASURED_POOL.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations_during_steps(preset: &str, profile: Profile, threads: usize, pool_id: usize) -> usize {
    let cfg = Arc::new(EnvConfig::preset(preset, profile).unwrap());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .start_handler(move |_| POOL_ID.with(|c| c.set(pool_id)));
    let pool = Arc::new(pool.build().unwrap());
    let mut v = VecEnv::new(cfg, 3, &[0, 1, 2, 3, 4, 5, 6, 7])
        .unwrap()
        .with_thread_pool(Arc::clone(&pool));
    let actions = vec![0.25f32; v.num_envs() * v.action_dim()];
    pool.install(|| {
        for _ in 0..20 {
            v.step(&actions).unwrap();
        }
        MEASURED_POOL.store(pool_id, Ordering::SeqCst);
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..500 {
            v.step(&actions).unwrap();
        }
        ALLOCATIONS.load(Ordering::SeqCst) - before
    })
}

const PRESETS: [&str; 4] = [
    "pattern_base",
    "position_history",
    "absolute_base",
    "pattern_base_maps",
];

/// One test, so no other test's pool counts into the shared counter while it runs.
#[test]
fn stepping_allocates_nothing() {
    for (i, preset) in PRESETS.iter().enumerate() {
        for (j, profile) in [Profile::Thesis, Profile::Game].into_iter().enumerate() {
            let n = allocations_during_steps(preset, profile, 1, 2 * i + j + 1);
            assert_eq!(n, 0, "{preset} ({profile:?}) on one thread");
        }
    }
    for (i, preset) in PRESETS.iter().enumerate() {
        let n = allocations_during_steps(preset, Profile::Thesis, 2, 2 * PRESETS.len() + i + 1);
        assert!(n <= 16, "{preset} on two threads: {n} allocations in 500 steps");
    }
}
