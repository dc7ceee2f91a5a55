//! Attributes (SB3 `get_attr` / `set_attr`) and rendering of a session's envs.
//!
//! Built-in attributes are read-only: the worker's `preset`, `profile`, `config` (the
//! resolved configuration), `spec` (the `EnvSpec` as JSON) and `render_mode` (`"rgb_array"`,
//! or `null` for envs that do not render), then the environment's own
//! ([`ServedEnvs::attribute_names`]). Any other name is a per-slot user attribute: `set_attr`
//! stores a JSON value, `get_attr` returns it. The store is bounded so a learner cannot
//! exhaust the worker's memory.

use lookout_env_api::ServedEnvs;
use lookout_proto::{RenderReply, MAX_MESSAGE_BYTES};
use serde_json::json;

use crate::error::RequestError;
use crate::limits::MAX_NAME_BYTES;
use crate::session::Session;

/// Largest render scale, pixels per metre of the scene.
pub(crate) const MAX_PX_PER_M: u32 = 100;
/// The worker's own built-in attributes.
const WORKER_ATTRIBUTES: [&str; 5] = ["preset", "profile", "config", "spec", "render_mode"];

/// Every built-in attribute of `envs`, comma-separated, in order.
fn built_ins(envs: &dyn ServedEnvs) -> String {
    WORKER_ATTRIBUTES
        .iter()
        .chain(envs.attribute_names())
        .copied()
        .collect::<Vec<_>>()
        .join(", ")
}

impl Session {
    /// Whether `name` is a built-in (read-only) attribute.
    fn is_built_in(&self, name: &str) -> bool {
        WORKER_ATTRIBUTES.contains(&name) || self.envs().attribute_names().contains(&name)
    }

    /// The slots a request names (empty = all), each checked against the session's size;
    /// a list longer than the session or with a slot twice is refused.
    fn slots(&self, requested: &[u32]) -> Result<Vec<usize>, RequestError> {
        let num_envs = self.envs().num_envs();
        if requested.is_empty() {
            return Ok((0..num_envs).collect());
        }
        let mut seen = vec![false; num_envs];
        let twice = requested
            .iter()
            .any(|&slot| (slot as usize) < num_envs && std::mem::replace(&mut seen[slot as usize], true));
        if requested.len() > num_envs || twice {
            return Err(RequestError::SlotList {
                got: requested.len(),
                num_envs,
            });
        }
        requested
            .iter()
            .map(|&slot| {
                usize::try_from(slot)
                    .ok()
                    .filter(|&s| s < num_envs)
                    .ok_or(RequestError::SlotOutOfRange { slot, num_envs })
            })
            .collect()
    }

    /// One JSON value of attribute `name` per requested slot; refused before the values
    /// add up to more than one message.
    pub(crate) fn get_attr(&self, name: &str, slots: &[u32]) -> Result<Vec<String>, RequestError> {
        let max = MAX_MESSAGE_BYTES - 1024;
        let mut bytes = 0usize;
        self.slots(slots)?
            .into_iter()
            .map(|slot| {
                let value = self.attr_of(name, slot)?;
                bytes += value.len() + 8;
                if bytes > max {
                    return Err(RequestError::ReplyTooLarge { max });
                }
                Ok(value)
            })
            .collect()
    }

    fn attr_of(&self, name: &str, slot: usize) -> Result<String, RequestError> {
        let value = match name {
            "preset" => json!(self.spec().preset),
            "profile" => json!(self.spec().profile),
            "config" => json!(self.spec().config_toml),
            "spec" => json!(self.spec()),
            "render_mode" => json!(self.envs().frame_size_px(1).map(|_| "rgb_array")),
            _ => match self.envs().attribute(name, slot) {
                Some(value) => value,
                None => {
                    return self.attrs.slots[slot].get(name).cloned().ok_or_else(|| {
                        RequestError::UnknownAttribute {
                            name: name.to_owned(),
                            slot: u32::try_from(slot).unwrap_or(u32::MAX),
                            built_ins: built_ins(self.envs()),
                        }
                    })
                }
            },
        };
        Ok(value.to_string())
    }

    /// Stores the JSON `value_json` as user attribute `name` of the requested slots.
    pub(crate) fn set_attr(&mut self, name: &str, value_json: &str, slots: &[u32]) -> Result<(), RequestError> {
        if self.is_built_in(name) {
            return Err(RequestError::ReadOnlyAttribute {
                name: name.to_owned(),
                built_ins: built_ins(self.envs()),
            });
        }
        if name.is_empty() || name.len() > MAX_NAME_BYTES {
            return Err(RequestError::AttributeLimit(format!(
                "attribute names must be 1 to {MAX_NAME_BYTES} bytes, got {}",
                name.len()
            )));
        }
        let value: serde_json::Value = serde_json::from_str(value_json).map_err(|e| RequestError::BadJson {
            what: "value_json",
            problem: e.to_string(),
        })?;
        let canonical = value.to_string();
        for slot in self.slots(slots)? {
            self.attrs.set(slot, name, &canonical)?;
        }
        Ok(())
    }

    /// RGB frames of the requested slots at `px_per_m`, concatenated.
    pub(crate) fn render(&mut self, slots: &[u32], px_per_m: u32) -> Result<RenderReply, RequestError> {
        if !(1..=MAX_PX_PER_M).contains(&px_per_m) {
            return Err(RequestError::PxPerM {
                got: px_per_m,
                max: MAX_PX_PER_M,
            });
        }
        let slots = self.slots(slots)?;
        let Some((width_px, height_px)) = self.envs().frame_size_px(px_per_m) else {
            return Err(RequestError::NoFrames);
        };
        let frame_len = width_px as usize * height_px as usize * 3;
        let bytes = frame_len.saturating_mul(slots.len());
        if bytes > MAX_MESSAGE_BYTES - 1024 {
            return Err(RequestError::FramesTooLarge {
                frames: slots.len(),
                width_px,
                height_px,
                bytes,
                max: MAX_MESSAGE_BYTES,
            });
        }
        let mut frames = Vec::with_capacity(bytes);
        for slot in slots {
            self.envs_mut().render(slot, px_per_m, &mut frames)?;
        }
        debug_assert_eq!(frames.len(), bytes, "each frame is width x height x 3 bytes");
        Ok(RenderReply {
            width_px,
            height_px,
            frames,
        })
    }
}

#[cfg(test)]
mod tests {
    use crate::session::tests::session;
    use crate::session::MAX_STORE_BYTES;
    use super::*;

    #[test]
    fn built_ins_are_readable_and_read_only() {
        let mut s = session(2, "");
        assert_eq!(s.get_attr("preset", &[]).unwrap(), ["\"count\""; 2]);
        assert_eq!(s.get_attr("episode_index", &[1]).unwrap(), ["0"]);
        assert_eq!(s.get_attr("render_mode", &[0]).unwrap(), ["\"rgb_array\""]);
        let spec: serde_json::Value = serde_json::from_str(&s.get_attr("spec", &[0]).unwrap()[0]).unwrap();
        assert_eq!(spec["spaces"]["action_dim"], 4);
        let err = s.set_attr("preset", "1", &[]).unwrap_err();
        assert!(err.to_string().contains("read-only"), "{err}");
    }

    #[test]
    fn an_env_attribute_follows_the_env() {
        let mut s = session(1, "episode_steps = 3\n");
        s.reset(None, "").unwrap();
        assert_eq!(s.get_attr("last_episode", &[]).unwrap(), ["null"]);
        for seq in 1..=4 {
            let request = lookout_proto::StepRequest {
                session_id: 1,
                seq,
                capability: *s.capability(),
                actions: vec![0.0; 4],
            };
            let key = crate::session::tests::LEARNER_SECRET.key(&s.share());
            s.step(1, &key.sealed(&lookout_proto::encode(&request), seq)).unwrap();
        }
        let last: serde_json::Value =
            serde_json::from_str(&s.get_attr("last_episode", &[0]).unwrap()[0]).unwrap();
        assert_eq!(
            (last["episode_index"].as_u64(), last["length"].as_u64()),
            (Some(0), Some(3)),
            "the episode that ended at step 3"
        );
        assert_eq!(s.get_attr("episode_index", &[0]).unwrap(), ["1"]);
    }

    #[test]
    fn user_attributes_are_per_slot() {
        let mut s = session(3, "");
        s.set_attr("difficulty", " 0.5 ", &[1]).unwrap();
        assert_eq!(s.get_attr("difficulty", &[1]).unwrap(), ["0.5"]);
        let err = s.get_attr("difficulty", &[]).unwrap_err();
        assert!(
            matches!(err, RequestError::UnknownAttribute { slot: 0, .. }),
            "{err}"
        );
        assert!(matches!(
            s.set_attr("x", "{nope", &[]),
            Err(RequestError::BadJson { .. })
        ));
        assert!(matches!(
            s.get_attr("preset", &[3]),
            Err(RequestError::SlotOutOfRange { slot: 3, num_envs: 3 })
        ));
        let big = format!("\"{}\"", "x".repeat(MAX_STORE_BYTES));
        assert!(matches!(
            s.set_attr("big", &big, &[0]),
            Err(RequestError::AttributeLimit(_))
        ));
    }

    #[test]
    fn frames_are_concatenated_in_slot_order() {
        let mut s = session(2, "");
        let reply = s.render(&[1, 0], 10).unwrap();
        let frame = reply.width_px as usize * reply.height_px as usize * 3;
        assert_eq!(reply.frames.len(), 2 * frame);
        assert!(matches!(
            s.render(&[], 0),
            Err(RequestError::PxPerM { got: 0, .. })
        ));
        let mut many = session(32, "");
        let all: Vec<u32> = (0..32).collect();
        assert!(matches!(
            many.render(&all, MAX_PX_PER_M),
            Err(RequestError::FramesTooLarge { .. })
        ));
    }
}
