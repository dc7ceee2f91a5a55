//! Colours and the fill / stroke primitives the layers are painted with.

use tiny_skia::{ColorU8, FillRule, LineCap, Paint, Path, PathBuilder, Pixmap, Stroke, Transform};

pub(super) const FIELD_GREEN: ColorU8 = rgba(34, 110, 52, 255);
pub(super) const LINE_WHITE: ColorU8 = rgba(245, 245, 245, 255);
pub(super) const GOAL_FILL: ColorU8 = rgba(255, 255, 255, 70);
pub(super) const OUTLINE_DARK: ColorU8 = rgba(20, 20, 20, 255);
pub(super) const AGENT_WHITE: ColorU8 = rgba(255, 255, 255, 255);
pub(super) const SEEN_GREEN: ColorU8 = rgba(40, 235, 40, 255);
pub(super) const UNSEEN_RED: ColorU8 = rgba(230, 30, 30, 255);
pub(super) const FOV_FILL: ColorU8 = rgba(255, 230, 0, 90);
pub(super) const FOV_YELLOW: ColorU8 = rgba(255, 230, 0, 255);
pub(super) const ESTIMATE_BLUE: ColorU8 = rgba(90, 200, 255, 255);
pub(super) const HEAT_BLUE: ColorU8 = rgba(70, 110, 235, 255);

/// A straight (not premultiplied) colour.
pub(super) const fn rgba(r: u8, g: u8, b: u8, a: u8) -> ColorU8 {
    ColorU8::from_rgba(r, g, b, a)
}

/// The red, green and blue of `color`, without its alpha.
pub(super) fn rgb(color: ColorU8) -> [u8; 3] {
    [color.red(), color.green(), color.blue()]
}

/// `color` with its alpha replaced by `opacity` in [0, 1] (clamped).
pub(super) fn with_opacity(color: ColorU8, opacity: f64) -> ColorU8 {
    let alpha = (opacity.clamp(0.0, 1.0) * 255.0).round() as u8;
    rgba(color.red(), color.green(), color.blue(), alpha)
}

/// Green when seen, red when not.
pub(super) fn seen_color(visible: bool) -> ColorU8 {
    if visible {
        SEEN_GREEN
    } else {
        UNSEEN_RED
    }
}

/// A polygon through `points`, closed when it has more than two, built in `pb` (whose memory
/// is reused). `None` when empty or not finite.
pub(super) fn polygon_path(
    mut pb: PathBuilder,
    points: impl ExactSizeIterator<Item = (f32, f32)>,
) -> Option<Path> {
    let closed = points.len() > 2;
    for (i, (x, y)) in points.enumerate() {
        if i == 0 {
            pb.move_to(x, y);
        } else {
            pb.line_to(x, y);
        }
    }
    if closed {
        pb.close();
    }
    pb.finish()
}

/// Fills `path` (in the coordinates `t` maps to pixels), anti-aliased.
pub(super) fn fill(pixmap: &mut Pixmap, path: &Path, color: ColorU8, t: Transform) {
    pixmap.fill_path(path, &paint(color), FillRule::Winding, t, None);
}

/// Strokes `path` with round caps; `width` is in path coordinates.
pub(super) fn stroke(pixmap: &mut Pixmap, path: &Path, color: ColorU8, width: f32, t: Transform) {
    let stroke = Stroke {
        width,
        line_cap: LineCap::Round,
        ..Stroke::default()
    };
    pixmap.stroke_path(path, &paint(color), &stroke, t, None);
}

fn paint(color: ColorU8) -> Paint<'static> {
    let mut paint = Paint::default();
    paint.set_color_rgba8(color.red(), color.green(), color.blue(), color.alpha());
    paint.anti_alias = true;
    paint
}
