//! Keeping the procedural ball and robots on the field (SPEC section 2): the push-back step both
//! position generators end with.

use nalgebra::Vector2;

use crate::field::push_back_velocity;

/// When `position_m` is off the field, sets `velocity_m_s` to the push-back velocity of
/// `speed_m_s` per out-of-field axis and moves `position_m` once more by it over `dt_s`.
pub(super) fn push_back(
    position_m: &mut Vector2<f64>,
    velocity_m_s: &mut Vector2<f64>,
    speed_m_s: f64,
    dt_s: f64,
) {
    if let Some(back_m_s) = push_back_velocity(*position_m, speed_m_s) {
        *velocity_m_s = back_m_s;
        *position_m += back_m_s * dt_s;
    }
}

/// How far `p_m` lies outside the field, m (negative inside).
#[cfg(test)]
pub(super) fn distance_outside_field_m(p_m: Vector2<f64>) -> f64 {
    use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};
    (-p_m.x)
        .max(p_m.x - FIELD_LENGTH_M)
        .max(-p_m.y)
        .max(p_m.y - FIELD_WIDTH_M)
}
