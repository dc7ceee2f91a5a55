//! The pixmap and the cached paths a frame is painted with, one method per layer.

use nalgebra::Vector2;
use tiny_skia::{ColorU8, Transform};
use tiny_skia::{FilterQuality, Path, PathBuilder, Pixmap, PixmapPaint, PremultipliedColorU8};

use super::brush::{fill, polygon_path, seen_color, stroke, with_opacity};
use super::brush::{AGENT_WHITE, ESTIMATE_BLUE, FIELD_GREEN, FOV_FILL, FOV_YELLOW};
use super::brush::{GOAL_FILL, HEAT_BLUE, LINE_WHITE, OUTLINE_DARK};
use super::field_lines::{FieldPaths, LINE_WIDTH_M};
use super::{clip, font, EstimateMark, RobotMark, Scene, ViewHistory, MARGIN_M};
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};

/// How far beyond the picture the field-of-view polygon is kept, metres, so that its outline
/// is not drawn along the image edge.
const CLIP_SLACK_M: f64 = 0.5;
const ROBOT_RADIUS_M: f32 = 0.2;
/// Where a robot's heading line ends, metres from its centre (it starts at the rim).
const HEADING_LENGTH_M: f32 = 0.45;
const BALL_RADIUS_M: f32 = 0.1;
const ROBOT_ESTIMATE_HALF_SIZE_M: f32 = 0.32;
const BALL_ESTIMATE_HALF_SIZE_M: f32 = 0.18;
const MARK_OUTLINE_WIDTH_M: f32 = 0.03;
const MARKER_LINE_WIDTH_M: f32 = 0.05;
/// Length of the two arms of the V-shaped camera marker, metres.
const VIEW_MARKER_LENGTH_M: f64 = 0.8;
/// Opacity of a fully (255) viewed cell of the view-history overlay.
const HEAT_MAX_OPACITY: f64 = 0.5;
/// Image pixels per metre for each font pixel of the caption.
const CAPTION_PX_PER_M_PER_FONT_PX: f32 = 25.0;

/// Everything a frame is painted with, kept between frames.
pub(super) struct Canvas {
    /// The picture, opaque.
    pub(super) pixmap: Pixmap,
    /// Image pixels per field metre.
    px_per_m: f32,
    /// Field metres -> image pixels (y flipped, margin added).
    field_to_image: Transform,
    field: FieldPaths,
    unit_circle: Path,
    unit_diamond: Path,
    /// Segment from the robot's rim to the tip of its heading line, along +x.
    heading: Path,
    /// The view-history overlay, one pixel per cell; rebuilt when the map size changes.
    overlay: Option<Pixmap>,
    /// Memory reused for the per-frame paths.
    path_buffer: Option<Path>,
    clipped_m: Vec<Vector2<f64>>,
    clip_scratch_m: Vec<Vector2<f64>>,
}

/// (width, height) of the image at `px_per_m`: the field and a [`MARGIN_M`] border.
pub(super) fn image_size_px(px_per_m: u32) -> (u32, u32) {
    let size_px = |field_m: f64| ((field_m + 2.0 * MARGIN_M) * f64::from(px_per_m)).round() as u32;
    (size_px(FIELD_LENGTH_M), size_px(FIELD_WIDTH_M))
}

impl Canvas {
    /// A canvas for the field plus its margin at `px_per_m` (> 0) pixels per metre.
    pub(super) fn new(px_per_m: u32) -> Self {
        let scale = f64::from(px_per_m);
        let (width_px, height_px) = image_size_px(px_per_m);
        let pixmap = Pixmap::new(width_px, height_px).expect("the image size fits in memory");
        let (s, margin_px) = (scale as f32, (MARGIN_M * scale) as f32);
        let top_px = ((FIELD_WIDTH_M + MARGIN_M) * scale) as f32;
        let diamond = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)];
        let heading = [(ROBOT_RADIUS_M, 0.0), (HEADING_LENGTH_M, 0.0)];
        Self {
            pixmap,
            px_per_m: s,
            field_to_image: Transform::from_row(s, 0.0, 0.0, -s, margin_px, top_px),
            field: FieldPaths::new(),
            unit_circle: PathBuilder::from_circle(0.0, 0.0, 1.0).expect("unit circle"),
            unit_diamond: polygon_path(PathBuilder::new(), diamond.into_iter()).expect("diamond"),
            heading: polygon_path(PathBuilder::new(), heading.into_iter()).expect("heading"),
            overlay: None,
            path_buffer: None,
            clipped_m: Vec::new(),
            clip_scratch_m: Vec::new(),
        }
    }

    /// Paints all layers of `scene`, bottom to top.
    pub(super) fn paint(&mut self, scene: &Scene) {
        self.pixmap.pixels_mut().fill(FIELD_GREEN.premultiply());
        if let Some(history) = &scene.view_history {
            self.paint_view_history(history);
        }
        self.paint_field();
        self.paint_fov(&scene.fov_polygon_m);
        self.paint_view_marker(scene.agent.position_m, &scene.fov_polygon_m);
        for (index, estimate) in scene.estimates.iter().enumerate() {
            let is_ball = index == 0;
            self.paint_estimate(estimate, is_ball);
        }
        for robot in scene.robots {
            self.paint_robot(robot, seen_color(robot.visible));
        }
        let ball = self.at(scene.ball.position_m, 0.0);
        self.paint_disc(ball, BALL_RADIUS_M, seen_color(scene.ball.visible));
        self.paint_robot(&scene.agent, AGENT_WHITE);
        if let Some(caption) = scene.caption {
            self.paint_caption(caption);
        }
    }

    /// Field metres -> image pixels, moved to `position_m` and turned by `yaw_rad`.
    fn at(&self, position_m: Vector2<f64>, yaw_rad: f64) -> Transform {
        self.field_to_image
            .pre_translate(position_m.x as f32, position_m.y as f32)
            .pre_rotate(yaw_rad.to_degrees() as f32)
    }

    fn paint_field(&mut self) {
        let (t, field) = (self.field_to_image, &self.field);
        fill(&mut self.pixmap, &field.goals, GOAL_FILL, t);
        stroke(&mut self.pixmap, &field.goals, LINE_WHITE, 1.5 * LINE_WIDTH_M, t);
        stroke(&mut self.pixmap, &field.lines, LINE_WHITE, LINE_WIDTH_M, t);
        fill(&mut self.pixmap, &field.marks, LINE_WHITE, t);
    }

    /// The view history as a blue layer over the field rectangle, one overlay pixel per cell.
    fn paint_view_history(&mut self, history: &ViewHistory) {
        let (rows, cols) = (history.rows, history.cols);
        assert_eq!(
            history.cells.len(),
            rows * cols,
            "view history must hold rows * cols cells"
        );
        let size = (cols as u32, rows as u32);
        if self
            .overlay
            .as_ref()
            .is_none_or(|o| (o.width(), o.height()) != size)
        {
            self.overlay = Pixmap::new(size.0, size.1);
        }
        let Some(overlay) = self.overlay.as_mut() else {
            return;
        };
        for (pixel, &cell) in overlay.pixels_mut().iter_mut().zip(history.cells) {
            *pixel = heat_color(cell);
        }
        let cell_m = (FIELD_LENGTH_M / cols as f64, FIELD_WIDTH_M / rows as f64);
        let cell_to_image = self.field_to_image.pre_scale(cell_m.0 as f32, cell_m.1 as f32);
        let paint = PixmapPaint {
            quality: FilterQuality::Nearest,
            ..PixmapPaint::default()
        };
        self.pixmap
            .draw_pixmap(0, 0, overlay.as_ref(), &paint, cell_to_image, None);
    }

    /// The field-of-view polygon, clipped to (a little beyond) the picture.
    fn paint_fov(&mut self, polygon_m: &[Vector2<f64>; 4]) {
        let slack_m = MARGIN_M + CLIP_SLACK_M;
        let min_m = Vector2::new(-slack_m, -slack_m);
        let max_m = Vector2::new(FIELD_LENGTH_M + slack_m, FIELD_WIDTH_M + slack_m);
        let (clipped_m, scratch_m) = (&mut self.clipped_m, &mut self.clip_scratch_m);
        clip::clip_to_rect(polygon_m, min_m, max_m, clipped_m, scratch_m);
        let pb = self.reused_path_builder();
        let points = self.clipped_m.iter().map(|p| (p.x as f32, p.y as f32));
        let Some(path) = polygon_path(pb, points) else {
            return;
        };
        fill(&mut self.pixmap, &path, FOV_FILL, self.field_to_image);
        self.stroke_marker(path);
    }

    /// The V marker: two short arms from the agent towards the far corners of the view.
    fn paint_view_marker(&mut self, agent_m: Vector2<f64>, polygon_m: &[Vector2<f64>; 4]) {
        let distance_m = |corner: &Vector2<f64>| (corner - agent_m).norm_squared();
        let mut by_distance = *polygon_m;
        by_distance.sort_by(|a, b| distance_m(b).total_cmp(&distance_m(a)));
        let mut pb = self.reused_path_builder();
        for corner in &by_distance[..2] {
            if let Some(direction) = (corner - agent_m).try_normalize(1e-9) {
                let tip_m = agent_m + direction * VIEW_MARKER_LENGTH_M;
                pb.move_to(agent_m.x as f32, agent_m.y as f32);
                pb.line_to(tip_m.x as f32, tip_m.y as f32);
            }
        }
        let Some(path) = pb.finish() else {
            return;
        };
        self.stroke_marker(path);
    }

    /// An empty path builder on the memory of the last per-frame path.
    fn reused_path_builder(&mut self) -> PathBuilder {
        self.path_buffer.take().map(Path::clear).unwrap_or_default()
    }

    /// Strokes `path` (field metres) as a yellow marker line, then keeps its memory for the
    /// next per-frame path.
    fn stroke_marker(&mut self, path: Path) {
        let (t, width) = (self.field_to_image, MARKER_LINE_WIDTH_M);
        stroke(&mut self.pixmap, &path, FOV_YELLOW, width, t);
        self.path_buffer = Some(path);
    }

    /// A hollow diamond whose opacity is the estimate's confidence (smaller for the ball).
    fn paint_estimate(&mut self, estimate: &EstimateMark, is_ball: bool) {
        let half_size_m = if is_ball {
            BALL_ESTIMATE_HALF_SIZE_M
        } else {
            ROBOT_ESTIMATE_HALF_SIZE_M
        };
        let color = with_opacity(ESTIMATE_BLUE, estimate.confidence);
        let t = self
            .at(estimate.position_m, 0.0)
            .pre_scale(half_size_m, half_size_m);
        let width = MARKER_LINE_WIDTH_M / half_size_m;
        stroke(&mut self.pixmap, &self.unit_diamond, color, width, t);
    }

    /// A disc with a dark heading line from its rim outwards.
    fn paint_robot(&mut self, robot: &RobotMark, color: ColorU8) {
        let pose = self.at(robot.position_m, robot.yaw_rad);
        self.paint_disc(pose, ROBOT_RADIUS_M, color);
        let width = 2.0 * MARK_OUTLINE_WIDTH_M;
        stroke(&mut self.pixmap, &self.heading, OUTLINE_DARK, width, pose);
    }

    /// A filled circle of `radius_m` around the origin of `centre` with a dark outline.
    fn paint_disc(&mut self, centre: Transform, radius_m: f32, color: ColorU8) {
        let t = centre.pre_scale(radius_m, radius_m);
        fill(&mut self.pixmap, &self.unit_circle, color, t);
        let width = MARK_OUTLINE_WIDTH_M / radius_m;
        stroke(&mut self.pixmap, &self.unit_circle, OUTLINE_DARK, width, t);
    }

    /// The caption, white, vertically centred in the top margin.
    fn paint_caption(&mut self, caption: &str) {
        let scale_px = (self.px_per_m / CAPTION_PX_PER_M_PER_FONT_PX).round().max(1.0) as u32;
        let margin_px = (MARGIN_M as f32 * self.px_per_m) as u32;
        let top_px = margin_px.saturating_sub(font::GLYPH_HEIGHT * scale_px) / 2;
        font::draw_text(
            &mut self.pixmap,
            caption,
            2 * scale_px,
            top_px,
            scale_px,
            AGENT_WHITE,
        );
    }
}

/// The overlay colour of a view-history cell: blue, opacity growing with the value.
fn heat_color(cell: u8) -> PremultipliedColorU8 {
    with_opacity(HEAT_BLUE, f64::from(cell) / 255.0 * HEAT_MAX_OPACITY).premultiply()
}
