//! The car: Gymnasium's hull and four wheels, modelled as one rigid body with
//! four tyre contacts (spec §4–5.5).
//!
//! The tyre model, engine, brake and steering motor follow `car_dynamics.py`
//! step by step; Box2D's integrator is replaced by the rigid-body semi-implicit
//! Euler step of spec §5.5 with Box2D's per-step motion clamp (100 m/s) and the
//! revolute joint's limit/slop behaviour for the steering angle.

/// Design-unit to metre factor of the car model.
pub const SIZE: f64 = 0.02;
/// Engine power constant (1e8·SIZE²).
pub const ENGINE_POWER: f64 = 100_000_000.0 * SIZE * SIZE;
/// Spin-model moment of inertia of a wheel (4000·SIZE²), kg·m².
pub const WHEEL_MOMENT_OF_INERTIA: f64 = 4000.0 * SIZE * SIZE;
/// Tyre force limit on road (1e6·SIZE²), newtons.
pub const FRICTION_LIMIT: f64 = 1_000_000.0 * SIZE * SIZE;
/// Tyre stiffness (205 000·SIZE²), newtons per (m/s) of slip.
pub const TYRE_STIFFNESS: f64 = 205_000.0 * SIZE * SIZE;
/// Wheel rolling radius, metres.
pub const WHEEL_R: f64 = 27.0 * SIZE;
/// Wheel half width (x), metres.
pub const WHEEL_HALF_W: f64 = 14.0 * SIZE;
/// Wheel half length (y), metres.
pub const WHEEL_HALF_L: f64 = 27.0 * SIZE;
/// Brake: spin removed per step per unit brake, rad/s.
pub const BRAKE_FORCE: f64 = 15.0;
/// Steering joint limit, radians.
pub const STEER_LIMIT: f64 = 0.4;
/// Box2D's angular slop, radians.
pub const ANGULAR_SLOP: f64 = 2.0 / 180.0 * core::f64::consts::PI;
/// Box2D's maximum angular correction per position iteration, radians.
pub const MAX_ANGULAR_CORRECTION: f64 = 8.0 / 180.0 * core::f64::consts::PI;
/// Physics step, seconds (1/FPS).
pub const DT: f64 = 1.0 / 50.0;
/// Box2D's maximum translation per step, metres (caps speed at 100 m/s).
pub const MAX_TRANSLATION: f64 = 2.0;
/// Box2D's maximum rotation per step, radians.
pub const MAX_ROTATION: f64 = 0.5 * core::f64::consts::PI;

/// Mass of hull plus wheels, kg.
pub const MASS: f64 = 7.30192;
/// Centre of mass of hull plus wheels in the car frame (x right, y forward), metres.
pub const COM_LOCAL: [f64; 2] = [0.0, -0.08046];
/// Moment of inertia of hull plus wheels about the centre of mass, kg·m².
pub const INERTIA: f64 = 19.1706;
/// A wheel body's own moment of inertia about its centre (Box2D), kg·m².
pub const WHEEL_BODY_INERTIA: f64 = 0.007459;

/// Wheel centres in the car frame (0 FL, 1 FR, 2 RL, 3 RR), metres.
pub const WHEEL_POS: [[f64; 2]; 4] = [[-1.10, 1.60], [1.10, 1.60], [-1.10, -1.64], [1.10, -1.64]];

/// Hull fixture polygons in the car frame, metres (spoiler, nose, cabin, wing).
pub const HULL_POLYS: [&[[f64; 2]]; 4] = [
    &[[-1.2, 2.6], [1.2, 2.6], [1.2, 2.2], [-1.2, 2.2]],
    &[[-0.3, 2.4], [0.3, 2.4], [0.4, 0.4], [-0.4, 0.4]],
    &[
        [0.5, 0.4],
        [1.0, -0.2],
        [1.0, -0.8],
        [0.4, -1.8],
        [-0.4, -1.8],
        [-1.0, -0.8],
        [-1.0, -0.2],
        [-0.5, 0.4],
    ],
    &[[-1.0, -1.8], [1.0, -1.8], [1.0, -2.4], [-1.0, -2.4]],
];

/// One wheel's state outside the rigid body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wheel {
    /// Steering joint angle (wheel relative to hull), radians.
    pub joint_angle: f64,
    /// Steering target (−action steer for the front wheels, 0 rear), radians.
    pub steer: f64,
    /// Steering motor speed set this step, rad/s.
    pub motor_speed: f64,
    /// Steering joint speed of the last step (wheel relative to hull), rad/s.
    pub joint_speed: f64,
    /// Spin rate of the tyre model, rad/s.
    pub omega: f64,
    /// Gas level in [0, 1].
    pub gas: f64,
    /// Brake level (≥ 0.9 locks).
    pub brake: f64,
    /// Cosmetic rotation phase, radians.
    pub phase: f64,
    /// True if the wheel's contact set (from the last contact update) holds a tile.
    pub on_road: bool,
}

/// The car: one rigid body (hull + wheels) and four tyre states.
#[derive(Debug, Clone, PartialEq)]
pub struct Car {
    /// Centre of mass position, metres.
    pub com: [f64; 2],
    /// Hull angle, radians (forward = (−sin, cos)).
    pub angle: f64,
    /// Centre-of-mass velocity, m/s.
    pub vel: [f64; 2],
    /// Angular velocity, rad/s.
    pub omega: f64,
    /// Wheels 0 FL, 1 FR, 2 RL, 3 RR.
    pub wheels: [Wheel; 4],
    force: [f64; 2],
    torque: f64,
}

#[inline]
fn rot(a: f64, v: [f64; 2]) -> [f64; 2] {
    let (s, c) = a.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1]]
}

impl Car {
    /// A car at rest with its hull origin at (x, y) and hull angle `angle`.
    pub fn new(x: f64, y: f64, angle: f64) -> Self {
        let c = rot(angle, COM_LOCAL);
        Car {
            com: [x + c[0], y + c[1]],
            angle,
            vel: [0.0; 2],
            omega: 0.0,
            wheels: [Wheel::default(); 4],
            force: [0.0; 2],
            torque: 0.0,
        }
    }

    /// Hull body origin (what Gymnasium reports as the hull position), metres.
    pub fn position(&self) -> [f64; 2] {
        let c = rot(self.angle, COM_LOCAL);
        [self.com[0] - c[0], self.com[1] - c[1]]
    }

    /// Moves the car so that its hull origin is at `p`, metres.
    pub fn set_position(&mut self, p: [f64; 2]) {
        let c = rot(self.angle, COM_LOCAL);
        self.com = [p[0] + c[0], p[1] + c[1]];
    }

    /// Speed of the centre of mass, m/s.
    pub fn speed(&self) -> f64 {
        self.vel[0].hypot(self.vel[1])
    }

    /// World position of wheel `i`'s centre, metres.
    pub fn wheel_position(&self, i: usize) -> [f64; 2] {
        let o = self.position();
        let r = rot(self.angle, WHEEL_POS[i]);
        [o[0] + r[0], o[1] + r[1]]
    }

    /// World angle of wheel `i` (hull angle + joint angle), radians.
    pub fn wheel_angle(&self, i: usize) -> f64 {
        self.angle + self.wheels[i].joint_angle
    }

    /// World velocity of the body point `p` (world coordinates), m/s.
    pub fn point_velocity(&self, p: [f64; 2]) -> [f64; 2] {
        let r = [p[0] - self.com[0], p[1] - self.com[1]];
        [
            self.vel[0] - self.omega * r[1],
            self.vel[1] + self.omega * r[0],
        ]
    }

    /// Velocity in the car frame (x right, y forward) of the centre of mass, m/s.
    pub fn local_velocity(&self) -> [f64; 2] {
        rot(-self.angle, self.vel)
    }

    /// Sets the controls like `Car.steer/gas/brake`: steer target −`steer`,
    /// rear gas rising by at most 0.1 per call, brake on every wheel.
    pub fn apply_controls(&mut self, steer: f64, gas: f64, brake: f64) {
        self.wheels[0].steer = -steer;
        self.wheels[1].steer = -steer;
        let g = if gas.is_nan() {
            0.0
        } else {
            gas.clamp(0.0, 1.0)
        };
        for w in &mut self.wheels[2..4] {
            let mut diff = g - w.gas;
            if diff > 0.1 {
                diff = 0.1;
            }
            w.gas += diff;
        }
        for w in &mut self.wheels {
            w.brake = brake;
        }
    }

    /// `Car.step(dt)`: steering motor speeds, tyre forces and wheel spin.
    /// Uses each wheel's `on_road` (the contact set of the last world step).
    pub fn update(&mut self, dt: f64) {
        self.force = [0.0; 2];
        self.torque = 0.0;
        for i in 0..4 {
            let p = self.wheel_position(i);
            let wa = self.wheel_angle(i);
            let v = self.point_velocity(p);
            let w = &mut self.wheels[i];
            let e = w.steer - w.joint_angle;
            w.motor_speed = sign(e) * (50.0 * e.abs()).min(3.0);
            let friction_limit = if w.on_road {
                FRICTION_LIMIT
            } else {
                FRICTION_LIMIT * 0.6
            };
            let (s, c) = wa.sin_cos();
            let forw = [-s, c];
            let side = [c, s];
            let vf = forw[0] * v[0] + forw[1] * v[1];
            let vs = side[0] * v[0] + side[1] * v[1];
            w.omega += dt * ENGINE_POWER * w.gas / WHEEL_MOMENT_OF_INERTIA / (w.omega.abs() + 5.0);
            if w.brake >= 0.9 {
                w.omega = 0.0;
            } else if w.brake > 0.0 {
                let dir = -sign(w.omega);
                let mut val = BRAKE_FORCE * w.brake;
                if val.abs() > w.omega.abs() {
                    val = w.omega.abs();
                }
                w.omega += dir * val;
            }
            w.phase += w.omega * dt;
            let vr = w.omega * WHEEL_R;
            let mut f_force = (-vf + vr) * TYRE_STIFFNESS;
            let mut p_force = -vs * TYRE_STIFFNESS;
            let force = (f_force * f_force + p_force * p_force).sqrt();
            if force > friction_limit {
                f_force = f_force / force * friction_limit;
                p_force = p_force / force * friction_limit;
            }
            w.omega -= dt * f_force * WHEEL_R / WHEEL_MOMENT_OF_INERTIA;
            let f = [
                p_force * side[0] + f_force * forw[0],
                p_force * side[1] + f_force * forw[1],
            ];
            self.force[0] += f[0];
            self.force[1] += f[1];
            let r = [p[0] - self.com[0], p[1] - self.com[1]];
            self.torque += r[0] * f[1] - r[1] * f[0];
        }
    }

    /// The world step's integration (spec §5.4 b–f) for the rigid body and the
    /// steering joints.
    pub fn integrate(&mut self, dt: f64) {
        self.vel[0] += dt * self.force[0] / MASS;
        self.vel[1] += dt * self.force[1] / MASS;
        // Steering joints: the motor sets the relative speed; the limit is
        // active only if the angle was at or past it at the start of the step.
        // Angular momentum includes the wheels' own spin about the vertical
        // (I_w·δ̇), so turning the wheels turns the hull back a little.
        let mut spin_old = 0.0;
        let mut spin_new = 0.0;
        let mut speeds = [0.0; 4];
        for (w, sp) in self.wheels.iter().zip(speeds.iter_mut()) {
            let a0 = w.joint_angle;
            let mut speed = w.motor_speed;
            if (a0 >= STEER_LIMIT && speed > 0.0) || (a0 <= -STEER_LIMIT && speed < 0.0) {
                speed = 0.0;
            }
            spin_old += w.joint_speed;
            spin_new += speed;
            *sp = speed;
        }
        self.omega += (dt * self.torque + WHEEL_BODY_INERTIA * (spin_old - spin_new)) / INERTIA;
        // Box2D's motion clamp.
        let tx = dt * self.vel[0];
        let ty = dt * self.vel[1];
        let t2 = tx * tx + ty * ty;
        if t2 > MAX_TRANSLATION * MAX_TRANSLATION {
            let ratio = MAX_TRANSLATION / t2.sqrt();
            self.vel[0] *= ratio;
            self.vel[1] *= ratio;
        }
        let r = dt * self.omega;
        if r * r > MAX_ROTATION * MAX_ROTATION {
            self.omega *= MAX_ROTATION / r.abs();
        }
        self.com[0] += dt * self.vel[0];
        self.com[1] += dt * self.vel[1];
        self.angle += dt * self.omega;
        for (w, speed) in self.wheels.iter_mut().zip(speeds) {
            let a0 = w.joint_angle;
            let at_upper = a0 >= STEER_LIMIT;
            let at_lower = a0 <= -STEER_LIMIT;
            w.joint_speed = speed;
            let mut a = a0 + dt * speed;
            if at_upper {
                let c = (a - STEER_LIMIT - ANGULAR_SLOP).clamp(0.0, MAX_ANGULAR_CORRECTION);
                a -= c;
            } else if at_lower {
                let c = (a + STEER_LIMIT + ANGULAR_SLOP).clamp(-MAX_ANGULAR_CORRECTION, 0.0);
                a -= c;
            }
            w.joint_angle = a;
        }
    }

    /// Corners of wheel `i`'s rectangle in world coordinates, metres.
    pub fn wheel_corners(&self, i: usize) -> [[f64; 2]; 4] {
        let c = self.wheel_position(i);
        let a = self.wheel_angle(i);
        let mut out = [[0.0; 2]; 4];
        let local = [
            [-WHEEL_HALF_W, WHEEL_HALF_L],
            [WHEEL_HALF_W, WHEEL_HALF_L],
            [WHEEL_HALF_W, -WHEEL_HALF_L],
            [-WHEEL_HALF_W, -WHEEL_HALF_L],
        ];
        for (o, l) in out.iter_mut().zip(local) {
            let r = rot(a, l);
            *o = [c[0] + r[0], c[1] + r[1]];
        }
        out
    }

    /// Maps a point of the car frame to world coordinates, metres.
    pub fn to_world(&self, local: [f64; 2]) -> [f64; 2] {
        let o = self.position();
        let r = rot(self.angle, local);
        [o[0] + r[0], o[1] + r[1]]
    }
}

#[inline]
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}
