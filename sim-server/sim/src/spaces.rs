//! The spaces of a configured env in the wire's terms ([`lookout_proto::Spaces`]), computed in
//! this one place: what a soccer worker advertises and what a deployment checks a model by.

use lookout_proto::{ObsPart, Spaces};

use crate::action::{ACTION_HIGH, ACTION_LOW};
use crate::config::EnvConfig;
use crate::maps::map_shape;
use crate::observation::ObservationLayout;

/// The observation and action spaces of the envs `config` builds.
pub fn spaces(config: &EnvConfig) -> Spaces {
    let layout = ObservationLayout::new(&config.observation);
    Spaces {
        obs_dim: wire_count(layout.dim()),
        obs_parts: layout
            .parts()
            .iter()
            .map(|part| ObsPart {
                name: part.name().to_owned(),
                dims: wire_count(part.dims()),
            })
            .collect(),
        map_shape: map_shape(&config.observation.maps).map(|shape| shape.map(wire_count)),
        action_dim: wire_count(config.action.kind.dims()),
        action_low: ACTION_LOW,
        action_high: ACTION_HIGH,
    }
}

/// `n` as the wire's `u32`; a count past it saturates, which `Spaces::check_bounds` refuses.
fn wire_count(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{preset_names, Profile};
    use crate::vec_env::VecEnv;

    #[test]
    fn every_preset_has_the_spaces_its_envs_step_with() {
        for name in preset_names() {
            for profile in [Profile::Thesis, Profile::Game] {
                let config = EnvConfig::preset(&name, profile).unwrap();
                let envs = VecEnv::new(std::sync::Arc::new(config.clone()), 0, &[0]).unwrap();
                let spaces = spaces(&config);
                assert_eq!(spaces.check_bounds(), Ok(()), "{name}");
                assert_eq!(
                    (
                        spaces.obs_dim as usize,
                        spaces.map_len(),
                        spaces.action_dim as usize
                    ),
                    (envs.obs_dim(), envs.map_len(), envs.action_dim()),
                    "{name} {profile:?}"
                );
                let parts: usize = spaces.obs_parts.iter().map(|p| p.dims as usize).sum();
                assert_eq!(parts, envs.obs_dim(), "{name}");
            }
        }
    }
}
