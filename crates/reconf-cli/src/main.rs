//! `reconf-cli`: the command-line front end of reconf.
//!
//! Data goes to stdout (`--format table|json|csv`), progress and errors to stderr.
//! Angles are degrees and lengths millimetres at this interface (the flag names say so);
//! everything inside the library crates is SI and radians.
//!
//! Exit codes: 0 success, 1 runtime failure (I/O, solver did not converge),
//! 2 bad usage or invalid input, 3 infeasible target (reason and nearest feasible target on stderr),
//! 130 stopped by Ctrl-C (what ran is printed, recordings are finished).

mod arm;
mod bistable;
mod calibrate;
mod demo;
mod design;
mod enumerate;
mod errors;
mod hw;
mod origami;
mod output;
mod plot;
mod progress;
mod recording;
mod robot;
mod shape_report;
mod simulate;
mod solve_shape;
mod stack_plot;
mod tuning_maps;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "reconf-cli",
    version,
    about = "Design, solve and drive modular reconfigurable robots (origami and tunable bistable modules).",
    after_help = "Units: angles in degrees (*_deg), lengths in millimetres (*_mm), energies in millijoules (*_mj) at this interface.\nExit codes: 0 ok, 1 runtime failure, 2 invalid input, 3 infeasible target, 130 stopped by Ctrl-C (recordings finished)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    // -- command variants: bistable module (chapter 3) --
    /// Bistable module: class, resting angles, peak and barriers at one tuning.
    ForwardEl(bistable::ForwardArgs),
    /// Bistable module: tuning (theta_in, L_c) for desired resting angles or barriers.
    InverseEl(bistable::InverseArgs),
    /// Bistable module: SB / AB / MS over the tuning box and the exact boundary.
    PhaseDiagram(tuning_maps::PhaseArgs),
    /// Bistable module: feasible regions of resting angles and barriers (curves 1-8).
    FeasibleRegion(tuning_maps::FeasibleArgs),
    /// Two bistable modules in series: which one transitions first.
    ArmSequence(arm::ArmArgs),
    /// Bistable module: fit parameters to observations by least squares.
    Calibrate(calibrate::CalibrateArgs),
    /// Run the main job on the built-in thesis prototype and write plots.
    Demo(demo::DemoArgs),
    // -- command variants: origami module (chapter 2/4) --
    /// Origami stack: minimum-energy shape for SVJ states/stiffness and tendon displacement(s).
    SolveShape(solve_shape::SolveShapeArgs),
    /// Origami stack: all 8^N final shapes (top-plate position and normal), like Fig. 2.6.
    EnumerateShapes(enumerate::EnumerateArgs),
    /// Origami stack: physics simulation (rapier) under tendon commands (section 4.3).
    Simulate(simulate::SimulateArgs),
    /// Origami stack: stiffnesses and a tendon path reaching a goal clear of obstacles (design by optimisation).
    DesignReach(design::DesignArgs),
    /// Quadruped (section 2.4): a walking, crawling or inching gait in the physics simulation, run by the controller's sequencers.
    SimulateRobot(robot::RobotArgs),
    // -- command variants: recordings --
    /// Recordings (MCAP): info, export a topic as CSV, recover a truncated file.
    Mcap(recording::McapArgs),
    // -- command variants: hardware link --
    /// Talk to the robot's controller over a serial port.
    Hw(hw::HwArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result: anyhow::Result<()> = match cli.command {
        // -- dispatch: bistable --
        Command::ForwardEl(args) => bistable::forward(args),
        Command::InverseEl(args) => bistable::inverse(args),
        Command::PhaseDiagram(args) => tuning_maps::phase_diagram(args),
        Command::FeasibleRegion(args) => tuning_maps::feasible_region(args),
        Command::ArmSequence(args) => arm::arm_sequence(args),
        Command::Calibrate(args) => calibrate::calibrate(args),
        Command::Demo(args) => demo::demo(args),
        // -- dispatch: origami --
        Command::SolveShape(args) => solve_shape::solve_shape(args),
        Command::EnumerateShapes(args) => enumerate::enumerate_shapes(args),
        Command::Simulate(args) => simulate::simulate(args),
        Command::DesignReach(args) => design::design_reach(args),
        Command::SimulateRobot(args) => robot::simulate_robot(args),
        // -- dispatch: recordings --
        Command::Mcap(args) => recording::run(args),
        // -- dispatch: hardware --
        Command::Hw(args) => hw::run(args),
    };
    errors::finish(result)
}
