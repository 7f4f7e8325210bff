//! The parameterised plant model and the catalogue of physical effects that can extend it.
//! Every parameter is named as the plant FMU's variable, so a fitted model is a set of FMU
//! start values.

use crate::error::UnknownParameter;
use ipc_physics::{ActuatorParams, PlantParams, RailFriction};

/// A complete model of the rig: physics, drive and angle sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelConfig {
    pub plant: PlantParams,
    pub actuator: ActuatorParams,
    pub theta_offset: f64,
    /// The cart position sensor's zero [m] (measured = true + offset). Not a plant-FMU variable:
    /// only fitted per episode ([`crate::episodes`]), where the model depends on the cart's
    /// position; a record's shared zero is the free start positions' business.
    pub x_offset: f64,
}

impl ModelConfig {
    /// The paper's Table 3 plant, no friction, ideal drive and sensor.
    pub fn nominal() -> ModelConfig {
        ModelConfig { plant: PlantParams::PAPER, actuator: ActuatorParams::IDEAL, theta_offset: 0.0, x_offset: 0.0 }
    }

    /// Set a parameter by its plant-FMU variable name.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), UnknownParameter> {
        let field = match name {
            "theta_sensor_offset" => Some(&mut self.theta_offset),
            X_SENSOR_OFFSET => Some(&mut self.x_offset),
            _ => self.plant.field_mut(name).or_else(|| self.actuator.field_mut(name)),
        };
        *field.ok_or_else(|| UnknownParameter { name: name.to_string() })? = value;
        Ok(())
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        if name == "theta_sensor_offset" {
            return Some(self.theta_offset);
        }
        if name == X_SENSOR_OFFSET {
            return Some(self.x_offset);
        }
        let mut copy = *self;
        copy.plant.field_mut(name).or_else(|| copy.actuator.field_mut(name)).map(|v| *v)
    }

    /// Plant-FMU variables that differ from the FMU's defaults, as start values.
    pub fn fmu_parameters(&self, cart_fixed: bool) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        let fmu_default = ModelConfig::nominal();
        for name in parameter_names() {
            let (v, d) = (self.get(name).unwrap(), fmu_default.get(name).unwrap());
            if v != d {
                out.push((name.to_string(), v));
            }
        }
        if self.plant.rail_friction.position_dependent {
            out.push(("friction_model".into(), 1.0));
        }
        if cart_fixed {
            out.push(("cart_fixed".into(), 1.0));
        }
        out
    }
}

/// Name of [`ModelConfig::x_offset`] (fitted per episode only).
pub const X_SENSOR_OFFSET: &str = "x_sensor_offset";

/// Whether the model's dynamics depend on where the cart is (rail friction along the rail, a
/// spring): only then can a cart position zero be told from the cart's free start position.
pub fn depends_on_cart_position(cfg: &ModelConfig) -> bool {
    cfg.plant.rail_friction.position_dependent || cfg.plant.cart_spring_stiffness != 0.0
}

/// The parameters a fitted model is reported in (plant-FMU variable names): the physical
/// parameters of `ipc_physics::parameters`, and the angle sensor's offset.
pub fn parameter_names() -> impl Iterator<Item = &'static str> {
    ipc_physics::parameters::names().chain(["theta_sensor_offset"])
}

/// One fitted parameter of an effect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamSpec {
    /// Plant-FMU variable name.
    pub name: &'static str,
    /// Where the fit starts; `None` = the model's current value.
    pub start: Option<f64>,
    /// Typical magnitude (sets finite-difference steps and the scan range).
    pub scale: f64,
    pub min: f64,
    pub max: f64,
}

/// What data an effect needs to be identifiable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Needs {
    /// Nothing beyond the pendulum angle.
    Angle,
    /// A moving cart (an `x` column).
    CartMotion,
    /// A force input (an `F` column that is not all zero) and a moving cart.
    Force,
}

/// A physical effect that can extend the nominal model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effect {
    pub name: &'static str,
    /// What it is, in physical terms.
    pub description: &'static str,
    pub params: &'static [ParamSpec],
    pub needs: Needs,
}

const fn spec(name: &'static str, start: Option<f64>, scale: f64, min: f64, max: f64) -> ParamSpec {
    ParamSpec { name, start, scale, min, max }
}

/// The catalogue. Each effect is implemented by the plant FMU (off by default).
pub const CATALOGUE: &[Effect] = &[
    Effect {
        name: "cart_viscous_friction",
        description: "viscous friction between cart and rail (force proportional to the cart velocity)",
        params: &[spec("cart_viscous_friction", Some(0.0), 1.0, 0.0, 1e3)],
        needs: Needs::CartMotion,
    },
    Effect {
        name: "cart_coulomb_friction",
        description: "constant dry friction between cart and rail, with stick-slip",
        params: &[spec("cart_coulomb_friction", Some(0.0), 2.0, 0.0, 300.0)],
        needs: Needs::CartMotion,
    },
    Effect {
        name: "cart_position_friction",
        description:
            "dry rail friction whose level varies along the rail, F0 + a cos(kx) + b sin(kx) (the paper's curve)",
        params: &[
            spec("friction_F0", Some(5.0), 5.0, 0.0, 300.0),
            spec("friction_a", Some(0.0), 2.0, -300.0, 300.0),
            spec("friction_b", Some(0.0), 2.0, -300.0, 300.0),
        ],
        needs: Needs::CartMotion,
    },
    Effect {
        name: "pivot_viscous_damping",
        description: "viscous damping at the pendulum pivot (torque proportional to the angular velocity)",
        params: &[spec("pivot_damping", Some(0.0), 2e-3, 0.0, 10.0)],
        needs: Needs::Angle,
    },
    Effect {
        name: "pivot_coulomb_friction",
        description: "dry friction torque at the pendulum pivot",
        params: &[spec("pivot_coulomb_friction", Some(0.0), 2e-3, 0.0, 10.0)],
        needs: Needs::Angle,
    },
    Effect {
        name: "actuator_gain",
        description: "the drive delivers a different force than commanded (gain error)",
        params: &[spec("actuator_gain", None, 0.2, 0.05, 20.0)],
        needs: Needs::Force,
    },
    Effect {
        name: "actuator_deadzone",
        description: "small force commands produce no force (drive dead zone)",
        params: &[spec("actuator_deadzone", Some(0.0), 1.0, 0.0, 100.0)],
        needs: Needs::Force,
    },
    Effect {
        name: "input_delay",
        description: "the force acts later than commanded (transport delay)",
        params: &[spec("input_delay", Some(0.0), 0.005, 0.0, 0.3)],
        needs: Needs::Force,
    },
    Effect {
        name: "actuator_time_constant",
        description: "the force follows the command with a first-order lag (motor current, belt): \
                      tau dF/dt = F_cmd - F",
        params: &[spec("actuator_time_constant", Some(0.02), 0.01, 0.0, 0.5)],
        needs: Needs::Force,
    },
    Effect {
        name: "theta_sensor_offset",
        description: "the angle sensor's zero is offset from the true vertical",
        params: &[spec("theta_sensor_offset", Some(0.0), 0.01, -0.5, 0.5)],
        needs: Needs::Angle,
    },
    Effect {
        name: "pendulum_length",
        description: "the pendulum's (equivalent) length differs from the nominal one",
        params: &[spec("pendulum_length", None, 0.05, 0.01, 5.0)],
        needs: Needs::Angle,
    },
    Effect {
        name: "cart_mass",
        description: "the moving mass of the cart differs from the nominal one",
        params: &[spec("cart_mass", None, 0.3, 0.05, 100.0)],
        needs: Needs::Force,
    },
    Effect {
        name: "cart_spring",
        description: "a spring pulls the cart towards a rest position (cable, belt tension): force -k (x - x_rest)",
        params: &[
            spec("cart_spring_stiffness", Some(0.0), 5.0, 0.0, 1e4),
            spec("cart_spring_rest_position", Some(0.0), 0.05, -10.0, 10.0),
        ],
        needs: Needs::CartMotion,
    },
    Effect {
        name: "cart_constant_force",
        description: "a constant force on the cart (tilted rail, cable drag)",
        params: &[spec("cart_constant_force", Some(0.0), 1.0, -300.0, 300.0)],
        needs: Needs::CartMotion,
    },
    Effect {
        name: "cart_quadratic_drag",
        description: "drag on the cart growing with the square of its speed: force -c |v| v",
        params: &[spec("cart_quadratic_drag", Some(0.0), 1.0, 0.0, 1e3)],
        needs: Needs::CartMotion,
    },
    Effect {
        name: "cart_stribeck_friction",
        description: "static rail friction above the kinetic level, falling off with the speed (Stribeck): \
                      F_k + F_s exp(-(v/v_s)^2)",
        params: &[
            spec("cart_stribeck_friction", Some(1.0), 1.0, 0.0, 300.0),
            spec("cart_stribeck_velocity", Some(0.02), 0.01, 1e-4, 1.0),
        ],
        needs: Needs::CartMotion,
    },
    Effect {
        name: "pendulum_quadratic_drag",
        description: "air drag on the pendulum growing with the square of its angular velocity: torque -c |w| w",
        params: &[spec("pendulum_quadratic_drag", Some(0.0), 1e-4, 0.0, 10.0)],
        needs: Needs::Angle,
    },
    Effect {
        name: "pendulum_inertia",
        description: "a physical pendulum (e.g. a uniform rod): its centre of mass and its own inertia about it \
                      differ from the point mass",
        params: &[
            spec("pendulum_length", None, 0.05, 0.01, 5.0),
            spec("pendulum_inertia", Some(0.0), 0.005, 0.0, 10.0),
        ],
        needs: Needs::Angle,
    },
    Effect {
        name: "actuator_force_limit",
        description: "the drive saturates: it delivers at most a limited force whatever the command",
        params: &[spec("actuator_force_limit", Some(0.0), 10.0, 0.0, 1e4)],
        needs: Needs::Force,
    },
];

/// Rail friction of the position-dependent effect: switched on when its parameters are fitted.
pub fn enable_effect(cfg: &mut ModelConfig, effect: &Effect) {
    if effect.params.iter().any(|p| p.name == "friction_F0") {
        cfg.plant.rail_friction = RailFriction {
            position_dependent: true,
            coulomb: cfg.plant.rail_friction.coulomb,
            ..cfg.plant.rail_friction
        };
    }
}

/// The pendulum's own moment of inertia about its centre of mass [kg.m2] (0 for the point mass;
/// the plant parameter `pendulum_inertia` where the plant has it).
pub fn pendulum_inertia(cfg: &ModelConfig) -> f64 {
    cfg.get("pendulum_inertia").unwrap_or(0.0)
}
