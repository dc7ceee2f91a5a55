//! What the learner is told about a session's envs: the [`EnvSpec`] of its spaces, and the
//! wire form of a finished episode's summary.

use lookout_proto::{EnvSpec, EpisodeEnd, ObsPart};

use crate::config::Profile;
use crate::maps::{Grid, MAP_CHANNELS};
use crate::vec_env::{FinishedEpisode, VecEnv};

/// Every action component is a normalised value in `[ACTION_LOW, ACTION_HIGH]`.
const ACTION_LOW: f32 = -1.0;
/// See [`ACTION_LOW`].
const ACTION_HIGH: f32 = 1.0;

fn to_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The spaces and resolved configuration of `envs`, opened as `preset` under `profile`.
pub(crate) fn env_spec(envs: &VecEnv, preset: &str, profile: Profile) -> EnvSpec {
    let cfg = envs.config();
    let map_shape = (envs.map_len() > 0).then(|| {
        let grid = Grid::new(cfg.observation.maps.cells_per_m);
        debug_assert_eq!(MAP_CHANNELS * grid.len(), envs.map_len());
        [to_u32(MAP_CHANNELS), to_u32(grid.rows), to_u32(grid.cols)]
    });
    EnvSpec {
        preset: preset.to_owned(),
        profile: profile.name().to_owned(),
        obs_dim: to_u32(envs.obs_dim()),
        obs_parts: envs
            .layout()
            .parts()
            .iter()
            .map(|part| ObsPart {
                name: part.name().to_owned(),
                dims: to_u32(part.dims()),
            })
            .collect(),
        map_shape,
        action_dim: to_u32(envs.action_dim()),
        action_low: ACTION_LOW,
        action_high: ACTION_HIGH,
        episode_steps: cfg.episode_steps,
        dt_s: cfg.dt_s,
        config_toml: cfg.to_toml(),
    }
}

/// The wire form of a finished episode (a worker always sends `worker_lost = false`).
pub(crate) fn episode_end(finished: &FinishedEpisode) -> EpisodeEnd {
    let s = &finished.summary;
    EpisodeEnd {
        slot: to_u32(finished.slot),
        length: s.length,
        episode_return: s.episode_return,
        mean_ball_confidence: s.mean_ball_confidence,
        std_ball_confidence: s.std_ball_confidence,
        mean_robot_confidence: s.mean_robot_confidence,
        std_robot_confidence: s.std_robot_confidence,
        ball_visible_fraction: s.ball_visible_fraction,
        mean_visible_robots: s.mean_visible_robots,
        worker_lost: false,
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::config::EnvConfig;

    #[test]
    fn the_spec_describes_the_envs() {
        let cfg = Arc::new(EnvConfig::preset("pattern_base_maps", Profile::Default).unwrap());
        let envs = VecEnv::new(cfg, 0, &[0]).unwrap();
        let spec = env_spec(&envs, "pattern_base_maps", Profile::Default);
        assert_eq!(spec.obs_dim as usize, envs.obs_dim());
        assert_eq!(spec.obs_parts.iter().map(|p| p.dims).sum::<u32>(), spec.obs_dim);
        assert_eq!(spec.map_len(), envs.map_len());
        assert_eq!(spec.map_shape, Some([2, 60, 90]));
        assert_eq!(
            (spec.action_dim, spec.action_low, spec.action_high),
            (4, -1.0, 1.0)
        );
        assert_eq!(spec.profile, "default");
        let back: EnvConfig = toml::from_str(&spec.config_toml).unwrap();
        assert_eq!(&back, envs.config());
    }
}
