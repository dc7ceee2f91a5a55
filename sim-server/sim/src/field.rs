//! The soccer field and its frame convention.
//!
//! Field frame: origin at a field corner, x along the 9 m side, y along the 6 m side, z up,
//! right-handed. All positions are in metres, all angles in radians, all times in seconds.

use nalgebra::Vector2;

/// Field length along x, metres.
pub const FIELD_LENGTH_M: f64 = 9.0;
/// Field width along y, metres.
pub const FIELD_WIDTH_M: f64 = 6.0;
/// Number of robots on the field: the agent (camera carrier) and the observed ones.
pub const NUM_ROBOTS: usize = 4;
/// Number of robots the agent observes (every robot but itself).
pub const NUM_OBSERVED_ROBOTS: usize = NUM_ROBOTS - 1;

/// Clips a position into the field rectangle [0, 9] x [0, 6].
pub fn clip_to_field(p_m: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(p_m.x.clamp(0.0, FIELD_LENGTH_M), p_m.y.clamp(0.0, FIELD_WIDTH_M))
}

/// Whether a position lies inside the closed field rectangle.
pub fn is_inside_field(p_m: Vector2<f64>) -> bool {
    (0.0..=FIELD_LENGTH_M).contains(&p_m.x) && (0.0..=FIELD_WIDTH_M).contains(&p_m.y)
}

/// The velocity that pushes an out-of-field position back: each axis that is out gets
/// `back_speed_m_s` towards the field, an axis that is inside gets 0. `None` when inside.
pub fn push_back_velocity(p_m: Vector2<f64>, back_speed_m_s: f64) -> Option<Vector2<f64>> {
    if is_inside_field(p_m) {
        return None;
    }
    let axis = |v: f64, limit: f64| {
        if v > limit {
            -back_speed_m_s
        } else if v < 0.0 {
            back_speed_m_s
        } else {
            0.0
        }
    };
    Some(Vector2::new(
        axis(p_m.x, FIELD_LENGTH_M),
        axis(p_m.y, FIELD_WIDTH_M),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_back_points_towards_the_field_per_axis() {
        assert_eq!(push_back_velocity(Vector2::new(4.0, 3.0), 1.0), None);
        assert_eq!(
            push_back_velocity(Vector2::new(-0.1, 3.0), 1.0),
            Some(Vector2::new(1.0, 0.0))
        );
        assert_eq!(
            push_back_velocity(Vector2::new(9.2, 6.5), 1.0),
            Some(Vector2::new(-1.0, -1.0))
        );
    }

    #[test]
    fn clip_keeps_positions_on_the_field() {
        assert_eq!(clip_to_field(Vector2::new(-1.0, 7.0)), Vector2::new(0.0, 6.0));
    }
}
