//! What the window shows: the simulation scaled up on the left, the HUD on
//! the right. Runs on the window thread from a [`Snapshot`].

use super::draw::{rgb, text_width, Canvas, Rgb};
use super::keys::ArrowMap;
use dcoach_agent::mapping::MAX_DIMS;

/// Window width, pixels.
pub const WIN_W: usize = 840;
/// Window height, pixels.
pub const WIN_H: usize = 600;
/// Width (and height) of the simulation view at the left, pixels.
pub const VIEW: usize = 600;
/// First column of the HUD panel.
pub const PANEL_X: i32 = VIEW as i32;

/// HUD panel background.
pub const PANEL_BG: Rgb = rgb(22, 26, 38);
/// An arrow whose correction is active.
pub const ARROW_ON: Rgb = rgb(255, 214, 0);
/// An arrow not pressed.
pub const ARROW_OFF: Rgb = rgb(64, 68, 84);
/// Action bar fill.
pub const BAR_FILL: Rgb = rgb(255, 150, 40);
/// Action bar track.
pub const BAR_BG: Rgb = rgb(60, 64, 80);
const WHITE: Rgb = rgb(255, 255, 255);
const GREY: Rgb = rgb(150, 156, 170);
const GREEN: Rgb = rgb(80, 220, 100);
const RED: Rgb = rgb(240, 80, 80);

/// Centre of the correction arrows, pixels.
pub const ARROWS_CX: i32 = PANEL_X + 120;
/// Centre row of the correction arrows.
pub const ARROWS_CY: i32 = 452;
/// Distance from the centre to an arrow's base, pixels.
pub const ARROW_GAP: i32 = 14;
/// Arrow length, pixels.
pub const ARROW_LEN: i32 = 30;

/// One tick as the window sees it (filled by the control thread's sink).
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Control step of the tick.
    pub tick: u64,
    /// CLOCK_MONOTONIC time the tick was recorded, nanoseconds.
    pub wake_ns: u64,
    /// Episode number from 0.
    pub episode: u32,
    /// Return so far in the episode.
    pub ret: f64,
    /// Steps so far in the episode.
    pub steps: u32,
    /// The executed action.
    pub action: [f32; MAX_DIMS],
    /// The correction `h` of the tick.
    pub h: [f32; MAX_DIMS],
    /// Held teacher signals.
    pub held: u32,
    /// Learning running (false: paused).
    pub learning: bool,
    /// The world is held still until the teacher's START (Enter).
    pub waiting: bool,
    /// Ticks with a correction in the last 60 s.
    pub corrections_minute: u32,
    /// Ticks with a correction since the start.
    pub corrections_total: u64,
    /// Checkpoints requested with S so far.
    pub saves: u32,
    /// The newest checkpoint write failed (a full disk): the world is held
    /// and the teaching since [`Snapshot::saved_tick`] is not kept yet.
    pub not_saving: bool,
    /// The tick the newest written checkpoint holds (`None`: none yet).
    pub saved_tick: Option<u64>,
    /// The world's numbers (Cart-Pole: x, x', theta, theta').
    pub world: [f64; 8],
    /// The world's frame (Car Racing: 96×96×3), sized once at start.
    pub pixels: Vec<u8>,
}

impl Snapshot {
    /// An empty snapshot whose pixel buffer holds `pixels` bytes.
    pub fn new(pixels: usize) -> Self {
        Snapshot {
            tick: 0,
            wake_ns: 0,
            episode: 0,
            ret: 0.0,
            steps: 0,
            action: [0.0; MAX_DIMS],
            h: [0.0; MAX_DIMS],
            held: 0,
            learning: true,
            waiting: false,
            corrections_minute: 0,
            corrections_total: 0,
            saves: 0,
            not_saving: false,
            saved_tick: None,
            world: [0.0; 8],
            pixels: vec![0; pixels],
        }
    }
}

/// How the world is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scene {
    /// Gymnasium's Cart-Pole picture (spec cart_pole.md §5).
    CartPole,
    /// An RGB frame of `w × h` pixels, scaled up by an integer factor.
    Frame {
        /// Frame width, pixels.
        w: usize,
        /// Frame height, pixels.
        h: usize,
    },
}

/// The HUD's description of one environment.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    /// Title.
    pub title: &'static str,
    /// Action dimension names.
    pub dims: &'static [&'static str],
    /// Lower action bounds.
    pub low: [f32; MAX_DIMS],
    /// Upper action bounds.
    pub high: [f32; MAX_DIMS],
    /// Which arrow holds which signal.
    pub arrows: ArrowMap,
    /// Control rate, Hz.
    pub rate_hz: f64,
    /// The world's picture.
    pub scene: Scene,
}

/// Draws the whole window for `s` into `px` (WIN_W × WIN_H).
pub fn draw(px: &mut [u32], layout: &Layout, s: &Snapshot, fps: f64) {
    let mut c = Canvas {
        px,
        w: WIN_W,
        h: WIN_H,
    };
    match layout.scene {
        Scene::CartPole => cart_pole(&mut c, s),
        Scene::Frame { w, h } => frame(&mut c, s, w, h),
    }
    hud(&mut c, layout, s, fps);
}

/// Gymnasium's Cart-Pole picture: 600 × 400, 125 px/m, drawn in rows
/// 100..500 of the view.
fn cart_pole(c: &mut Canvas<'_>, s: &Snapshot) {
    const TOP: f64 = 100.0;
    const H: f64 = 400.0;
    c.rect(0, 0, VIEW as i32, VIEW as i32, rgb(255, 255, 255));
    let scale = 600.0 / 4.8;
    let [x, _, theta, _, ..] = s.world;
    let cart_y = 100.0; // y up from the image bottom
    let to_screen = |px: f64, py: f64| [px, TOP + H - py];
    // Track line.
    let ty = (TOP + H - cart_y) as i32;
    c.rect(0, ty, VIEW as i32, 1, rgb(0, 0, 0));
    // Failure bounds (|x| = 2.4 m) as short grey ticks.
    for b in [-2.4, 2.4] {
        let bx = (300.0 + b * scale) as i32;
        c.rect(bx, ty - 20, 1, 40, rgb(180, 180, 180));
    }
    let cx = 300.0 + x * scale;
    let (hw, hh) = (25.0, 15.0);
    let cart: [[f64; 2]; 4] = [
        to_screen(cx - hw, cart_y - hh),
        to_screen(cx - hw, cart_y + hh),
        to_screen(cx + hw, cart_y + hh),
        to_screen(cx + hw, cart_y - hh),
    ];
    c.poly(&cart, rgb(0, 0, 0));
    let axle = 30.0 / 4.0;
    let (l, r, t, b) = (-5.0, 5.0, 125.0 - 5.0, -5.0);
    let (sn, cs) = (-theta).sin_cos();
    let pole: [[f64; 2]; 4] = [[l, b], [l, t], [r, t], [r, b]].map(|[px, py]| {
        let rx = px * cs - py * sn;
        let ry = px * sn + py * cs;
        to_screen(cx + rx, cart_y + axle + ry)
    });
    c.poly(&pole, rgb(202, 152, 101));
    let p = to_screen(cx, cart_y + axle);
    c.disc(p[0], p[1], 5.0, rgb(129, 132, 203));
}

/// An RGB frame scaled up by the largest integer factor that fits the view.
fn frame(c: &mut Canvas<'_>, s: &Snapshot, w: usize, h: usize) {
    c.rect(0, 0, VIEW as i32, VIEW as i32, rgb(0, 0, 0));
    if s.pixels.len() < w * h * 3 || w == 0 || h == 0 {
        return;
    }
    let k = (VIEW / w).min(VIEW / h).max(1);
    let ox = (VIEW - w * k) / 2;
    let oy = (VIEW - h * k) / 2;
    for row in 0..h {
        for col in 0..w {
            let i = (row * w + col) * 3;
            let v = rgb(s.pixels[i], s.pixels[i + 1], s.pixels[i + 2]);
            for dy in 0..k {
                let o = (oy + row * k + dy) * c.w + ox + col * k;
                c.px[o..o + k].fill(v);
            }
        }
    }
}

fn hud(c: &mut Canvas<'_>, layout: &Layout, s: &Snapshot, fps: f64) {
    let x = PANEL_X + 16;
    c.rect(PANEL_X, 0, (WIN_W - VIEW) as i32, WIN_H as i32, PANEL_BG);
    c.text(x, 14, 2, layout.title, WHITE);
    let mut y = 50;
    for (k, v) in [
        ("EPISODE", format!("{}", s.episode)),
        ("RETURN", format!("{:.1}", s.ret)),
        ("STEP", format!("{}", s.steps)),
        ("CORR/MIN", format!("{}", s.corrections_minute)),
    ] {
        c.text(x, y, 2, k, GREY);
        c.text(PANEL_X + 224 - text_width(&v, 2), y, 2, &v, WHITE);
        y += 24;
    }
    // Held still before an episode: the row says which key starts it.
    let (label, st, col) = match (s.not_saving, s.waiting, s.learning) {
        (true, _, _) => ("NOT SAVING", "HELD", RED),
        (_, true, _) => ("WAITING", "ENTER", ARROW_ON),
        (_, _, true) => ("LEARNING", "ON", GREEN),
        (_, _, false) => ("LEARNING", "PAUSED", RED),
    };
    c.text(x, y, 2, label, GREY);
    c.text(PANEL_X + 224 - text_width(st, 2), y, 2, st, col);
    y += 36;
    c.text(x, y, 2, "ACTION", WHITE);
    y += 22;
    for (d, name) in layout.dims.iter().enumerate() {
        let v = s.action[d];
        c.text(x, y, 1, name, GREY);
        let val = format!("{v:+.2}");
        c.text(PANEL_X + 224 - text_width(&val, 1), y, 1, &val, WHITE);
        y += 10;
        bar(c, x, y, 208, 12, v, layout.low[d], layout.high[d]);
        y += 20;
    }
    // Correction arrows.
    let top = ARROWS_CY - ARROW_GAP - ARROW_LEN - 26;
    c.text(x, top, 2, "CORRECTION", WHITE);
    let a = layout.arrows;
    let on = |sig: Option<u8>| sig.is_some_and(|b| s.held & (1 << b) != 0);
    for (sig, dir) in [(a.up, 0), (a.down, 1), (a.left, 2), (a.right, 3)] {
        if sig.is_some() {
            arrow(c, dir, if on(sig) { ARROW_ON } else { ARROW_OFF });
        }
    }
    let mut hs = String::from("H");
    for d in 0..layout.dims.len() {
        hs.push_str(&format!(" {:+}", s.h[d] as i32));
    }
    c.text(x, ARROWS_CY + ARROW_GAP + ARROW_LEN + 12, 1, &hs, GREY);
    let rate = format!("{:.1} HZ  SHOWN {:.1} FPS", layout.rate_hz, fps);
    c.text(x, 556, 1, &rate, GREY);
    let saves = format!("TICK {}  SAVES {}", s.tick, s.saves);
    c.text(x, 568, 1, &saves, GREY);
    if s.not_saving {
        // A full disk: say it where the teacher looks, until a write works.
        c.rect(PANEL_X, 506, (WIN_W - VIEW) as i32, 40, RED);
        c.text(x, 512, 1, "CHECKPOINT WRITE FAILED", WHITE);
        let kept = match s.saved_tick {
            Some(t) => format!("KEPT UP TO TICK {t}"),
            None => "NOTHING KEPT YET".into(),
        };
        c.text(x, 524, 1, &kept, WHITE);
        c.text(x, 536, 1, "FREE DISK SPACE  SEE CONSOLE", WHITE);
    }
    c.text(x, 580, 1, "ENTER GO  SPACE END  P PAUSE", GREY);
    c.text(x, 590, 1, "S SAVE  ESC QUIT", GREY);
}

/// A horizontal bar for `v` in [lo, hi], filled from 0 (or lo) to v.
#[allow(clippy::too_many_arguments)]
fn bar(c: &mut Canvas<'_>, x: i32, y: i32, w: i32, h: i32, v: f32, lo: f32, hi: f32) {
    c.rect(x, y, w, h, BAR_BG);
    let span = (hi - lo).max(1e-6);
    let pos = |u: f32| x + (((u.clamp(lo, hi) - lo) / span) * w as f32).round() as i32;
    let zero = pos(0.0f32.clamp(lo, hi));
    let p = pos(v);
    let (a, b) = if p < zero { (p, zero) } else { (zero, p) };
    c.rect(a, y + 1, (b - a).max(1), h - 2, BAR_FILL);
    c.rect(zero, y - 2, 1, h + 4, WHITE);
}

/// Arrow `dir` (0 up, 1 down, 2 left, 3 right) around the arrow centre.
fn arrow(c: &mut Canvas<'_>, dir: u8, col: Rgb) {
    let (cx, cy) = (ARROWS_CX as f64, ARROWS_CY as f64);
    let (g, l, half) = (ARROW_GAP as f64, ARROW_LEN as f64, 15.0);
    // Along the arrow: u from the centre, v across it.
    let (ux, uy) = match dir {
        0 => (0.0, -1.0),
        1 => (0.0, 1.0),
        2 => (-1.0, 0.0),
        _ => (1.0, 0.0),
    };
    let p = |u: f64, v: f64| [cx + ux * u - uy * v, cy + uy * u + ux * v];
    c.poly(&[p(g, -half), p(g + l, 0.0), p(g, half)], col);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hud_says_when_checkpoints_fail_and_what_is_kept() {
        let layout = super::super::layout(dcoach_sims::World::CartPole);
        let mut s = Snapshot::new(0);
        let red_rows = |s: &Snapshot| {
            let mut px = vec![0u32; WIN_W * WIN_H];
            draw(&mut px, &layout, s, 30.0);
            (500..550)
                .filter(|y| px[y * WIN_W + PANEL_X as usize + 4] == RED)
                .count()
        };
        assert_eq!(red_rows(&s), 0, "a band while saving works");
        s.not_saving = true;
        s.saved_tick = Some(904);
        assert_eq!(red_rows(&s), 40);
        // The band's text differs with what is kept.
        let mut a = vec![0u32; WIN_W * WIN_H];
        draw(&mut a, &layout, &s, 30.0);
        s.saved_tick = None;
        let mut b = vec![0u32; WIN_W * WIN_H];
        draw(&mut b, &layout, &s, 30.0);
        let differ =
            (520..534).any(|y| a[y * WIN_W..(y + 1) * WIN_W] != b[y * WIN_W..(y + 1) * WIN_W]);
        assert!(differ);
    }
}
