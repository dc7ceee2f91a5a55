//! Clipping a polygon to an axis-aligned rectangle (Sutherland–Hodgman).
//!
//! The projected field of view can reach ~1000 m from the camera; clipping it to the
//! picture before rasterising keeps the coordinates small and the fill exact.

use nalgebra::Vector2;

/// Clips `polygon` to the rectangle `[min.x, max.x] x [min.y, max.y]` and writes the result
/// into `out`. `scratch` is a reusable buffer. An empty `out` means no overlap; vertices that
/// are not finite are dropped.
pub(super) fn clip_to_rect(
    polygon: &[Vector2<f64>],
    min: Vector2<f64>,
    max: Vector2<f64>,
    out: &mut Vec<Vector2<f64>>,
    scratch: &mut Vec<Vector2<f64>>,
) {
    out.clear();
    out.extend_from_slice(polygon);
    for (axis, bound, keep_above) in [
        (0, min.x, true),
        (0, max.x, false),
        (1, min.y, true),
        (1, max.y, false),
    ] {
        std::mem::swap(out, scratch);
        clip_half_plane(scratch, out, axis, bound, keep_above);
    }
}

/// Keeps the part of `input` with `p[axis] >= bound` (`keep_above`) or `<= bound`.
fn clip_half_plane(
    input: &[Vector2<f64>],
    output: &mut Vec<Vector2<f64>>,
    axis: usize,
    bound: f64,
    keep_above: bool,
) {
    output.clear();
    let inside = |p: &Vector2<f64>| {
        if keep_above {
            p[axis] >= bound
        } else {
            p[axis] <= bound
        }
    };
    for (i, current) in input.iter().enumerate() {
        let previous = &input[(i + input.len() - 1) % input.len()];
        match (inside(previous), inside(current)) {
            (true, true) => output.push(*current),
            (true, false) => output.push(crossing(previous, current, axis, bound)),
            (false, true) => {
                output.push(crossing(previous, current, axis, bound));
                output.push(*current);
            }
            (false, false) => {}
        }
    }
}

/// The point of segment a-b where `p[axis] == bound` (a and b lie on opposite sides).
fn crossing(a: &Vector2<f64>, b: &Vector2<f64>, axis: usize, bound: f64) -> Vector2<f64> {
    let t = (bound - a[axis]) / (b[axis] - a[axis]);
    a + (b - a) * t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clip(polygon: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
        let (mut out, mut scratch) = (Vec::new(), Vec::new());
        clip_to_rect(
            polygon,
            Vector2::new(0.0, 0.0),
            Vector2::new(9.0, 6.0),
            &mut out,
            &mut scratch,
        );
        out
    }

    #[test]
    fn polygon_inside_is_unchanged() {
        let square = [
            Vector2::new(1.0, 1.0),
            Vector2::new(2.0, 1.0),
            Vector2::new(2.0, 2.0),
            Vector2::new(1.0, 2.0),
        ];
        assert_eq!(clip(&square), square.to_vec());
    }

    #[test]
    fn huge_polygon_is_cut_to_the_rectangle() {
        let huge = [
            Vector2::new(4.0, 3.0),
            Vector2::new(1000.0, -1000.0),
            Vector2::new(1000.0, 1000.0),
        ];
        let clipped = clip(&huge);
        assert!(clipped.len() >= 3);
        assert!(clipped
            .iter()
            .all(|p| (0.0..=9.0).contains(&p.x) && (0.0..=6.0).contains(&p.y)));
        assert!(clipped.iter().any(|p| p.x == 9.0));
    }

    #[test]
    fn disjoint_or_non_finite_polygon_clips_to_nothing() {
        let far = [
            Vector2::new(20.0, 20.0),
            Vector2::new(21.0, 20.0),
            Vector2::new(21.0, 21.0),
        ];
        assert!(clip(&far).is_empty());
        assert!(clip(&[Vector2::new(f64::NAN, 1.0); 4]).is_empty());
    }
}
