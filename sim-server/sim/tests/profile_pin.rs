//! The thesis and reference profiles are pinned bit for bit: observations, maps, rewards and
//! the episode metrics of a few presets under fixed actions hash to the values measured before
//! the `game` profile's additions (the thesis profile when the camera chain was corrected, commit
//! cc60fb9, before the detection model and game scenes; the reference profile at commit
//! eb982e7, before the head dynamics of SPEC 12.5). Those additions are switched off in both
//! profiles, so nothing the learner sees there may change.

use std::sync::Arc;

use lookout_sim::{EnvConfig, Profile, VecEnv};

/// FNV-1a over bytes.
struct Fnv(u64);

impl Fnv {
    fn bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f64(&mut self, x: f64) {
        self.bytes(&x.to_le_bytes());
    }
}

/// The hash of 1500 steps of 2 envs of `preset` (seed 7) under a fixed sequence of actions.
fn trajectory_hash(preset: &str, profile: Profile) -> u64 {
    let mut cfg = EnvConfig::preset(preset, profile).unwrap();
    cfg.episode_steps = 700;
    let mut envs = VecEnv::new(Arc::new(cfg), 7, &[0, 3]).unwrap();
    let mut hash = Fnv(0xcbf2_9ce4_8422_2325);
    let dims = envs.action_dim();
    for step in 0..1500u32 {
        let actions: Vec<f32> = (0..2 * dims).map(|i| ((step as f32) * 0.37 + i as f32).sin()).collect();
        envs.step(&actions).unwrap();
        envs.obs().iter().for_each(|x| hash.bytes(&x.to_le_bytes()));
        envs.rewards().iter().for_each(|x| hash.bytes(&x.to_le_bytes()));
        hash.bytes(envs.maps());
        for i in 0..2 {
            let s = envs.env(i).episode_summary();
            for x in [s.episode_return, s.mean_ball_confidence, s.mean_robot_confidence, s.ball_visible_fraction, s.mean_visible_robots] {
                hash.f64(x);
            }
        }
    }
    hash.0
}

fn hashes(pinned: &[(&'static str, u64)], profile: Profile) -> Vec<(&'static str, u64)> {
    pinned.iter().map(|&(preset, _)| (preset, trajectory_hash(preset, profile))).collect()
}

#[test]
fn the_thesis_profile_is_what_it_was_after_the_chain_fix() {
    assert_eq!(hashes(THESIS, Profile::Thesis), THESIS, "the thesis profile changed");
}

#[test]
fn the_game_profile_is_what_issue_19_revised() {
    assert_eq!(hashes(GAME, Profile::Game), GAME, "the game profile changed");
}

#[test]
fn the_reference_profile_is_what_it_was_before_the_head_dynamics() {
    assert_eq!(hashes(REFERENCE, Profile::Reference), REFERENCE, "the reference profile changed");
}

/// Measured at commit cc60fb9 (the corrected camera chain, before the detection model and
/// game scenes) with this file's `trajectory_hash`.
const THESIS: &[(&str, u64)] = &[
    ("position_base", 16897272987043322751),
    ("pattern_base", 6005776033481697291),
    ("absolute_history", 12304890570932446215),
    ("velocity_demo_maps", 6696870947950381290),
];

/// Measured at commit eb982e7 (before the head dynamics) with this file's `trajectory_hash`.
const REFERENCE: &[(&str, u64)] = &[
    ("position_base", 6440686633706222858),
    ("pattern_base", 16976873214222429381),
    ("absolute_history", 9526066220414544998),
    ("velocity_demo_maps", 11412841931644569026),
];

/// Measured at commit d56fe31 (SPEC 12.1 revised and 12.5, the recipe's training code) with
/// this file's `trajectory_hash`.
const GAME: &[(&str, u64)] = &[
    ("position_base", 680220900818846808),
    ("pattern_base", 11711373989715025533),
    ("absolute_history", 64208052577078586),
    ("velocity_demo_maps", 245866135911297021),
];
