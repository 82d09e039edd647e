//! A 3 × 5 pixel font for the labels of a picture (digits and the few letters the
//! labels use), drawn at an integer scale.

use super::Image;

fn glyph(c: char) -> Option<[u8; 5]> {
    // rows top to bottom, 3 bits each (bit 2 = left column)
    Some(match c {
        '0' => [0b111, 0b101, 0b101, 0b101, 0b111],
        '1' => [0b010, 0b110, 0b010, 0b010, 0b111],
        '2' => [0b111, 0b001, 0b111, 0b100, 0b111],
        '3' => [0b111, 0b001, 0b011, 0b001, 0b111],
        '4' => [0b101, 0b101, 0b111, 0b001, 0b001],
        '5' => [0b111, 0b100, 0b111, 0b001, 0b111],
        '6' => [0b111, 0b100, 0b111, 0b101, 0b111],
        '7' => [0b111, 0b001, 0b010, 0b010, 0b010],
        '8' => [0b111, 0b101, 0b111, 0b101, 0b111],
        '9' => [0b111, 0b101, 0b111, 0b001, 0b111],
        '.' => [0b000, 0b000, 0b000, 0b000, 0b010],
        '=' => [0b000, 0b111, 0b000, 0b111, 0b000],
        '-' => [0b000, 0b000, 0b111, 0b000, 0b000],
        't' => [0b010, 0b111, 0b010, 0b010, 0b011],
        's' => [0b000, 0b011, 0b110, 0b011, 0b110],
        'K' => [0b101, 0b110, 0b100, 0b110, 0b101],
        ' ' => [0; 5],
        _ => return None,
    })
}

/// Draws `text` with its top-left corner at (x, y); unknown characters are skipped.
pub fn draw(img: &mut Image, text: &str, x: usize, y: usize, scale: usize, colour: [u8; 3]) {
    let mut cx = x;
    for c in text.chars() {
        let Some(g) = glyph(c) else { continue };
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits >> (2 - col) & 1 == 1 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            img.set(cx + col * scale + dx, y + row * scale + dy, colour);
                        }
                    }
                }
            }
        }
        cx += 4 * scale;
    }
}
