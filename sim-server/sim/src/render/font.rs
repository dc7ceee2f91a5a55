//! A built-in 3 x 5 pixel bitmap font, so captions need no font file.
//!
//! Covers digits, letters (lower case is drawn as upper case), space and `. , : - + = / % ( ) _`;
//! any other character is drawn as `?`.

use tiny_skia::{ColorU8, Paint, Pixmap, Rect, Transform};

/// Glyph width, font pixels.
const GLYPH_WIDTH: u32 = 3;
/// Glyph advance (width plus one pixel of spacing), font pixels.
const GLYPH_ADVANCE: u32 = GLYPH_WIDTH + 1;
/// Glyph height, font pixels.
pub(super) const GLYPH_HEIGHT: u32 = 5;

/// Draws `text` with its top-left corner at (`left_px`, `top_px`), each font pixel a square of
/// `scale_px` image pixels. Text beyond the image edge is cut off.
pub(super) fn draw_text(
    pixmap: &mut Pixmap,
    text: &str,
    left_px: u32,
    top_px: u32,
    scale_px: u32,
    color: ColorU8,
) {
    let mut paint = Paint::default();
    paint.set_color_rgba8(color.red(), color.green(), color.blue(), color.alpha());
    for (index, c) in text.chars().enumerate() {
        let glyph_left_px = left_px + index as u32 * GLYPH_ADVANCE * scale_px;
        for (row, bits) in glyph(c).iter().enumerate() {
            for col in (0..GLYPH_WIDTH).filter(|col| bits & (0b100 >> col) != 0) {
                let x_px = glyph_left_px + col * scale_px;
                let y_px = top_px + row as u32 * scale_px;
                if let Some(cell) =
                    Rect::from_xywh(x_px as f32, y_px as f32, scale_px as f32, scale_px as f32)
                {
                    pixmap.fill_rect(cell, &paint, Transform::identity(), None);
                }
            }
        }
    }
}

/// The rows of a glyph, top first; bit 2 is the left column.
fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_uppercase() {
        ' ' => [0b000, 0b000, 0b000, 0b000, 0b000],
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b011, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b001, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        'A' => [0b010, 0b101, 0b111, 0b101, 0b101],
        'B' => [0b110, 0b101, 0b110, 0b101, 0b110],
        'C' => [0b011, 0b100, 0b100, 0b100, 0b011],
        'D' => [0b110, 0b101, 0b101, 0b101, 0b110],
        'E' => [0b111, 0b100, 0b110, 0b100, 0b111],
        'F' => [0b111, 0b100, 0b110, 0b100, 0b100],
        'G' => [0b011, 0b100, 0b101, 0b101, 0b011],
        'H' => [0b101, 0b101, 0b111, 0b101, 0b101],
        'I' => [0b111, 0b010, 0b010, 0b010, 0b111],
        'J' => [0b001, 0b001, 0b001, 0b101, 0b010],
        'K' => [0b101, 0b101, 0b110, 0b101, 0b101],
        'L' => [0b100, 0b100, 0b100, 0b100, 0b111],
        'M' => [0b101, 0b111, 0b111, 0b101, 0b101],
        'N' => [0b110, 0b101, 0b101, 0b101, 0b101],
        'O' => [0b010, 0b101, 0b101, 0b101, 0b010],
        'P' => [0b110, 0b101, 0b110, 0b100, 0b100],
        'Q' => [0b010, 0b101, 0b101, 0b110, 0b011],
        'R' => [0b110, 0b101, 0b110, 0b101, 0b101],
        'S' => [0b011, 0b100, 0b010, 0b001, 0b110],
        'T' => [0b111, 0b010, 0b010, 0b010, 0b010],
        'U' => [0b101, 0b101, 0b101, 0b101, 0b111],
        'V' => [0b101, 0b101, 0b101, 0b101, 0b010],
        'W' => [0b101, 0b101, 0b111, 0b111, 0b101],
        'X' => [0b101, 0b101, 0b010, 0b101, 0b101],
        'Y' => [0b101, 0b101, 0b010, 0b010, 0b010],
        'Z' => [0b111, 0b001, 0b010, 0b100, 0b111],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        ',' => [0b000, 0b000, 0b000, 0b010, 0b100],
        ':' => [0b000, 0b010, 0b000, 0b010, 0b000],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        '+' => [0b000, 0b010, 0b111, 0b010, 0b000],
        '=' => [0b000, 0b111, 0b000, 0b111, 0b000],
        '/' => [0b001, 0b001, 0b010, 0b100, 0b100],
        '%' => [0b101, 0b001, 0b010, 0b100, 0b101],
        '(' => [0b010, 0b100, 0b100, 0b100, 0b010],
        ')' => [0b010, 0b001, 0b001, 0b001, 0b010],
        '_' => [0b000, 0b000, 0b000, 0b000, 0b111],
        _ => [0b111, 0b001, 0b010, 0b000, 0b010],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_lights_pixels_only_where_glyphs_are() {
        let mut pixmap = Pixmap::new(40, 10).expect("non-zero size");
        draw_text(
            &mut pixmap,
            "1 .",
            0,
            0,
            2,
            ColorU8::from_rgba(255, 255, 255, 255),
        );
        let lit = |x: u32, y: u32| pixmap.pixel(x, y).expect("inside").alpha() == 255;
        assert!(lit(2, 0), "top of the '1' stem");
        assert!(!lit(0, 0), "left of the '1' top");
        assert!(!(8..14).any(|x| (0..10).any(|y| lit(x, y))), "the space is blank");
        assert!(lit(2 * 8 + 2, 8), "the '.' dot");
    }
}
