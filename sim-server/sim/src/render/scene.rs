//! The plain scene description the environment fills in for each frame.

use nalgebra::Vector2;

/// What one top-down frame shows. Field frame (origin at a corner, x along the 9 m side,
/// y along the 6 m side), metres, radians.
#[derive(Clone, Copy, Debug)]
pub struct Scene<'a> {
    /// The camera carrier, drawn white.
    pub agent: RobotMark,
    /// The observed robots, green when visible, red when unseen.
    pub robots: &'a [RobotMark],
    /// The ball, green when visible, red when unseen.
    pub ball: BallMark,
    /// The projected field of view on the ground, metres; may reach far beyond the field (it is
    /// clipped to the picture).
    pub fov_polygon_m: [Vector2<f64>; 4],
    /// World-model estimates, ball first, then the robots.
    pub estimates: &'a [EstimateMark],
    /// Optional view-history overlay.
    pub view_history: Option<ViewHistory<'a>>,
    /// Optional one-line caption drawn in the top margin, e.g. `"step 120  ball 0.83"`.
    pub caption: Option<&'a str>,
}

/// A robot's pose and whether the camera sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotMark {
    /// Ground position, metres, field frame.
    pub position_m: Vector2<f64>,
    /// Heading, radians, counter-clockwise from field +x.
    pub yaw_rad: f64,
    /// Whether it is in the field of view (ignored for the agent).
    pub visible: bool,
}

/// The ball's position and whether the camera sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallMark {
    /// Ground position, metres, field frame.
    pub position_m: Vector2<f64>,
    /// Whether it is in the field of view.
    pub visible: bool,
}

/// The marker of one world-model estimate ([`Estimate`](crate::Estimate)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimateMark {
    /// Last-seen position, metres, field frame.
    pub position_m: Vector2<f64>,
    /// Confidence in [0, 1]; the marker's opacity (0 draws nothing).
    pub confidence: f64,
}

/// The uint8 view-history map (SPEC section 8, channel 0) covering the whole field:
/// row `r` spans y in `[r, r + 1] * 6 / rows` metres, column `c` spans x in `[c, c + 1] * 9 / cols`.
#[derive(Clone, Copy, Debug)]
pub struct ViewHistory<'a> {
    /// Cell values, row-major, `rows * cols` of them; 255 = in view now.
    pub cells: &'a [u8],
    /// Number of rows (along field y).
    pub rows: usize,
    /// Number of columns (along field x).
    pub cols: usize,
}
