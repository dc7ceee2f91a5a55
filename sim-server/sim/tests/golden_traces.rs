//! Golden step traces: every profile (thesis, reference, game) on a vector preset and a maps
//! preset, stepped 400 times from a fixed seed under fixed actions with 150-step episodes (so
//! the trace crosses two auto-resets), compared bit for bit with `tests/golden/step_traces.txt`.
//!
//! Each line of the file is one vector step: the step index, every env's reward as the bits of
//! its `f32`, the done flags (`.` running, `T` truncated, `E` terminated), and FNV-1a hashes of
//! the observations, the maps, the terminal observations and the finished episodes' summaries.
//! A mismatch names the first line that differs, so a change shows where the trace leaves the
//! pinned one. These pin the simulation's outputs through optimisations of its step: a change
//! that means to alter a float re-blesses the file with `LOOKOUT_BLESS_GOLDEN=1 cargo test
//! --release -p lookout-sim --test golden_traces` and says why in its commit.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Arc;

use lookout_sim::{EnvConfig, Profile, VecEnv};

/// (preset, profile) pairs traced, in file order.
const TRACED: &[(&str, Profile)] = &[
    ("pattern_base", Profile::Thesis),
    ("velocity_history_maps", Profile::Thesis),
    ("pattern_base", Profile::Reference),
    ("velocity_history_maps", Profile::Reference),
    ("pattern_base", Profile::Game),
    ("absolute_demo_maps", Profile::Game),
];

const STEPS: u32 = 400;
const EPISODE_STEPS: u32 = 150;
const RUN_SEED: u64 = 11;
const ENV_INDICES: [u64; 3] = [0, 5, 9];

/// FNV-1a over bytes.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(mut self, bytes: &[u8]) -> Self {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        self
    }
    fn f32s(self, xs: &[f32]) -> Self {
        xs.iter().fold(self, |h, x| h.bytes(&x.to_le_bytes()))
    }
    fn f64s(self, xs: &[f64]) -> Self {
        xs.iter().fold(self, |h, x| h.bytes(&x.to_le_bytes()))
    }
}

/// The flag of one env: `.` running, `T` truncated, `E` terminated (the episode ended).
fn flag(terminated: bool, truncated: bool) -> char {
    match (terminated, truncated) {
        (true, _) => 'E',
        (false, true) => 'T',
        (false, false) => '.',
    }
}

/// The trace of one (preset, profile): a header line, then one line per step.
fn trace(preset: &str, profile: Profile) -> String {
    let mut cfg = EnvConfig::preset(preset, profile).unwrap();
    cfg.episode_steps = EPISODE_STEPS;
    let mut envs = VecEnv::new(Arc::new(cfg), RUN_SEED, &ENV_INDICES).unwrap();
    let dims = envs.action_dim();
    let mut out = format!("# {preset} {}\n", profile.name());
    for step in 0..STEPS {
        let actions: Vec<f32> = (0..ENV_INDICES.len() * dims)
            .map(|i| ((step as f32) * 0.29 + i as f32 * 1.3).sin())
            .collect();
        envs.step(&actions).unwrap();
        let rewards: Vec<String> = envs
            .rewards()
            .iter()
            .map(|r| format!("{:08x}", r.to_bits()))
            .collect();
        let flags: String = envs
            .terminated()
            .iter()
            .zip(envs.truncated())
            .map(|(&x, &t)| flag(x, t))
            .collect();
        let summaries = envs.finished().iter().fold(Fnv::new(), |h, f| {
            let s = &f.summary;
            h.bytes(&(f.slot as u64).to_le_bytes()).f64s(&[
                s.episode_return,
                s.mean_ball_confidence,
                s.mean_robot_confidence,
                s.ball_visible_fraction,
                s.mean_visible_robots,
            ])
        });
        writeln!(
            out,
            "{step} {} {flags} {:016x} {:016x} {:016x} {:016x}",
            rewards.join(","),
            Fnv::new().f32s(envs.obs()).0,
            Fnv::new().bytes(envs.maps()).0,
            Fnv::new().f32s(envs.terminal_obs()).bytes(envs.terminal_maps()).0,
            summaries.0,
        )
        .unwrap();
    }
    out
}

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/step_traces.txt")
}

#[test]
fn every_profile_steps_as_the_golden_traces_pin() {
    let traced: String = TRACED
        .iter()
        .map(|&(preset, profile)| trace(preset, profile))
        .collect();
    let path = golden_path();
    if std::env::var_os("LOOKOUT_BLESS_GOLDEN").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &traced).unwrap();
        return;
    }
    let golden = std::fs::read_to_string(&path).expect("tests/golden/step_traces.txt (bless to create)");
    let first_difference = golden
        .lines()
        .zip(traced.lines())
        .enumerate()
        .find(|(_, (want, got))| want != got);
    if let Some((line, (want, got))) = first_difference {
        let section = golden
            .lines()
            .take(line + 1)
            .filter(|l| l.starts_with('#'))
            .last();
        panic!(
            "trace differs at line {} ({}):\n  golden: {want}\n  now:    {got}",
            line + 1,
            section.unwrap_or("?")
        );
    }
    assert_eq!(
        golden.lines().count(),
        traced.lines().count(),
        "trace length changed"
    );
}

#[test]
fn the_traces_cross_episode_ends() {
    let trace = trace("pattern_base", Profile::Thesis);
    let ends = trace
        .lines()
        .filter(|l| l.contains('T') && !l.starts_with('#'))
        .count();
    assert_eq!(
        ends, 2,
        "two auto-resets of all envs in {STEPS} steps of {EPISODE_STEPS}-step episodes"
    );
}
