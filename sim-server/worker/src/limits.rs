//! What one control request may ask of a worker, checked before any of it is parsed or
//! acted on: every text field is capped (a 200 kB preset name or an 80 MB overrides string is
//! refused, quoting only its start). Slot lists are checked in `attrs` (each slot once, at most
//! the session's size) and every reply's size before it is built, so no request makes the
//! worker hold more than about one message of memory for it.

use lookout_proto::ControlRequest;

use crate::error::{prefix, RequestError};

/// Longest preset or profile name, bytes.
pub(crate) const MAX_NAME_BYTES: usize = 256;
/// Longest TOML configuration overrides, bytes.
pub(crate) const MAX_OVERRIDES_BYTES: usize = 64 << 10;
/// Longest reset options, bytes.
pub(crate) const MAX_OPTIONS_BYTES: usize = 4 << 10;
/// Longest attribute value set at once, bytes (a session stores at most 4 MiB of them).
pub(crate) const MAX_VALUE_BYTES: usize = 1 << 20;
/// Bytes of a too-long field an error quotes.
const PREFIX_BYTES: usize = 32;

/// Refuses `value` (the request's `field`) when it is longer than `max` bytes.
pub(crate) fn check_text(field: &'static str, value: &str, max: usize) -> Result<(), RequestError> {
    if value.len() <= max {
        return Ok(());
    }
    Err(RequestError::TextTooLong {
        field,
        len: value.len(),
        max,
        prefix: prefix(value, PREFIX_BYTES).to_owned(),
    })
}

/// Every text field of `request` within its cap.
pub(crate) fn check_request(request: &ControlRequest) -> Result<(), RequestError> {
    match request {
        ControlRequest::Open(r) => {
            check_text("preset", &r.preset, MAX_NAME_BYTES)?;
            check_text("profile", &r.profile, MAX_NAME_BYTES)?;
            check_text("config_overrides", &r.config_overrides, MAX_OVERRIDES_BYTES)
        }
        ControlRequest::Evaluate(r) => {
            check_text("preset", &r.preset, MAX_NAME_BYTES)?;
            check_text("profile", &r.profile, MAX_NAME_BYTES)?;
            check_text("policy", &r.policy, MAX_NAME_BYTES)?;
            check_text("config_overrides", &r.config_overrides, MAX_OVERRIDES_BYTES)
        }
        ControlRequest::Reset(r) => check_text("options_json", &r.options_json, MAX_OPTIONS_BYTES),
        ControlRequest::GetAttr(r) => check_text("name", &r.name, MAX_NAME_BYTES),
        ControlRequest::SetAttr(r) => {
            check_text("name", &r.name, MAX_NAME_BYTES)?;
            check_text("value_json", &r.value_json, MAX_VALUE_BYTES)
        }
        ControlRequest::Close(_) | ControlRequest::Render(_) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_fields_are_refused_quoting_only_their_start() {
        let long = "é".repeat(MAX_OVERRIDES_BYTES);
        let err = check_text("config_overrides", &long, MAX_OVERRIDES_BYTES).unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with("config_overrides is 131072 bytes, over the 65536-byte limit"), "{text}");
        assert!(text.len() < 200, "the error quotes a prefix, not the field: {text}");
        assert!(check_text("name", "ok", MAX_NAME_BYTES).is_ok());
    }
}
