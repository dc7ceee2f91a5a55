//! Top-down picture of the soccer world (thesis figure 4.3), to PNG or to raw RGB frames.
//!
//! The environment fills a plain [`Scene`] (nothing here depends on the rest of the sim) and a
//! [`Renderer`] paints it: the RoboCup KidSize field (green, white lines, goals), the view-history
//! map as an optional translucent blue heat layer, the projected field of view as a translucent
//! yellow polygon with a yellow V from the agent towards its far corners, each world-model
//! estimate as a hollow light-blue diamond whose opacity is its confidence (the ball's smaller),
//! observed robots and the ball green when visible and red when unseen, the agent white, and an
//! optional caption in the top margin. [`Renderer`]'s doc gives the image conventions.
//!
//! ```
//! use lookout_sim::{BallMark, Renderer, RobotMark, Scene};
//! use nalgebra::Vector2;
//!
//! let agent = RobotMark { position_m: Vector2::new(2.0, 3.0), yaw_rad: 0.0, visible: true };
//! let fov_polygon_m = [[3.0, 2.0], [6.0, 0.5], [6.0, 5.5], [3.0, 4.0]].map(Vector2::from);
//! let ball = BallMark { position_m: Vector2::new(4.5, 3.0), visible: true };
//! let scene = Scene {
//!     agent, robots: &[], ball, fov_polygon_m, estimates: &[], view_history: None, caption: None,
//! };
//! let mut renderer = Renderer::new(50);
//! let mut rgb = Vec::new();
//! renderer.rgb_frame(&scene, &mut rgb);
//! assert_eq!(rgb.len(), 520 * 370 * 3);
//! ```

mod brush;
mod canvas;
mod clip;
mod env_scene;
mod field_lines;
mod font;
mod scene;

use std::path::{Path, PathBuf};

use tiny_skia::Pixmap;

use canvas::Canvas;
pub use scene::{BallMark, EstimateMark, RobotMark, Scene, ViewHistory};

/// Width of the border drawn around the field on every side, metres (holds the 0.6 m goals).
pub const MARGIN_M: f64 = 0.7;

/// Why a frame could not be saved.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// The frame could not be encoded as PNG.
    #[error("cannot encode the frame for {}: {source}", path.display())]
    EncodePng {
        /// The file that was to be written.
        path: PathBuf,
        /// The encoder's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The PNG file could not be written.
    #[error("cannot write PNG {}: {source} (does the directory exist and is it writable?)", path.display())]
    WritePng {
        /// The file that was to be written.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Paints [`Scene`]s. Keeps its pixmap, overlay and path buffers between frames, so rendering
/// one frame per step reuses them instead of allocating new images.
///
/// # Image conventions
/// * Scale: `px_per_m` image pixels per field metre (callers use 50).
/// * A margin of 0.7 m surrounds the field on every side so the goals and the
///   markers at the touch lines stay in the picture: the image is
///   `(9 + 2 * 0.7) * px_per_m` x `(6 + 2 * 0.7) * px_per_m` pixels, 520 x 370 at 50 px/m.
/// * Pixel (0, 0) is the top-left corner; columns grow to the right, rows grow downwards.
/// * Field +x points right and field **+y points up** (y is flipped): field point (x, y) metres
///   lands at column `(x + 0.7) * px_per_m`, row `(6 + 0.7 - y) * px_per_m`. A positive yaw
///   turns counter-clockwise in the picture.
/// * View-history cells: row = y, column = x, row 0 at y = 0 (the bottom of the picture).
pub struct Renderer {
    canvas: Canvas,
}

impl Renderer {
    /// A renderer at `px_per_m` image pixels per metre (the image size is in the type's doc).
    ///
    /// # Panics
    /// If `px_per_m` is 0 or so large that the image cannot be allocated.
    pub fn new(px_per_m: u32) -> Self {
        assert!(px_per_m > 0, "px_per_m must be positive");
        Self {
            canvas: Canvas::new(px_per_m),
        }
    }

    /// (width, height) of a frame at `px_per_m`, pixels, known before any is painted.
    pub fn frame_size_px(px_per_m: u32) -> (u32, u32) {
        canvas::image_size_px(px_per_m)
    }

    /// Image width, pixels.
    pub fn width_px(&self) -> u32 {
        self.canvas.pixmap.width()
    }

    /// Image height, pixels.
    pub fn height_px(&self) -> u32 {
        self.canvas.pixmap.height()
    }

    /// Paints `scene` and returns the (opaque) picture.
    ///
    /// # Panics
    /// If a view history's `cells.len()` is not `rows * cols`.
    pub fn draw(&mut self, scene: &Scene) -> &Pixmap {
        self.canvas.paint(scene);
        &self.canvas.pixmap
    }

    /// Paints `scene` into `out` as RGB bytes, row-major, height x width x 3 (what gymnasium's
    /// `render_mode="rgb_array"` returns). `out` is cleared first and its memory reused.
    pub fn rgb_frame(&mut self, scene: &Scene, out: &mut Vec<u8>) {
        let pixels = self.draw(scene).pixels();
        out.clear();
        out.reserve(pixels.len() * 3);
        for pixel in pixels {
            out.extend_from_slice(&brush::rgb(pixel.demultiply()));
        }
    }

    /// Paints `scene` and writes it to `path` as PNG.
    pub fn save_png(&mut self, scene: &Scene, path: &Path) -> Result<(), RenderError> {
        let png = self
            .draw(scene)
            .encode_png()
            .map_err(|source| RenderError::EncodePng {
                path: path.to_path_buf(),
                source: source.into(),
            })?;
        std::fs::write(path, png).map_err(|source| RenderError::WritePng {
            path: path.to_path_buf(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector2;
    use tiny_skia::PremultipliedColorU8;

    use super::brush::{rgb, FIELD_GREEN, UNSEEN_RED};
    use super::*;
    use crate::field::FIELD_WIDTH_M;

    const SEEN_AT_M: [f64; 2] = [6.0, 1.0];
    const UNSEEN_AT_M: [f64; 2] = [8.0, 4.0];
    const TOP_AT_M: [f64; 2] = [1.0, 5.0];
    /// Inside the field of view, away from every marker.
    const FOV_INSIDE_M: [f64; 2] = [4.5, 4.2];
    /// Outside the field of view, away from every marker and line.
    const FOV_OUTSIDE_M: [f64; 2] = [3.0, 5.2];

    fn robot(at_m: [f64; 2], yaw_rad: f64, visible: bool) -> RobotMark {
        RobotMark {
            position_m: Vector2::from(at_m),
            yaw_rad,
            visible,
        }
    }

    fn robots() -> [RobotMark; 3] {
        [
            robot(SEEN_AT_M, 1.0, true),
            robot(UNSEEN_AT_M, -2.0, false),
            robot(TOP_AT_M, 3.0, false),
        ]
    }

    fn scene<'a>(robots: &'a [RobotMark], estimates: &'a [EstimateMark], cells: &'a [u8]) -> Scene<'a> {
        Scene {
            agent: robot([2.0, 2.5], 0.3, true),
            robots,
            ball: BallMark {
                position_m: Vector2::new(5.0, 2.0),
                visible: true,
            },
            fov_polygon_m: [[3.0, 2.0], [7.0, 0.0], [6.5, 5.0], [3.2, 3.5]].map(Vector2::from),
            estimates,
            view_history: Some(ViewHistory {
                cells,
                rows: 60,
                cols: 90,
            }),
            caption: Some("step 120  ball 0.83  robots 0.61"),
        }
    }

    fn estimates() -> [EstimateMark; 3] {
        [(5.2, 2.2, 0.9), (6.1, 1.3, 0.6), (7.5, 4.5, 0.2)].map(|(x, y, confidence)| EstimateMark {
            position_m: Vector2::new(x, y),
            confidence,
        })
    }

    /// A view history that has seen the left third of the field recently.
    fn cells() -> Vec<u8> {
        (0..60 * 90).map(|i| if i % 90 < 30 { 200 } else { 0 }).collect()
    }

    /// The straight RGB colour at a field point.
    fn rgb_at(pixmap: &Pixmap, at_m: [f64; 2], px_per_m: f64) -> [u8; 3] {
        let col = ((at_m[0] + MARGIN_M) * px_per_m) as u32;
        let row = ((FIELD_WIDTH_M + MARGIN_M - at_m[1]) * px_per_m) as u32;
        rgb(pixmap
            .pixel(col, row)
            .expect("point inside the image")
            .demultiply())
    }

    #[test]
    fn png_is_written_and_decodes_at_the_documented_size() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("frame.png");
        let (robots, estimates, cells) = (robots(), estimates(), cells());
        let mut renderer = Renderer::new(50);
        renderer
            .save_png(&scene(&robots, &estimates, &cells), &path)
            .expect("PNG written");
        let decoded = Pixmap::load_png(&path).expect("PNG decodes");
        assert_eq!((decoded.width(), decoded.height()), (520, 370));
        assert_eq!((renderer.width_px(), renderer.height_px()), (520, 370));
        assert_eq!(decoded.data(), renderer.canvas.pixmap.data());
    }

    #[test]
    fn visible_robots_are_green_and_unseen_ones_red() {
        let (robots, estimates, cells) = (robots(), estimates(), cells());
        let mut renderer = Renderer::new(50);
        let pixmap = renderer.draw(&scene(&robots, &estimates, &cells));
        let [r, g, b] = rgb_at(pixmap, SEEN_AT_M, 50.0);
        assert!(g > 200 && r < 100 && b < 100, "seen robot {:?}", [r, g, b]);
        let [r, g, b] = rgb_at(pixmap, UNSEEN_AT_M, 50.0);
        assert!(r > 200 && g < 100 && b < 100, "unseen robot {:?}", [r, g, b]);
    }

    #[test]
    fn fov_interior_is_tinted_yellow() {
        let (robots, estimates) = (robots(), estimates());
        let mut renderer = Renderer::new(50);
        let pixmap = renderer.draw(&scene(&robots, &estimates, &[0; 60 * 90]));
        let inside = rgb_at(pixmap, FOV_INSIDE_M, 50.0);
        let outside = rgb_at(pixmap, FOV_OUTSIDE_M, 50.0);
        assert_eq!(outside, rgb(FIELD_GREEN), "plain field");
        assert!(
            inside[0] > outside[0] + 50 && inside[1] > outside[1],
            "inside {inside:?} outside {outside:?}"
        );
    }

    #[test]
    fn field_plus_y_points_up_in_the_picture() {
        let robots = [robot(TOP_AT_M, 0.0, false)];
        let mut renderer = Renderer::new(20);
        let pixmap = renderer.draw(&scene(&robots, &[], &cells()));
        let red_rows: Vec<u32> = (0..pixmap.height())
            .filter(|&row| (0..pixmap.width()).any(|col| pixmap.pixel(col, row).is_some_and(|p| p == red())))
            .collect();
        assert!(
            !red_rows.is_empty() && red_rows.iter().all(|&row| row < pixmap.height() / 2),
            "{red_rows:?}"
        );
    }

    fn red() -> PremultipliedColorU8 {
        UNSEEN_RED.premultiply()
    }

    #[test]
    fn rgb_frame_is_the_unpremultiplied_pixmap() {
        let (robots, estimates, cells) = (robots(), estimates(), cells());
        let mut renderer = Renderer::new(50);
        let mut rgb = vec![7; 3];
        renderer.rgb_frame(&scene(&robots, &estimates, &cells), &mut rgb);
        let (w, h) = (renderer.width_px() as usize, renderer.height_px() as usize);
        assert_eq!(rgb.len(), w * h * 3);
        for (i, pixel) in renderer.canvas.pixmap.pixels().iter().enumerate() {
            let c = pixel.demultiply();
            assert_eq!(
                &rgb[3 * i..3 * i + 3],
                &[c.red(), c.green(), c.blue()],
                "pixel {i}"
            );
        }
    }

    #[test]
    fn save_png_to_a_missing_directory_names_the_path() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("missing").join("frame.png");
        let (robots, estimates, cells) = (robots(), estimates(), cells());
        let err = Renderer::new(10)
            .save_png(&scene(&robots, &estimates, &cells), &path)
            .unwrap_err();
        assert!(matches!(err, RenderError::WritePng { .. }));
        assert!(err.to_string().contains(&path.display().to_string()), "{err}");
    }

    #[test]
    fn huge_or_degenerate_fov_polygons_do_not_panic() {
        let (robots, estimates, cells) = (robots(), estimates(), cells());
        let mut renderer = Renderer::new(50);
        let mut s = scene(&robots, &estimates, &cells);
        for polygon in [
            [[4.0, 3.0], [1004.0, -1000.0], [1004.0, 1006.0], [4.5, 3.5]],
            [[2.0, 2.0]; 4],
            [
                [f64::NAN, 1.0],
                [f64::INFINITY, 2.0],
                [3.0, f64::NEG_INFINITY],
                [1.0, 1.0],
            ],
            [
                [-1000.0, -1000.0],
                [1009.0, -1000.0],
                [1009.0, 1006.0],
                [-1000.0, 1006.0],
            ],
        ] {
            s.fov_polygon_m = polygon.map(Vector2::from);
            renderer.draw(&s);
        }
        let covered = rgb_at(&renderer.canvas.pixmap, FOV_OUTSIDE_M, 50.0);
        assert!(
            covered[0] > 100,
            "the all-covering polygon tints everything: {covered:?}"
        );
    }

    #[test]
    #[ignore = "writes /tmp/render_example.png for a visual check"]
    fn example_picture_is_written() {
        let (robots, estimates, cells) = (robots(), estimates(), cells());
        let path = Path::new("/tmp/render_example.png");
        Renderer::new(50)
            .save_png(&scene(&robots, &estimates, &cells), path)
            .expect("example written");
    }
}
