//! Frame conversion into the agent's grayscale frame (`no_std`, no
//! allocation): packed YUYV and strided GREY to luma, and an area-averaging
//! resize. The camera driver and the simulators share these.

/// Copies the Y plane of a packed YUYV (YUV 4:2:2) frame: `src` rows of
/// `stride` bytes (≥ 2·width), `dst` rows of `width` bytes. Returns false if
/// a buffer is too small.
pub fn yuyv_to_luma(
    src: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    dst: &mut [u8],
) -> bool {
    if stride < 2 * width
        || dst.len() < width * height
        || src.len() < stride * (height.max(1) - 1) + 2 * width
    {
        return false;
    }
    for y in 0..height {
        let row = &src[y * stride..y * stride + 2 * width];
        let out = &mut dst[y * width..(y + 1) * width];
        for (o, px) in out.iter_mut().zip(row.chunks_exact(2)) {
            *o = px[0];
        }
    }
    true
}

/// Copies a strided 8-bit grayscale frame into a packed one. Returns false if
/// a buffer is too small.
pub fn grey_to_luma(
    src: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    dst: &mut [u8],
) -> bool {
    if stride < width
        || dst.len() < width * height
        || src.len() < stride * (height.max(1) - 1) + width
    {
        return false;
    }
    for y in 0..height {
        dst[y * width..(y + 1) * width].copy_from_slice(&src[y * stride..y * stride + width]);
    }
    true
}

/// Resizes a packed grayscale frame `sw`×`sh` to `dw`×`dh` by averaging each
/// output pixel's source box (box filter; an exact area average when the
/// sizes divide). Same size copies. Returns false if a size is zero, the
/// output is larger than the input, or a buffer is too small.
pub fn resize_area(src: &[u8], sw: usize, sh: usize, dst: &mut [u8], dw: usize, dh: usize) -> bool {
    if sw == 0 || sh == 0 || dw == 0 || dh == 0 || dw > sw || dh > sh {
        return false;
    }
    if src.len() < sw * sh || dst.len() < dw * dh {
        return false;
    }
    if sw == dw && sh == dh {
        dst[..dw * dh].copy_from_slice(&src[..sw * sh]);
        return true;
    }
    for oy in 0..dh {
        let y0 = oy * sh / dh;
        let y1 = ((oy + 1) * sh / dh).max(y0 + 1);
        for ox in 0..dw {
            let x0 = ox * sw / dw;
            let x1 = ((ox + 1) * sw / dw).max(x0 + 1);
            let mut sum = 0u32;
            for y in y0..y1 {
                let row = &src[y * sw + x0..y * sw + x1];
                sum += row.iter().map(|&p| p as u32).sum::<u32>();
            }
            let n = ((y1 - y0) * (x1 - x0)) as u32;
            dst[oy * dw + ox] = ((sum + n / 2) / n) as u8;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yuyv_takes_the_y_bytes() {
        // 2x2 frame, stride 6 (2 bytes padding per row).
        let src = [10, 100, 20, 200, 0, 0, 30, 100, 40, 200, 0, 0];
        let mut dst = [0u8; 4];
        assert!(yuyv_to_luma(&src, 2, 2, 6, &mut dst));
        assert_eq!(dst, [10, 20, 30, 40]);
        assert!(!yuyv_to_luma(&src, 2, 2, 3, &mut dst));
        assert!(!yuyv_to_luma(&src[..8], 2, 2, 6, &mut dst));
    }

    #[test]
    fn grey_drops_padding() {
        let src = [1, 2, 9, 3, 4, 9];
        let mut dst = [0u8; 4];
        assert!(grey_to_luma(&src, 2, 2, 3, &mut dst));
        assert_eq!(dst, [1, 2, 3, 4]);
    }

    #[test]
    fn resize_averages_boxes() {
        // 4x2 → 2x1: each output averages a 2x2 box.
        let src = [0, 10, 100, 100, 20, 30, 200, 201];
        let mut dst = [0u8; 2];
        assert!(resize_area(&src, 4, 2, &mut dst, 2, 1));
        assert_eq!(dst, [15, 150]);
        // 640x480 → 64x64 of a constant stays constant.
        let big = [77u8; 640 * 480];
        let mut small = [0u8; 64 * 64];
        assert!(resize_area(&big, 640, 480, &mut small, 64, 64));
        assert!(small.iter().all(|&p| p == 77));
        assert!(!resize_area(&src, 4, 2, &mut dst, 8, 1));
    }
}
