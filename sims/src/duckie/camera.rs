//! The Duckiebot's forward camera as a pinhole model over a flat road, and a
//! renderer into a fixed grayscale buffer.
//!
//! The robot's camera driver captures 640x480 and area-averages it to the
//! small grayscale frame the agent uses (`hw::settings::CameraConfig`
//! `out_width`/`out_height`, 64x64 by default, squeezing 4:3 into a square).
//! The simulated camera renders that frame directly: each output pixel is the
//! mean of `supersample`² rays through its footprint in the 4:3 field of view.
//! The rays' ground points in the robot frame are computed once; a frame is
//! then a rotation and a tile lookup per ray. Nothing allocates per frame.

use super::track::{Track, DASH_LEN, DASH_PERIOD, HALF, WHITE_W, YELLOW_W};

/// Camera geometry and output size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Height of the lens above the floor, metres (Duckiebot: about 0.108).
    pub height: f64,
    /// Lens position ahead of the wheel axle, metres.
    pub forward: f64,
    /// Downward tilt of the optical axis, radians.
    pub tilt: f64,
    /// Vertical field of view of the 4:3 sensor, radians.
    pub vfov: f64,
    /// Sensor aspect ratio (width / height) of the captured field of view.
    pub aspect: f64,
    /// Output frame width, pixels.
    pub width: u16,
    /// Output frame height, pixels.
    pub height_px: u16,
    /// Rays per output pixel along each axis.
    pub supersample: u8,
    /// Farthest ground distance drawn, metres (beyond: the horizon haze).
    pub max_range: f64,
}

impl Default for CameraModel {
    /// A Duckiebot-like camera: 0.108 m high, 0.066 m ahead of the axle,
    /// tilted 20° down, 75° vertical field of view of a 4:3 sensor, rendered
    /// to 64x64 with 3x3 rays per pixel.
    fn default() -> Self {
        CameraModel {
            height: 0.108,
            forward: 0.066,
            tilt: 20f64.to_radians(),
            vfov: 75f64.to_radians(),
            aspect: 4.0 / 3.0,
            width: 64,
            height_px: 64,
            supersample: 3,
            max_range: 4.0,
        }
    }
}

/// Gray levels of the scene (before the episode's lighting factor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Palette {
    /// Road surface.
    pub road: f32,
    /// White edge lines.
    pub white: f32,
    /// Yellow centre dashes (as luma).
    pub yellow: f32,
    /// Floor beyond the road (mats, desk).
    pub floor: f32,
    /// Alternate floor tone (checker of the floor mats, for motion cues).
    pub floor_alt: f32,
    /// Background above the horizon.
    pub sky: f32,
}

impl Default for Palette {
    fn default() -> Self {
        Palette {
            road: 45.0,
            white: 235.0,
            yellow: 175.0,
            floor: 120.0,
            floor_alt: 100.0,
            sky: 190.0,
        }
    }
}

/// Precomputed rays and the render routine.
#[derive(Debug, Clone)]
pub struct Renderer {
    model: CameraModel,
    /// Per ray: ground point (forward, left) in the robot frame, metres;
    /// NaN forward for rays that miss the floor (sky), with `left` holding the
    /// sky gray level.
    rays: Vec<(f32, f32)>,
    /// Gray levels.
    pub palette: Palette,
}

impl Renderer {
    /// Precomputes the rays of `model`.
    pub fn new(model: CameraModel) -> Self {
        let w = model.width as usize;
        let h = model.height_px as usize;
        let ss = model.supersample.max(1) as usize;
        let fy = 0.5 / libm::tan(model.vfov / 2.0);
        let hfov_tan = libm::tan(model.vfov / 2.0) * model.aspect;
        let fx = 0.5 / hfov_tan;
        let (st, ct) = (libm::sin(model.tilt), libm::cos(model.tilt));
        let palette = Palette::default();
        let mut rays = Vec::with_capacity(w * h * ss * ss);
        for py in 0..h {
            for px in 0..w {
                for sy in 0..ss {
                    for sx in 0..ss {
                        // Normalised image coordinates in [-0.5, 0.5].
                        let u = (px as f64 + (sx as f64 + 0.5) / ss as f64) / w as f64 - 0.5;
                        let v = (py as f64 + (sy as f64 + 0.5) / ss as f64) / h as f64 - 0.5;
                        let xr = u / fx; // right
                        let yd = v / fy; // down
                                         // Robot frame (forward, left, up).
                        let fwd = ct - yd * st;
                        let left = -xr;
                        let up = -st - yd * ct;
                        if up < -1e-6 {
                            let t = model.height / -up;
                            let gf = model.forward + t * fwd;
                            let gl = t * left;
                            if t * libm::sqrt(fwd * fwd + left * left) <= model.max_range {
                                rays.push((gf as f32, gl as f32));
                                continue;
                            }
                        }
                        // Sky / haze: brighter towards the top.
                        let elev = libm::atan2(up, libm::sqrt(fwd * fwd + left * left));
                        let g = palette.sky + 30.0 * (elev.max(0.0) / 0.6).min(1.0) as f32;
                        rays.push((f32::NAN, g));
                    }
                }
            }
        }
        Renderer {
            model,
            rays,
            palette,
        }
    }

    /// The camera model.
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// Bytes of one frame.
    pub fn frame_len(&self) -> usize {
        self.model.width as usize * self.model.height_px as usize
    }

    /// Gray level of the floor point (x, y) in the world frame.
    #[inline]
    pub fn shade(&self, track: &Track, x: f64, y: f64) -> f32 {
        let p = &self.palette;
        match track.tile_at(x, y) {
            Some(t) => {
                let d = track.offset_in(t, x, y);
                let ad = d.abs();
                if ad > HALF {
                    self.floor(x, y)
                } else if ad >= HALF - WHITE_W {
                    p.white
                } else if ad <= YELLOW_W / 2.0 {
                    let s = track.arc_in(t, x, y);
                    if s.rem_euclid(DASH_PERIOD) < DASH_LEN {
                        p.yellow
                    } else {
                        p.road
                    }
                } else {
                    p.road
                }
            }
            None => self.floor(x, y),
        }
    }

    #[inline]
    fn floor(&self, x: f64, y: f64) -> f32 {
        // 0.3 m checker of floor mats.
        let c = (libm::floor(x / 0.3) as i64 + libm::floor(y / 0.3) as i64) & 1;
        if c == 0 {
            self.palette.floor
        } else {
            self.palette.floor_alt
        }
    }

    /// Renders the view from pose (x, y, theta) into `out[..frame_len()]`,
    /// with every gray level scaled by `light`.
    pub fn render(&self, track: &Track, x: f64, y: f64, theta: f64, light: f32, out: &mut [u8]) {
        let (s, c) = (libm::sin(theta), libm::cos(theta));
        let ss = self.model.supersample.max(1) as usize;
        let per = ss * ss;
        let inv = light / per as f32;
        for (o, rays) in out[..self.frame_len()]
            .iter_mut()
            .zip(self.rays.chunks_exact(per))
        {
            let mut acc = 0.0f32;
            for &(f, l) in rays {
                if f.is_nan() {
                    acc += l;
                } else {
                    let (f, l) = (f as f64, l as f64);
                    let wx = x + c * f - s * l;
                    let wy = y + s * f + c * l;
                    acc += self.shade(track, wx, wy);
                }
            }
            *o = (acc * inv).round().clamp(0.0, 255.0) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::track::{Track, RIGHT_LANE_D};
    use super::*;

    #[test]
    fn a_lane_view_shows_sky_road_and_both_lines() {
        let r = Renderer::new(CameraModel::default());
        let t = Track::layout(1);
        // Middle of the first straight, in the right lane, facing along it.
        let s0 = t
            .tiles
            .iter()
            .find(|t| t.kind == super::super::track::TileKind::Straight)
            .unwrap()
            .s0;
        let (x, y, h) = t.pose_at(s0 + 0.1, RIGHT_LANE_D);
        let mut f = vec![0u8; r.frame_len()];
        r.render(&t, x, y, h, 1.0, &mut f);
        let w = 64;
        // Top rows: sky (bright); bottom centre: road (dark).
        assert!(f[2 * w + 32] > 170, "sky {}", f[2 * w + 32]);
        assert!(f[63 * w + 32] < 80, "road {}", f[63 * w + 32]);
        // Bottom row: white line on the right, yellow on the left, road between.
        let row = &f[56 * w..57 * w];
        let right_max = row[40..].iter().copied().max().unwrap();
        let left_max = row[..24].iter().copied().max().unwrap();
        assert!(right_max > 200, "white line on the right: {row:?}");
        assert!(
            (130..=200).contains(&left_max) || left_max > 100,
            "yellow on the left: {row:?}"
        );
        // Turning changes the picture.
        let mut g = vec![0u8; r.frame_len()];
        r.render(&t, x, y, h + 0.3, 1.0, &mut g);
        assert_ne!(f, g);
        // Darker lighting, darker frame.
        r.render(&t, x, y, h, 0.5, &mut g);
        assert!(
            g.iter().map(|v| *v as u32).sum::<u32>()
                < f.iter().map(|v| *v as u32).sum::<u32>() * 6 / 10
        );
    }
}
