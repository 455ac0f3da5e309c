//! Drawing into a 0RGB `u32` framebuffer: rectangles, convex polygons,
//! discs, and text in a built-in 5×7 font.

/// A colour as 0x00RRGGBB.
pub type Rgb = u32;

/// `r, g, b` → 0x00RRGGBB.
pub const fn rgb(r: u8, g: u8, b: u8) -> Rgb {
    (r as u32) << 16 | (g as u32) << 8 | b as u32
}

/// A framebuffer of `w × h` pixels, row-major.
pub struct Canvas<'a> {
    /// Pixels, 0x00RRGGBB.
    pub px: &'a mut [u32],
    /// Width, pixels.
    pub w: usize,
    /// Height, pixels.
    pub h: usize,
}

impl Canvas<'_> {
    /// Fills the rectangle `[x, x + w) × [y, y + h)` (clipped).
    pub fn rect(&mut self, x: i32, y: i32, w: i32, h: i32, c: Rgb) {
        let x0 = x.max(0) as usize;
        let y0 = y.max(0) as usize;
        let x1 = (x + w).clamp(0, self.w as i32) as usize;
        let y1 = (y + h).clamp(0, self.h as i32) as usize;
        if x1 <= x0 {
            return;
        }
        for row in y0..y1 {
            self.px[row * self.w + x0..row * self.w + x1].fill(c);
        }
    }

    /// Fills a convex polygon (pixel centres inside; vertices in pixels).
    pub fn poly(&mut self, pts: &[[f64; 2]], c: Rgb) {
        let n = pts.len();
        if n < 3 {
            return;
        }
        let ymin = pts.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
        let ymax = pts.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
        let r0 = (ymin - 0.5).ceil().max(0.0) as usize;
        let r1 = (ymax - 0.5).floor().min(self.h as f64 - 1.0);
        if r1 < r0 as f64 {
            return;
        }
        for row in r0..=r1 as usize {
            let yc = row as f64 + 0.5;
            let (mut xl, mut xr) = (f64::MAX, f64::MIN);
            for i in 0..n {
                let (a, b) = (pts[i], pts[(i + 1) % n]);
                if (a[1] <= yc && b[1] >= yc) || (b[1] <= yc && a[1] >= yc) {
                    if a[1] == b[1] {
                        xl = xl.min(a[0].min(b[0]));
                        xr = xr.max(a[0].max(b[0]));
                    } else {
                        let x = a[0] + (yc - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                        xl = xl.min(x);
                        xr = xr.max(x);
                    }
                }
            }
            if xr < xl {
                continue;
            }
            let c0 = (xl - 0.5).ceil().max(0.0) as usize;
            let c1 = ((xr - 0.5).floor() + 1.0).clamp(0.0, self.w as f64) as usize;
            if c1 > c0 {
                self.px[row * self.w + c0..row * self.w + c1].fill(c);
            }
        }
    }

    /// Fills a disc of radius `r` pixels centred at `(cx, cy)`.
    pub fn disc(&mut self, cx: f64, cy: f64, r: f64, c: Rgb) {
        let y0 = (cy - r).floor().max(0.0) as usize;
        let y1 = ((cy + r).ceil() as usize).min(self.h);
        for row in y0..y1 {
            let dy = row as f64 + 0.5 - cy;
            if dy.abs() > r {
                continue;
            }
            let half = (r * r - dy * dy).sqrt();
            self.poly_row(row, cx - half, cx + half, c);
        }
    }

    fn poly_row(&mut self, row: usize, xl: f64, xr: f64, c: Rgb) {
        let c0 = (xl - 0.5).ceil().max(0.0) as usize;
        let c1 = ((xr - 0.5).floor() + 1.0).clamp(0.0, self.w as f64) as usize;
        if c1 > c0 {
            self.px[row * self.w + c0..row * self.w + c1].fill(c);
        }
    }

    /// Draws `text` (A–Z, 0–9, space and `.-:/%+()=`; lower case is drawn as
    /// upper case) with its top-left at `(x, y)`, each font pixel `scale`
    /// pixels; returns the x after the last character.
    pub fn text(&mut self, x: i32, y: i32, scale: i32, text: &str, c: Rgb) -> i32 {
        let mut cx = x;
        for ch in text.chars() {
            let g = glyph(ch.to_ascii_uppercase());
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        self.rect(cx + col * scale, y + row as i32 * scale, scale, scale, c);
                    }
                }
            }
            cx += 6 * scale;
        }
        cx
    }
}

/// Width in pixels of `text` drawn at `scale`.
pub fn text_width(text: &str, scale: i32) -> i32 {
    text.chars().count() as i32 * 6 * scale
}

fn glyph(c: char) -> [u8; 7] {
    match c {
        'A' => [14, 17, 17, 31, 17, 17, 17],
        'B' => [30, 17, 17, 30, 17, 17, 30],
        'C' => [14, 17, 16, 16, 16, 17, 14],
        'D' => [30, 17, 17, 17, 17, 17, 30],
        'E' => [31, 16, 16, 30, 16, 16, 31],
        'F' => [31, 16, 16, 30, 16, 16, 16],
        'G' => [14, 17, 16, 23, 17, 17, 15],
        'H' => [17, 17, 17, 31, 17, 17, 17],
        'I' => [14, 4, 4, 4, 4, 4, 14],
        'J' => [7, 2, 2, 2, 2, 18, 12],
        'K' => [17, 18, 20, 24, 20, 18, 17],
        'L' => [16, 16, 16, 16, 16, 16, 31],
        'M' => [17, 27, 21, 21, 17, 17, 17],
        'N' => [17, 17, 25, 21, 19, 17, 17],
        'O' => [14, 17, 17, 17, 17, 17, 14],
        'P' => [30, 17, 17, 30, 16, 16, 16],
        'Q' => [14, 17, 17, 17, 21, 18, 13],
        'R' => [30, 17, 17, 30, 20, 18, 17],
        'S' => [15, 16, 16, 14, 1, 1, 30],
        'T' => [31, 4, 4, 4, 4, 4, 4],
        'U' => [17, 17, 17, 17, 17, 17, 14],
        'V' => [17, 17, 17, 17, 17, 10, 4],
        'W' => [17, 17, 17, 21, 21, 21, 10],
        'X' => [17, 17, 10, 4, 10, 17, 17],
        'Y' => [17, 17, 10, 4, 4, 4, 4],
        'Z' => [31, 1, 2, 4, 8, 16, 31],
        '0' => [14, 17, 19, 21, 25, 17, 14],
        '1' => [4, 12, 4, 4, 4, 4, 14],
        '2' => [14, 17, 1, 2, 4, 8, 31],
        '3' => [31, 2, 4, 2, 1, 17, 14],
        '4' => [2, 6, 10, 18, 31, 2, 2],
        '5' => [31, 16, 30, 1, 1, 17, 14],
        '6' => [6, 8, 16, 30, 17, 17, 14],
        '7' => [31, 1, 2, 4, 8, 8, 8],
        '8' => [14, 17, 17, 14, 17, 17, 14],
        '9' => [14, 17, 17, 15, 1, 2, 12],
        '.' => [0, 0, 0, 0, 0, 12, 12],
        '-' => [0, 0, 0, 31, 0, 0, 0],
        ':' => [0, 12, 12, 0, 12, 12, 0],
        '/' => [0, 1, 2, 4, 8, 16, 0],
        '%' => [24, 25, 2, 4, 8, 19, 3],
        '+' => [0, 4, 4, 31, 4, 4, 0],
        '(' => [2, 4, 8, 8, 8, 4, 2],
        ')' => [8, 4, 2, 2, 2, 4, 8],
        '=' => [0, 0, 31, 0, 31, 0, 0],
        _ => [0; 7],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_cover_what_they_should() {
        let mut px = vec![0u32; 40 * 30];
        let mut c = Canvas {
            px: &mut px,
            w: 40,
            h: 30,
        };
        c.rect(-5, -5, 10, 10, 1);
        c.poly(&[[20.0, 10.0], [30.0, 10.0], [30.0, 20.0], [20.0, 20.0]], 2);
        c.disc(10.0, 22.0, 4.0, 3);
        assert_eq!(px.iter().filter(|p| **p == 1).count(), 25);
        assert_eq!(px.iter().filter(|p| **p == 2).count(), 100);
        let disc = px.iter().filter(|p| **p == 3).count();
        assert!((40..=56).contains(&disc), "disc area {disc} vs pi*16");
        assert_eq!(px[22 * 40 + 10], 3);
    }

    #[test]
    fn text_draws_glyph_pixels() {
        let mut px = vec![0u32; 20 * 10];
        let mut c = Canvas {
            px: &mut px,
            w: 20,
            h: 10,
        };
        let end = c.text(0, 0, 1, "I1", 7);
        assert_eq!(end, 12);
        // 'I' has 3 + 5 + 3 = 11 lit pixels, '1' has 1+2+1+1+1+1+3 = 10.
        assert_eq!(px.iter().filter(|p| **p == 7).count(), 21);
        assert_eq!(text_width("abc", 2), 36);
    }
}
