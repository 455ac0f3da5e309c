//! The simulated worlds by name: the one list `dcoach-robot --sim`,
//! `dcoach --env` and the teach window parse, with each world's control
//! rate (defined here once).

/// A simulated world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum World {
    /// Continuous Cart-Pole (Gymnasium's physics, the LQR teacher).
    CartPole,
    /// Car Racing from pixels (Gymnasium's CarRacing-v3 re-implemented).
    CarRacing,
    /// Duckie Racing: the lane simulator's 64×64 gray camera.
    Duckie,
}

impl World {
    /// Every world, in the order the help text lists them.
    pub const ALL: [World; 3] = [World::CartPole, World::CarRacing, World::Duckie];

    /// The world's name on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            World::CartPole => "cartpole",
            World::CarRacing => "car-racing",
            World::Duckie => "duckie",
        }
    }

    /// The world named `s` (also `cart-pole`, `car_racing`, `carracing`).
    pub fn parse(s: &str) -> Result<World, String> {
        match s {
            "cartpole" | "cart-pole" => Ok(World::CartPole),
            "car-racing" | "car_racing" | "carracing" => Ok(World::CarRacing),
            "duckie" => Ok(World::Duckie),
            other => Err(format!(
                "unknown world \"{other}\"; expected one of: cartpole, car-racing, duckie"
            )),
        }
    }

    /// Control ticks per second: the paper's rates for Cart-Pole and Car
    /// Racing, the Duckiebot camera's for Duckie.
    pub fn tick_rate_hz(self) -> f64 {
        match self {
            World::CartPole => crate::cartpole::CART_POLE_HZ,
            World::CarRacing => crate::car_racing::CAR_RACING_HZ,
            World::Duckie => crate::duckie::DUCKIE_HZ,
        }
    }

    /// Action dimensions the world's actuator takes: Cart-Pole's force,
    /// Car Racing's (steer, gas, brake), Duckie's (forward velocity,
    /// steering).
    pub fn action_dim(self) -> usize {
        match self {
            World::CartPole => 1,
            World::CarRacing => 3,
            World::Duckie => 2,
        }
    }
}

impl core::fmt::Display for World {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_name_parses_back_and_an_unknown_one_lists_them() {
        for w in World::ALL {
            assert_eq!(World::parse(w.name()), Ok(w));
            assert!(w.tick_rate_hz() > 0.0);
        }
        let e = World::parse("mountain-car").unwrap_err();
        assert!(
            e.contains("\"mountain-car\"") && e.contains("cartpole, car-racing, duckie"),
            "{e}"
        );
        assert_eq!(World::CarRacing.tick_rate_hz(), 20.5);
    }
}
