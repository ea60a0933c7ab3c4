//! reconf's own message schemas (JSON Schema, `schemas/reconf/`).

use crate::writer::Schema;

macro_rules! schema {
    ($(#[$doc:meta])* $name:ident, $file:literal) => {
        $(#[$doc])*
        pub const $name: Schema =
            Schema { name: concat!("reconf.", $file), json_schema: include_str!(concat!("../schemas/reconf/", $file, ".json")) };
    };
}

schema!(
    /// Tendon commands, displacements, lengths and tensions.
    TENDONS, "Tendons");
schema!(
    /// Diagonal lengths, SVJ angles and module energies.
    MODULES, "Modules");
schema!(
    /// End-effector position and speed.
    END_EFFECTOR, "EndEffector");
schema!(
    /// Elastic and kinetic energy.
    ENERGY, "Energy");
schema!(
    /// Contact count and link drift.
    CONTACTS, "Contacts");
schema!(
    /// One environment step.
    ENV_STEP, "EnvStep");
schema!(
    /// The start of an episode.
    EPISODE, "Episode");
schema!(
    /// Motor telemetry.
    MOTORS, "Motors");
schema!(
    /// Heater telemetry.
    HEATERS, "Heaters");
schema!(
    /// The rest of a telemetry report.
    CONTROLLER_STATUS, "ControllerStatus");

schema!(
    /// The quadruped at one sample of a gait.
    ROBOT, "Robot");

/// Every schema reconf writes, Foxglove's included.
pub const ALL: [Schema; 14] = [
    crate::foxglove::FRAME_TRANSFORM,
    crate::foxglove::SCENE_UPDATE,
    crate::foxglove::LOG,
    TENDONS,
    MODULES,
    END_EFFECTOR,
    ENERGY,
    CONTACTS,
    ENV_STEP,
    EPISODE,
    MOTORS,
    HEATERS,
    CONTROLLER_STATUS,
    ROBOT,
];
