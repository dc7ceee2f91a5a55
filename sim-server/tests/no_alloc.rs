//! The hot path allocates nothing: stepping a vector env (without an episode end) makes no
//! heap allocation, with or without feature maps.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use lookout_sim::config::{EnvConfig, Profile};
use lookout_sim::vec_env::VecEnv;

struct CountingAllocator;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations_during_steps(preset: &str) -> usize {
    let cfg = Arc::new(EnvConfig::preset(preset, Profile::Default).unwrap());
    let pool = Arc::new(rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap());
    let mut v = VecEnv::new(cfg, 3, &[0, 1, 2, 3, 4, 5, 6, 7])
        .unwrap()
        .with_thread_pool(Arc::clone(&pool));
    let actions = vec![0.25f32; v.num_envs() * v.action_dim()];
    pool.install(|| {
        for _ in 0..20 {
            v.step(&actions).unwrap();
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for _ in 0..500 {
            v.step(&actions).unwrap();
        }
        ALLOCATIONS.load(Ordering::SeqCst) - before
    })
}

#[test]
fn stepping_allocates_nothing() {
    for preset in [
        "pattern_base",
        "position_history",
        "absolute_base",
        "pattern_base_maps",
    ] {
        assert_eq!(allocations_during_steps(preset), 0, "{preset}");
    }
}
