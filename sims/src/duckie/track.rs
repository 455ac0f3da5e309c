//! Duckietown-like road loops on a grid of 0.585 m tiles: geometry of the
//! centre line, the lanes and the painted lines.
//!
//! A track is a closed loop of tiles given as moves between neighbouring grid
//! cells (`E`, `N`, `W`, `S`). Each tile is a straight or a quarter-circle
//! curve of the centre line (radius half a tile about the tile corner). The
//! robot drives the loop in the order of the moves; the *right lane* is the
//! half of the road to the right of that direction. Coordinates: metres,
//! world frame x east, y north, headings in radians counter-clockwise from
//! east. Lateral offset `d` is positive to the left of the driving direction.

use core::f64::consts::{FRAC_PI_2, PI};

/// Tile side, metres (Duckietown).
pub const TILE: f64 = 0.585;
/// Half a tile, metres: the centre line's distance to the tile edges, and the
/// road's half-width (outer edge of the white lines).
pub const HALF: f64 = TILE / 2.0;
/// Width of the white edge lines, metres.
pub const WHITE_W: f64 = 0.048;
/// Width of the yellow centre line, metres.
pub const YELLOW_W: f64 = 0.024;
/// Length of one yellow dash, metres.
pub const DASH_LEN: f64 = 0.05;
/// Period of the yellow dashes (dash + gap), metres.
pub const DASH_PERIOD: f64 = 0.1;
/// Lateral offset of the right lane's centre, metres (negative: right).
pub const RIGHT_LANE_D: f64 = -(YELLOW_W / 2.0 + (HALF - WHITE_W - YELLOW_W / 2.0) / 2.0);

// The right lane's centre lies between the yellow line and the white line.
const _: () = assert!(RIGHT_LANE_D < -YELLOW_W / 2.0 && RIGHT_LANE_D > -(HALF - WHITE_W));

/// The built-in layouts: (name, moves). All are counter-clockwise loops, so
/// left turns have the right lane outside and right turns inside.
pub const LAYOUTS: [(&str, &str); 3] = [
    // 3x3 ring: 4 straights, 4 left curves.
    ("ring", "EENNWWSS"),
    // 4x3 ring with longer straights.
    ("rect", "EEENNWWWSS"),
    // An L: 5 left curves and a tight right curve.
    ("ell", "EEENNWNWWSSS"),
];

/// A grid direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dir {
    /// +x.
    E,
    /// +y.
    N,
    /// -x.
    W,
    /// -y.
    S,
}

impl Dir {
    fn parse(c: char) -> Option<Dir> {
        match c.to_ascii_uppercase() {
            'E' => Some(Dir::E),
            'N' => Some(Dir::N),
            'W' => Some(Dir::W),
            'S' => Some(Dir::S),
            _ => None,
        }
    }
    /// Unit vector (x, y).
    pub const fn vec(self) -> (f64, f64) {
        match self {
            Dir::E => (1.0, 0.0),
            Dir::N => (0.0, 1.0),
            Dir::W => (-1.0, 0.0),
            Dir::S => (0.0, -1.0),
        }
    }
    /// Heading, radians counter-clockwise from east.
    pub fn heading(self) -> f64 {
        match self {
            Dir::E => 0.0,
            Dir::N => FRAC_PI_2,
            Dir::W => PI,
            Dir::S => -FRAC_PI_2,
        }
    }
    const fn step(self) -> (i32, i32) {
        match self {
            Dir::E => (1, 0),
            Dir::N => (0, 1),
            Dir::W => (-1, 0),
            Dir::S => (0, -1),
        }
    }
}

/// Shape of one tile's piece of centre line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileKind {
    /// Straight through the tile.
    Straight,
    /// Quarter circle turning left (counter-clockwise).
    Left,
    /// Quarter circle turning right (clockwise).
    Right,
}

/// One road tile of a loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tile {
    /// Grid cell (column, row); the tile spans `[i*TILE, (i+1)*TILE)` in x.
    pub cell: (i32, i32),
    /// Driving direction on entry.
    pub entry: Dir,
    /// Driving direction on exit.
    pub exit: Dir,
    /// Straight or curve.
    pub kind: TileKind,
    /// Centre-line arc length at the tile's entry, metres.
    pub s0: f64,
    /// Centre-line length inside the tile, metres.
    pub len: f64,
    /// Tile centre (x, y), metres.
    pub centre: (f64, f64),
    /// Curve centre (the tile corner), metres; the centre for straights.
    pub pivot: (f64, f64),
}

/// Where a point lies relative to the road.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Local {
    /// Index of the tile in the loop.
    pub tile: usize,
    /// Lateral offset from the centre line, metres (+ left of the driving direction).
    pub d: f64,
    /// Centre-line arc length from the loop's start, metres, in [0, length).
    pub s: f64,
    /// Heading of the centre line here (driving direction), radians.
    pub heading: f64,
}

/// A closed road loop.
#[derive(Debug, Clone)]
pub struct Track {
    /// Layout name.
    pub name: String,
    /// The tiles in driving order.
    pub tiles: Vec<Tile>,
    grid: Vec<i16>,
    min: (i32, i32),
    size: (i32, i32),
    length: f64,
}

impl Track {
    /// Builds a loop from moves between grid cells starting at cell (0, 0);
    /// the moves must return to the start without visiting a cell twice.
    pub fn from_moves(name: &str, moves: &str) -> Result<Track, String> {
        let dirs: Vec<Dir> = moves
            .chars()
            .filter(|c| !c.is_whitespace())
            .map(|c| {
                Dir::parse(c)
                    .ok_or_else(|| format!("track \"{name}\": move '{c}' is not one of E, N, W, S"))
            })
            .collect::<Result<_, _>>()?;
        if dirs.len() < 4 {
            return Err(format!("track \"{name}\": a loop needs at least 4 moves"));
        }
        let mut cells = Vec::with_capacity(dirs.len());
        let mut c = (0i32, 0i32);
        for d in &dirs {
            cells.push(c);
            let (dx, dy) = d.step();
            c = (c.0 + dx, c.1 + dy);
        }
        if c != (0, 0) {
            return Err(format!(
                "track \"{name}\": the moves do not return to the start (they end at cell {c:?})"
            ));
        }
        for (i, a) in cells.iter().enumerate() {
            if cells[..i].contains(a) {
                return Err(format!(
                    "track \"{name}\": cell {a:?} is visited twice (crossings are not supported)"
                ));
            }
        }
        let n = dirs.len();
        for i in 0..n {
            let (a, b) = (dirs[(i + n - 1) % n], dirs[i]);
            if a.step().0 == -b.step().0 && a.step().1 == -b.step().1 {
                return Err(format!(
                    "track \"{name}\": move {i} reverses the previous one"
                ));
            }
        }
        let mut tiles = Vec::with_capacity(n);
        let mut s0 = 0.0;
        for i in 0..n {
            let entry = dirs[(i + n - 1) % n];
            let exit = dirs[i];
            let (ex, ey) = entry.vec();
            let (ox, oy) = exit.vec();
            let cross = ex * oy - ey * ox;
            let kind = if cross > 0.5 {
                TileKind::Left
            } else if cross < -0.5 {
                TileKind::Right
            } else {
                TileKind::Straight
            };
            let centre = (
                (cells[i].0 as f64 + 0.5) * TILE,
                (cells[i].1 as f64 + 0.5) * TILE,
            );
            let pivot = match kind {
                TileKind::Straight => centre,
                _ => (centre.0 + HALF * (ox - ex), centre.1 + HALF * (oy - ey)),
            };
            let len = match kind {
                TileKind::Straight => TILE,
                _ => FRAC_PI_2 * HALF,
            };
            tiles.push(Tile {
                cell: cells[i],
                entry,
                exit,
                kind,
                s0,
                len,
                centre,
                pivot,
            });
            s0 += len;
        }
        let min = (
            cells.iter().map(|c| c.0).min().unwrap(),
            cells.iter().map(|c| c.1).min().unwrap(),
        );
        let max = (
            cells.iter().map(|c| c.0).max().unwrap(),
            cells.iter().map(|c| c.1).max().unwrap(),
        );
        let size = (max.0 - min.0 + 1, max.1 - min.1 + 1);
        let mut grid = vec![-1i16; (size.0 * size.1) as usize];
        for (i, c) in cells.iter().enumerate() {
            grid[((c.1 - min.1) * size.0 + (c.0 - min.0)) as usize] = i as i16;
        }
        Ok(Track {
            name: name.to_string(),
            tiles,
            grid,
            min,
            size,
            length: s0,
        })
    }

    /// The built-in layout `index` (see [`LAYOUTS`]).
    pub fn layout(index: usize) -> Track {
        let (name, moves) = LAYOUTS[index % LAYOUTS.len()];
        Track::from_moves(name, moves).expect("built-in layouts are valid")
    }

    /// Centre-line length of the loop, metres.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Bounding box of the tiles: (x_min, y_min, x_max, y_max), metres.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        (
            self.min.0 as f64 * TILE,
            self.min.1 as f64 * TILE,
            (self.min.0 + self.size.0) as f64 * TILE,
            (self.min.1 + self.size.1) as f64 * TILE,
        )
    }

    /// The loop index of the road tile containing (x, y), if any.
    #[inline]
    pub fn tile_at(&self, x: f64, y: f64) -> Option<usize> {
        let i = libm::floor(x / TILE) as i32 - self.min.0;
        let j = libm::floor(y / TILE) as i32 - self.min.1;
        if i < 0 || j < 0 || i >= self.size.0 || j >= self.size.1 {
            return None;
        }
        let t = self.grid[(j * self.size.0 + i) as usize];
        (t >= 0).then_some(t as usize)
    }

    /// Lateral offset of (x, y) from the centre line of tile `t`, metres
    /// (cheap: no trigonometry).
    #[inline]
    pub fn offset_in(&self, t: usize, x: f64, y: f64) -> f64 {
        let tile = &self.tiles[t];
        match tile.kind {
            TileKind::Straight => {
                let (ux, uy) = tile.entry.vec();
                ux * (y - tile.centre.1) - uy * (x - tile.centre.0)
            }
            TileKind::Left => HALF - hypot(x - tile.pivot.0, y - tile.pivot.1),
            TileKind::Right => hypot(x - tile.pivot.0, y - tile.pivot.1) - HALF,
        }
    }

    /// Centre-line arc length of (x, y) inside tile `t` (from the loop's start).
    pub fn arc_in(&self, t: usize, x: f64, y: f64) -> f64 {
        let tile = &self.tiles[t];
        match tile.kind {
            TileKind::Straight => {
                let (ux, uy) = tile.entry.vec();
                let a = ux * (x - tile.centre.0) + uy * (y - tile.centre.1) + HALF;
                tile.s0 + a.clamp(0.0, TILE)
            }
            _ => tile.s0 + self.swept(tile, x, y) * HALF,
        }
    }

    /// Angle swept from the tile's entry, in [0, pi/2], of a point of a curve tile.
    fn swept(&self, tile: &Tile, x: f64, y: f64) -> f64 {
        let (ex, ey) = tile.entry.vec();
        let (ox, oy) = tile.exit.vec();
        // Entry point of the centre line relative to the pivot: -exit * HALF.
        let (ax, ay) = (-ox, -oy);
        let (px, py) = (x - tile.pivot.0, y - tile.pivot.1);
        // Along the entry direction from the entry point's ray.
        let along = px * ex + py * ey;
        let radial = px * ax + py * ay;
        libm::atan2(along, radial).clamp(0.0, FRAC_PI_2)
    }

    /// Where (x, y) lies relative to the road; `None` off the road tiles.
    pub fn locate(&self, x: f64, y: f64) -> Option<Local> {
        let t = self.tile_at(x, y)?;
        let tile = &self.tiles[t];
        let d = self.offset_in(t, x, y);
        let (s, heading) = match tile.kind {
            TileKind::Straight => (self.arc_in(t, x, y), tile.entry.heading()),
            TileKind::Left => {
                let a = self.swept(tile, x, y);
                (tile.s0 + a * HALF, tile.entry.heading() + a)
            }
            TileKind::Right => {
                let a = self.swept(tile, x, y);
                (tile.s0 + a * HALF, tile.entry.heading() - a)
            }
        };
        Some(Local {
            tile: t,
            d,
            s: s.rem_euclid(self.length),
            heading: wrap_angle(heading),
        })
    }

    /// The point at centre-line arc length `s` (any real; wraps) and lateral
    /// offset `d`, with the driving direction there: (x, y, heading).
    pub fn pose_at(&self, s: f64, d: f64) -> (f64, f64, f64) {
        let s = s.rem_euclid(self.length);
        let t = match self
            .tiles
            .binary_search_by(|t| t.s0.partial_cmp(&s).unwrap())
        {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let tile = &self.tiles[t];
        let u = s - tile.s0;
        match tile.kind {
            TileKind::Straight => {
                let (ux, uy) = tile.entry.vec();
                let a = u - HALF;
                (
                    tile.centre.0 + ux * a - uy * d,
                    tile.centre.1 + uy * a + ux * d,
                    tile.entry.heading(),
                )
            }
            kind => {
                let (ox, oy) = tile.exit.vec();
                let sweep = u / HALF;
                let (sign, r) = if kind == TileKind::Left {
                    (1.0, HALF - d)
                } else {
                    (-1.0, HALF + d)
                };
                // Radial unit vector at the entry: -exit; rotate by sign*sweep.
                let (c, sn) = (libm::cos(sign * sweep), libm::sin(sign * sweep));
                let (rx, ry) = (-ox * c + oy * sn, -ox * sn - oy * c);
                (
                    tile.pivot.0 + r * rx,
                    tile.pivot.1 + r * ry,
                    wrap_angle(tile.entry.heading() + sign * sweep),
                )
            }
        }
    }
}

#[inline]
fn hypot(x: f64, y: f64) -> f64 {
    libm::sqrt(x * x + y * y)
}

/// `a` wrapped into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a.rem_euclid(2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_are_closed_loops_of_the_expected_length() {
        for i in 0..LAYOUTS.len() {
            let t = Track::layout(i);
            let curves = t
                .tiles
                .iter()
                .filter(|x| x.kind != TileKind::Straight)
                .count();
            let straights = t.tiles.len() - curves;
            let want = straights as f64 * TILE + curves as f64 * FRAC_PI_2 * HALF;
            assert!((t.length() - want).abs() < 1e-9);
            let lefts = t.tiles.iter().filter(|x| x.kind == TileKind::Left).count();
            let rights = t.tiles.iter().filter(|x| x.kind == TileKind::Right).count();
            assert_eq!(
                lefts as i32 - rights as i32,
                4,
                "{}: a counter-clockwise loop",
                t.name
            );
        }
        assert_eq!(
            Track::layout(2)
                .tiles
                .iter()
                .filter(|x| x.kind == TileKind::Right)
                .count(),
            1
        );
    }

    #[test]
    fn bad_moves_are_refused_by_name() {
        assert!(Track::from_moves("x", "EENN")
            .unwrap_err()
            .contains("do not return"));
        assert!(Track::from_moves("x", "EQNW").unwrap_err().contains("'Q'"));
        assert!(Track::from_moves("x", "EWEW").is_err());
    }

    #[test]
    fn pose_at_and_locate_agree_everywhere() {
        for i in 0..LAYOUTS.len() {
            let t = Track::layout(i);
            let n = 997;
            for k in 0..n {
                let s = t.length() * k as f64 / n as f64;
                for d in [RIGHT_LANE_D, 0.0, 0.2, -0.25] {
                    let (x, y, h) = t.pose_at(s, d);
                    let l = t.locate(x, y).expect("on the road");
                    assert!(
                        (l.d - d).abs() < 1e-9,
                        "{} s {s} d {d}: got {}",
                        t.name,
                        l.d
                    );
                    let ds = (l.s - s).abs();
                    assert!(
                        ds < 1e-6 || (ds - t.length()).abs() < 1e-6,
                        "{} s {s}: got {}",
                        t.name,
                        l.s
                    );
                    assert!(wrap_angle(l.heading - h).abs() < 1e-9);
                }
            }
            // Consecutive centre points are close: the loop is continuous.
            let mut prev = t.pose_at(0.0, RIGHT_LANE_D);
            for k in 1..=2000 {
                let p = t.pose_at(t.length() * k as f64 / 2000.0, RIGHT_LANE_D);
                let gap = hypot(p.0 - prev.0, p.1 - prev.1);
                assert!(gap < 0.01, "{}: jump {gap} at {k}", t.name);
                prev = p;
            }
        }
    }

    #[test]
    fn off_the_tiles_is_off_the_road() {
        let t = Track::layout(0);
        assert!(t.locate(-0.01, 0.3).is_none());
        // The ring's middle cell has no road.
        assert!(t.locate(1.5 * TILE, 1.5 * TILE).is_none());
        // The outer corner of a curve tile is beyond the white line.
        let l = t.locate(0.01, 0.01).unwrap();
        assert!(l.d.abs() > HALF);
    }
}
