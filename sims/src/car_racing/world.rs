//! The Car Racing world: Gymnasium `CarRacing-v3`'s reset, step, contacts,
//! reward and termination (spec §3, §5.6), driving the rigid-body car.

use super::car::{Car, DT, HULL_POLYS, WHEEL_HALF_L, WHEEL_HALF_W, WHEEL_POS};
use super::geom::convex_touching;
use super::numpy_rng::Pcg64;
use super::render::{Renderer, FRAME_LEN};
use super::track::{Track, MAX_TILES, PLAYFIELD};

/// Physics steps per second of Gymnasium's Car Racing.
pub const FPS: f64 = 50.0;
/// The paper's control rate for Car Racing (env steps per wall-clock second).
pub const CAR_RACING_HZ: f64 = 20.5;
/// Gymnasium's episode step limit.
pub const MAX_EPISODE_STEPS: u32 = 1000;
/// Box2D sensor overlap distance: two 1 cm polygon skins, metres.
pub const CONTACT_SKIN: f64 = 0.02;
/// Most tiles a wheel's contact set can hold here.
pub const MAX_WHEEL_TILES: usize = 8;

/// Options of the world (defaults are Gymnasium's `CarRacing-v3`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarRacingConfig {
    /// Step limit (the TimeLimit wrapper), steps.
    pub max_steps: u32,
    /// `lap_complete_percent` (see spec §3.4; with the default it never fires).
    pub lap_complete_percent: f64,
    /// The D-COACH authors' rule: end the episode after this many steps without
    /// a new tile (`None` = off, Gymnasium's behaviour).
    pub no_progress_steps: Option<u32>,
    /// Render the 96×96 observation every step (off = physics only).
    pub render: bool,
    /// Teaching tracks: each episode of a run's sequence drives the hardest
    /// ([`Track::hardness`]) of this many candidate tracks; 1 = the run's
    /// random track, as Gymnasium. Explicit [`CarRacing::reset`] ignores it.
    pub track_choice: u32,
}

impl Default for CarRacingConfig {
    fn default() -> Self {
        CarRacingConfig {
            max_steps: MAX_EPISODE_STEPS,
            lap_complete_percent: 0.95,
            no_progress_steps: None,
            render: true,
            track_choice: 1,
        }
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EndReason {
    /// All tiles visited (or the lap flag fired): `terminated`, `lap_finished`.
    LapFinished,
    /// Hull origin left the playfield: `terminated`, reward −100.
    OutOfPlayfield,
    /// The step limit: `truncated`.
    TimeLimit,
    /// The authors' optional no-new-tile limit.
    NoProgress,
}

/// What one step returned.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// Step reward (Gymnasium's).
    pub reward: f64,
    /// `Some` when the episode ended with this step.
    pub end: Option<EndReason>,
}

/// A wheel's contact set: the tiles it touched at the last contact update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TileSet {
    ids: [u16; MAX_WHEEL_TILES],
    n: u8,
}

impl TileSet {
    /// The tile indices.
    pub fn as_slice(&self) -> &[u16] {
        &self.ids[..self.n as usize]
    }
    fn clear(&mut self) {
        self.n = 0;
    }
    fn push(&mut self, t: u16) {
        if (self.n as usize) < MAX_WHEEL_TILES {
            self.ids[self.n as usize] = t;
            self.n += 1;
        }
    }
}

/// The Car Racing world (one Gymnasium env).
#[derive(Debug, Clone)]
pub struct CarRacing {
    /// Options.
    pub config: CarRacingConfig,
    /// The current track.
    pub track: Track,
    /// The car.
    pub car: Car,
    /// The car before the last step (the state the last action was chosen in).
    pub car_before: Car,
    /// Tile i visited (rewarded).
    pub visited: Vec<bool>,
    /// Tile i touched by any car part (drawn in the plain road colour).
    pub touched: Vec<bool>,
    /// Per wheel, the tiles of its contact set.
    pub wheel_tiles: [TileSet; 4],
    /// Tiles visited so far.
    pub visited_count: usize,
    /// Gymnasium's running reward: tile bonuses − 0.1 per step (no −100).
    pub internal_reward: f64,
    prev_reward: f64,
    new_lap: bool,
    /// Simulated time since reset, seconds (0.02 after the reset step).
    pub t: f64,
    /// Env steps since reset.
    pub steps: u32,
    /// Steps since the last new tile.
    pub steps_since_new_tile: u32,
    /// Sum of the step rewards of this episode.
    pub episode_return: f64,
    /// Seed of the current track.
    pub seed: u64,
    /// Outcome of the last step.
    pub last: Step,
    tile_centre: Vec<[f64; 3]>,
    frame: Vec<u8>,
    renderer: Renderer,
    frame_seq: u32,
    /// Seed of the run: successive episodes use [`episode_seed`]`(run_seed, k)`.
    pub run_seed: u64,
    /// Episodes started from the run seed so far (the current one is `episode - 1`).
    pub episode: u64,
    /// Scratch track for weighing candidates (`config.track_choice`).
    candidate: Track,
    /// Env steps over all episodes (the HAL's tick counter).
    pub total_steps: u64,
}

/// Track seed of episode `k` of a run seeded with `run_seed` (a SplitMix64
/// hash, reduced to 31 bits so it is also a plain Gymnasium seed).
pub fn episode_seed(run_seed: u64, k: u64) -> u64 {
    let mut z = run_seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(k.wrapping_add(1)));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) >> 33
}

impl CarRacing {
    /// A world whose episodes follow the deterministic seed sequence of
    /// `run_seed` (see [`episode_seed`]); starts episode 0.
    pub fn with_run_seed(config: CarRacingConfig, run_seed: u64) -> Self {
        let mut w = Self::new(config, episode_seed(run_seed, 0));
        w.run_seed = run_seed;
        if config.track_choice > 1 {
            w.start_teaching_track(0);
        }
        w.episode = 1;
        w
    }

    /// Starts the next episode of the run's seed sequence. Does not allocate.
    pub fn next_episode(&mut self) {
        let k = self.episode;
        self.episode += 1;
        if self.config.track_choice > 1 {
            self.start_teaching_track(k);
        } else {
            self.reset(episode_seed(self.run_seed, k));
        }
    }

    /// Starts episode `k` on the hardest of `config.track_choice` candidate
    /// tracks: candidate c is `episode_seed(run_seed + c·2⁴⁰, k)`, so
    /// candidate 0 is the random track. Each is generated once, into the
    /// scratch track, and the best so far is swapped into `track`.
    fn start_teaching_track(&mut self, k: u64) {
        let mut best = f64::NEG_INFINITY;
        for c in 0..self.config.track_choice as u64 {
            let s = episode_seed(self.run_seed.wrapping_add(c << 40), k);
            self.candidate.generate(&mut Pcg64::from_seed(s));
            let h = self.candidate.hardness();
            if h > best {
                best = h;
                self.seed = s;
                core::mem::swap(&mut self.track, &mut self.candidate);
            }
        }
        self.start_on_track();
    }

    /// A world with `config`, reset to the track of `seed`.
    pub fn new(config: CarRacingConfig, seed: u64) -> Self {
        let mut w = CarRacing {
            config,
            track: Track::new(),
            car: Car::new(0.0, 0.0, 0.0),
            car_before: Car::new(0.0, 0.0, 0.0),
            visited: Vec::with_capacity(MAX_TILES),
            touched: Vec::with_capacity(MAX_TILES),
            wheel_tiles: [TileSet::default(); 4],
            visited_count: 0,
            internal_reward: 0.0,
            prev_reward: 0.0,
            new_lap: false,
            t: 0.0,
            steps: 0,
            steps_since_new_tile: 0,
            episode_return: 0.0,
            seed,
            last: Step::default(),
            tile_centre: Vec::with_capacity(MAX_TILES),
            frame: vec![0; FRAME_LEN],
            renderer: Renderer::new(),
            frame_seq: 0,
            run_seed: 0,
            episode: 0,
            candidate: Track::new(),
            total_steps: 0,
        };
        w.reset(seed);
        w
    }

    /// Gymnasium's `reset(seed=seed)`: new track, car at tile 0, one
    /// uncontrolled step, observation rendered. Does not allocate.
    pub fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.track.generate(&mut Pcg64::from_seed(seed));
        self.start_on_track();
    }

    /// The rest of [`CarRacing::reset`] once `track` holds the track of `seed`.
    fn start_on_track(&mut self) {
        let n = self.track.len();
        self.visited.clear();
        self.visited.resize(n, false);
        self.touched.clear();
        self.touched.resize(n, false);
        self.tile_centre.clear();
        for q in &self.track.tiles {
            let cx = (q[0][0] + q[1][0] + q[2][0] + q[3][0]) * 0.25;
            let cy = (q[0][1] + q[1][1] + q[2][1] + q[3][1]) * 0.25;
            let r = q
                .iter()
                .map(|p| (p[0] - cx).hypot(p[1] - cy))
                .fold(0.0, f64::max);
            self.tile_centre.push([cx, cy, r]);
        }
        self.visited_count = 0;
        self.internal_reward = 0.0;
        self.prev_reward = 0.0;
        self.new_lap = false;
        self.t = 0.0;
        self.steps = 0;
        self.steps_since_new_tile = 0;
        self.episode_return = 0.0;
        self.last = Step::default();
        for s in &mut self.wheel_tiles {
            s.clear();
        }
        let p0 = self.track.points[0];
        let beta = p0.beta;
        self.car = Car::new(p0.x, p0.y, beta);
        // Reset step: no controls, the car update does nothing at rest. The
        // contact update sees the wheels where Gymnasium creates them: at the
        // *unrotated* offsets, with angle β0 (spec §2.6).
        let mut corners = [[[0.0; 2]; 4]; 4];
        for (i, c) in corners.iter_mut().enumerate() {
            let centre = [p0.x + WHEEL_POS[i][0], p0.y + WHEEL_POS[i][1]];
            *c = rect_corners(centre, beta, WHEEL_HALF_W, WHEEL_HALF_L);
        }
        self.contact_update_with(&corners);
        // Box2D's position correction then pulls wheels and hull together,
        // turning the hull by Δ(β0) (fitted to Gymnasium's post-reset states,
        // seeds 0..49: residual < 2e-5 rad) and leaving joint angles −Δ.
        let (sb, cb) = beta.sin_cos();
        let delta = -sb * (0.04845 + 0.00091 * (1.0 - cb));
        let shift_local_x = 0.0033 * sb;
        let origin = [p0.x + shift_local_x * cb, p0.y + shift_local_x * sb];
        self.car.angle = beta + delta;
        self.car.set_position(origin);
        for w in &mut self.car.wheels {
            w.joint_angle = -delta;
        }
        self.t += DT;
        self.car_before = self.car.clone();
        if self.config.render {
            self.render();
        }
    }

    /// Number of tiles of the current track.
    pub fn n_tiles(&self) -> usize {
        self.track.len()
    }

    /// Every wheel is off the road (touching no tile).
    pub fn off_road(&self) -> bool {
        self.wheel_tiles.iter().all(|w| w.as_slice().is_empty())
    }

    /// The car's speed along the track's direction at centreline point `i`,
    /// m/s (negative: driving against the track).
    pub fn speed_along_track(&self, i: usize) -> f64 {
        let q = self.track.points[i];
        -q.beta.sin() * self.car.vel[0] + q.beta.cos() * self.car.vel[1]
    }

    /// One env step with action (steer [-1, 1], gas [0, 1], brake [0, 1]),
    /// taken as float32 like Gymnasium. Does not allocate.
    pub fn step(&mut self, action: [f32; 3]) -> Step {
        self.car_before = self.car.clone();
        self.car
            .apply_controls(action[0] as f64, action[1] as f64, action[2] as f64);
        self.car.update(DT);
        let before = self.visited_count;
        self.contact_update();
        self.car.integrate(DT);
        self.t += DT;
        self.steps += 1;
        self.total_steps += 1;
        if self.visited_count > before {
            self.steps_since_new_tile = 0;
        } else {
            self.steps_since_new_tile += 1;
        }
        if self.config.render {
            self.render();
        }
        self.internal_reward -= 0.1;
        let mut reward = self.internal_reward - self.prev_reward;
        self.prev_reward = self.internal_reward;
        let mut end = None;
        if self.visited_count == self.track.len() || self.new_lap {
            end = Some(EndReason::LapFinished);
        }
        let p = self.car.position();
        if p[0].abs() > PLAYFIELD || p[1].abs() > PLAYFIELD {
            end = Some(EndReason::OutOfPlayfield);
            reward = -100.0;
        }
        if end.is_none() {
            if let Some(limit) = self.config.no_progress_steps {
                if self.steps_since_new_tile >= limit {
                    end = Some(EndReason::NoProgress);
                }
            }
        }
        if end.is_none() && self.steps >= self.config.max_steps {
            end = Some(EndReason::TimeLimit);
        }
        self.episode_return += reward;
        self.last = Step { reward, end };
        self.last
    }

    /// The contact update of a world step, from the current poses.
    fn contact_update(&mut self) {
        let mut corners = [[[0.0; 2]; 4]; 4];
        for (i, c) in corners.iter_mut().enumerate() {
            *c = self.car.wheel_corners(i);
        }
        self.contact_update_with(&corners);
        // Hull fixtures only recolour tiles.
        let o = self.car.position();
        let mut poly = [[0.0; 2]; 8];
        for part in HULL_POLYS {
            for (d, s) in poly.iter_mut().zip(part.iter()) {
                *d = self.car.to_world(*s);
            }
            let poly = &poly[..part.len()];
            for k in 0..self.track.len() {
                let c = self.tile_centre[k];
                let (dx, dy) = (c[0] - o[0], c[1] - o[1]);
                let rr = c[2] + 2.9 + CONTACT_SKIN;
                if dx * dx + dy * dy > rr * rr || self.touched[k] {
                    continue;
                }
                if convex_touching(poly, &self.track.tiles[k], CONTACT_SKIN) {
                    self.touched[k] = true;
                }
            }
        }
    }

    fn contact_update_with(&mut self, corners: &[[[f64; 2]; 4]; 4]) {
        let n = self.track.len();
        for (i, wc) in corners.iter().enumerate() {
            let cx = (wc[0][0] + wc[2][0]) * 0.5;
            let cy = (wc[0][1] + wc[2][1]) * 0.5;
            self.wheel_tiles[i].clear();
            for k in 0..n {
                let c = self.tile_centre[k];
                let (dx, dy) = (c[0] - cx, c[1] - cy);
                let rr = c[2] + 0.61 + CONTACT_SKIN;
                if dx * dx + dy * dy > rr * rr {
                    continue;
                }
                if convex_touching(wc, &self.track.tiles[k], CONTACT_SKIN) {
                    self.wheel_tiles[i].push(k as u16);
                    self.touched[k] = true;
                    if !self.visited[k] {
                        self.visited[k] = true;
                        self.internal_reward += 1000.0 / n as f64;
                        self.visited_count += 1;
                        if k == 0
                            && self.visited_count as f64 / n as f64
                                > self.config.lap_complete_percent
                        {
                            self.new_lap = true;
                        }
                    }
                }
            }
            self.car.wheels[i].on_road = self.wheel_tiles[i].n > 0;
        }
    }

    /// Renders the observation of the current state into the frame buffer.
    pub fn render(&mut self) {
        self.renderer.render(
            &self.track,
            &self.touched,
            &self.car,
            self.t,
            self.internal_reward,
            &mut self.frame,
        );
        self.frame_seq = self.frame_seq.wrapping_add(1);
    }

    /// The last rendered 96×96×3 observation (rows × columns × RGB).
    pub fn frame(&self) -> &[u8] {
        &self.frame
    }

    /// A counter incremented per rendered frame.
    pub fn frame_sequence(&self) -> u32 {
        self.frame_seq
    }
}

/// Corners of a rectangle with half extents (hw, hl) centred at `c`, turned by `a`.
pub fn rect_corners(c: [f64; 2], a: f64, hw: f64, hl: f64) -> [[f64; 2]; 4] {
    let (s, co) = a.sin_cos();
    let local = [[-hw, hl], [hw, hl], [hw, -hl], [-hw, -hl]];
    let mut out = [[0.0; 2]; 4];
    for (o, l) in out.iter_mut().zip(local) {
        *o = [c[0] + co * l[0] - s * l[1], c[1] + s * l[0] + co * l[1]];
    }
    out
}
