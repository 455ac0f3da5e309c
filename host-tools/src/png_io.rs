//! PNG reading and writing (8-bit RGB) for the image subcommands.

use std::path::Path;

/// Writes an 8-bit RGB image (`data` is rows × columns × RGB).
pub fn write_rgb(path: &Path, width: u32, height: u32, data: &[u8]) -> Result<(), String> {
    let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| e.to_string())?;
    w.write_image_data(data).map_err(|e| e.to_string())
}

/// Reads a PNG as 8-bit RGB: (width, height, rows × columns × RGB).
pub fn read_rgb(path: &Path) -> Result<(u32, u32, Vec<u8>), String> {
    let f = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(f));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut r = dec.read_info().map_err(|e| e.to_string())?;
    let mut buf = vec![0; r.output_buffer_size().ok_or("png too large")?];
    let info = r.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let (w, h) = (info.width, info.height);
    let ch = info.color_type.samples();
    let mut out = Vec::with_capacity((w * h * 3) as usize);
    for px in buf[..info.buffer_size()].chunks(ch) {
        match ch {
            1 | 2 => out.extend_from_slice(&[px[0], px[0], px[0]]),
            _ => out.extend_from_slice(&px[..3]),
        }
    }
    Ok((w, h, out))
}

/// Nearest-neighbour upscale of an RGB image by an integer factor.
pub fn upscale(width: usize, height: usize, data: &[u8], k: usize) -> Vec<u8> {
    let mut out = vec![0; width * k * height * k * 3];
    for y in 0..height * k {
        for x in 0..width * k {
            let s = ((y / k) * width + x / k) * 3;
            let d = (y * width * k + x) * 3;
            out[d..d + 3].copy_from_slice(&data[s..s + 3]);
        }
    }
    out
}
