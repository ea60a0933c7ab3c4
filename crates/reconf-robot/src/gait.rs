//! The gaits, run by the controller's own code: one adapter turns the `reconf-control`
//! [`Controller`] (the logic the firmware runs, its sequencer included) into the simulated
//! robot's inputs. Its motor outputs drive simulated gearmotors ([`SimMotor`]) whose
//! capstan winding is each tendon's displacement; its heater outputs drive each SVJ group's
//! thermal model, and a joint turns soft above the softening temperature and rigid (at its
//! present shape) once it has cooled below the rigid one. The adapter is also the host: it
//! arms the controller, zeroes the motors, renews heater leases, feeds the watchdog and
//! sequences the set-up the thesis does by hand (collapse or bend module 1, contract the
//! body) before it starts the gait.

use reconf_control::sim::SimMotor;
use reconf_control::{Controller, ControllerConfig, Instant};
use reconf_origami::{CentralTendonSolver, ModuleGeometry, SvjStates};
use reconf_protocol::{Board, Command, Gait, HeaterMode, N_HEATERS, N_MOTORS, Request};
use reconf_units::{deg_to_rad, rad_to_deg};
use serde::Serialize;

use crate::error::{Result, RobotError, invalid};
use crate::file::RobotFile;
use crate::robot::{CENTRAL_SVJS, Robot, leg_modules};

/// The thesis's motor speeds (section 2.4.3), m/s. Inching has none printed; its phase
/// times (body and rear legs pulled by t = 2.9 s, rear legs released by 4.1 s) need the
/// leg's 25 mm in 1.2 s and the body's 50 mm in 2.9 s, so at least 21 mm/s: 25.
pub fn default_speed_m_s(gait: Gait) -> f64 {
    match gait {
        Gait::Walk => 0.0186,
        Gait::Crawl => 0.0423,
        Gait::Inch => 0.025,
    }
}

/// Default tendon displacement of an actuated leg, m (the thesis prints none): walking
/// slants module 2 within its one-soft-joint range (about 6 mm before the facet closes);
/// crawling bends module 2 by about 15 deg (3 mm: in this model larger pulls throw the
/// robot forward by 100 mm and more per cycle); inching collapses module 4 (its fold limit
/// is at about 29 mm).
pub fn default_displacement_m(gait: Gait) -> f64 {
    match gait {
        Gait::Walk => 0.005,
        Gait::Crawl => 0.003,
        Gait::Inch => 0.025,
    }
}

/// Default tendon displacement of the body motor, m: inching contracts the central body by
/// 50 mm of its 58 mm range (the thesis's robot moves about 60 mm per cycle, so its central
/// body contracts nearly fully); walking and crawling keep the body still.
pub fn default_body_displacement_m(gait: Gait) -> f64 {
    match gait {
        Gait::Inch => 0.050,
        Gait::Walk | Gait::Crawl => 0.0,
    }
}

/// Heater channels the adapter wires to the robot's joint groups.
const CENTRAL_HEATER: usize = 0;
const SETUP_HEATER: usize = 1;
const GAIT_HEATER: usize = 2;
/// Controller period, s (the physics step).
const PERIOD_S: f64 = 0.01;
/// Heater lease renewed every period, ms.
const LEASE_MS: u32 = 1000;
/// Longest a set-up step waits for the robot to come to rest, s (a robot rocking on a soft
/// joint goes on after it).
const SETTLE_MAX_S: f64 = 5.0;
/// Longest any set-up step may take, s.
const STEP_TIMEOUT_S: f64 = 1200.0;

/// Which SVJs the gait uses, per leg: found from the kinematic model once per robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Layout {
    /// Each leg's yaw about the vertical, rad (module 1's bend then points outward).
    pub leg_yaw_rad: [f64; 4],
    /// Module 1's two SVJs the crawl and inch set-up bend.
    pub bend_pair: [usize; 2],
    /// Tendon displacement that bends module 1 by the file's angle, m.
    pub bend_displacement_m: f64,
    /// Per leg, module 2's two SVJs whose bend moves the foot down and back (crawling).
    pub crawl_pair: [[usize; 2]; 4],
    /// Per leg, module 2's SVJ whose slant moves the foot forward and up (walking).
    pub walk_joint: [usize; 4],
}

fn solve_top(g: &ModuleGeometry, soft: [bool; 3], d: f64) -> Result<reconf_origami::Pose> {
    let mut solver = CentralTendonSolver::try_with_stiffness(vec![g.clone()], vec![SvjStates(soft)], vec![[1.0; 3]])?;
    let sol = solver.solve(d, None)?;
    Ok(sol.modules[0].top_in_base)
}

fn leg_rotation(yaw: f64) -> nalgebra::Rotation3<f64> {
    nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw)
        * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), std::f64::consts::PI)
}

impl Layout {
    /// Works the layout out on the kinematic model (central tendon, binary SVJs).
    pub fn new(file: &RobotFile, speeds: &GaitSettings) -> Result<Self> {
        let mut layout = Layout {
            leg_yaw_rad: [0.0; 4],
            bend_pair: [0, 1],
            bend_displacement_m: 0.0,
            crawl_pair: [[0, 1]; 4],
            walk_joint: [0; 4],
        };
        let half_pi = std::f64::consts::FRAC_PI_2;
        // Front and rear legs of a side are alike: work out the left (0) and right (1) leg
        // and copy them to the rear ones (2, 3).
        for leg in 0..2 {
            let modules = leg_modules(leg, file.legs.tube_stiffness_nm_per_rad)?;
            let (m1, m2) = (&modules[0], &modules[1]);
            // Module 1 bent by the file's angle with SVJs 0 and 1 soft, in 0.2 mm steps.
            let target = deg_to_rad(file.legs.bend_deg);
            let mut bend = None;
            let mut d = 0.0;
            while d < 0.03 {
                d += 0.0002;
                let Ok(t) = solve_top(m1, [true, true, false], d) else { break };
                if t.rotation[(2, 2)].clamp(-1.0, 1.0).acos() >= target {
                    bend = Some((d, t));
                    break;
                }
            }
            let (bend_m, t1) =
                bend.ok_or_else(|| invalid(format!("module 1 cannot bend by {} deg", file.legs.bend_deg)))?;
            layout.bend_displacement_m = layout.bend_displacement_m.max(bend_m);
            let axis = t1.rotation * nalgebra::Vector3::z();
            let psi = axis.y.atan2(axis.x);
            // Leg-frame (a, b, c) maps to Rz(yaw) (a, -b, -c): the bent leg's direction is at
            // angle yaw - psi, which must point outward (+y left, -y right).
            let yaw = if leg == 0 { half_pi + psi } else { -half_pi + psi };
            let rest34: f64 =
                modules[2..].iter().map(|g| g.rest_pose().translation.norm() + 2.0 * g.plate_offset()).sum();
            let tip = |pose: &reconf_origami::Pose| -> nalgebra::Vector3<f64> {
                pose.rotation * nalgebra::Vector3::new(0.0, 0.0, rest34) + pose.translation
            };
            let rest2 =
                reconf_origami::chain::compose_chain(std::slice::from_ref(m2), &[m2.rest_shape()])[0].top_in_base;
            // Crawling: module 2's pair whose bend moves the foot down and back the most.
            let r = leg_rotation(yaw) * t1.rotation;
            let mut crawl_pair = [0, 1];
            let mut best = f64::NEG_INFINITY;
            for rigid in 0..3 {
                let soft = [rigid != 0, rigid != 1, rigid != 2];
                let Ok(t2) = solve_top(m2, soft, speeds.crawl_displacement_m) else { continue };
                let delta = r * (tip(&t2) - tip(&rest2));
                let score = -delta.x - delta.z;
                if score > best {
                    best = score;
                    crawl_pair = [(rigid + 1) % 3, (rigid + 2) % 3];
                    crawl_pair.sort_unstable();
                }
            }
            // Walking: module 2's joint whose slant moves the foot forward the most, with
            // module 1 collapsed.
            let t1c = solve_top(m1, [true; 3], file.legs.walk_collapse_mm * 1e-3)?;
            let r = leg_rotation(yaw) * t1c.rotation;
            let mut walk_joint = 0;
            let mut best = f64::NEG_INFINITY;
            for j in 0..3 {
                let mut soft = [false; 3];
                soft[j] = true;
                let Ok(t2) = solve_top(m2, soft, speeds.walk_displacement_m) else { continue };
                let delta = r * (tip(&t2) - tip(&rest2));
                if delta.x > best {
                    best = delta.x;
                    walk_joint = j;
                }
            }
            for same in [leg, leg + 2] {
                layout.leg_yaw_rad[same] = yaw;
                layout.crawl_pair[same] = crawl_pair;
                layout.walk_joint[same] = walk_joint;
            }
        }
        Ok(layout)
    }
}

/// The displacements the layout is worked out for (the gait's own, m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitSettings {
    /// Walking displacement, m.
    pub walk_displacement_m: f64,
    /// Crawling displacement, m.
    pub crawl_displacement_m: f64,
}

/// One gait run's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitRun {
    /// Which gait.
    pub gait: Gait,
    /// Cycles to run.
    pub cycles: u16,
    /// Motor (tendon) speed, m/s.
    pub speed_m_s: f64,
    /// Tendon displacement of an actuated leg, m.
    pub displacement_m: f64,
    /// Tendon displacement of the body motor where the gait pulls it (inching), m.
    pub body_displacement_m: f64,
    /// Legs the gait actuates, as `reconf_protocol::legs` masks them (bit `i` = leg `i` of
    /// [`crate::robot::LEG_NAMES`]); the others hold still with their gait joints rigid. One side
    /// only turns the robot.
    pub legs: u8,
}

/// What one cycle (or the whole run) did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CycleReport {
    /// Forward distance of the robot's centre of mass along the start heading, mm.
    pub distance_mm: f64,
    /// Its mean speed, mm/s.
    pub speed_mm_s: f64,
    /// Duration, s.
    pub cycle_s: f64,
    /// Sideways displacement, mm (positive to the left).
    pub lateral_drift_mm: f64,
    /// Change of heading, deg (positive turning left).
    pub heading_change_deg: f64,
    /// Mechanical work of the five motors on their tendons, J.
    pub motor_energy_j: f64,
    /// Electrical energy into the heaters, J.
    pub heater_energy_j: f64,
}

/// A whole run: the set-up, each cycle and the overall figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaitReport {
    /// The gait.
    pub gait: &'static str,
    /// Simulated time of the set-up before the first cycle, s.
    pub setup_s: f64,
    /// Per cycle.
    pub cycles: Vec<CycleReport>,
    /// The whole gait (all cycles).
    pub overall: CycleReport,
    /// Lowest plate origin seen during the gait, mm (negative would be through the ground).
    pub lowest_plate_mm: f64,
    /// The joints and leg turns the gait used.
    pub layout: Layout,
}

/// A sample of the run, every 0.1 s of physics (for plots and recordings).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The controller's clock (set-up waits included), s.
    pub t_s: f64,
    /// Centre of mass, m.
    pub com_m: [f64; 3],
    /// Heading, rad.
    pub heading_rad: f64,
    /// Tendon displacements (the motors' windings: FL, FR, RL, RR, body), m.
    pub tendons_m: [f64; 5],
    /// The feet (module 4's top plates), m.
    pub feet_m: [[f64; 3]; 4],
    /// Gap between front and rear body (the central body's length), m.
    pub central_gap_m: f64,
}

/// The SVJs on each heater channel, as (leg, module, joint); channel 0 also softens the
/// central body.
type Groups = [Vec<(usize, usize, usize)>; N_HEATERS];

/// The controller, its simulated motors and joint temperatures, and the robot. A clone runs
/// on from the same state.
#[derive(Clone)]
pub struct Runner {
    pub(crate) robot: Robot,
    controller: Controller,
    motors: [SimMotor; N_MOTORS],
    capstan_m: [f64; N_MOTORS],
    temperature_c: [f64; N_HEATERS],
    soft: [bool; N_HEATERS],
    groups: Groups,
    /// Each heater channel's power at full duty, W.
    full_power_w: [f64; N_HEATERS],
    pub(crate) heater_energy_j: f64,
    heater_mode: [HeaterMode; N_HEATERS],
    seq: u16,
    now: Instant,
    /// Samples every 0.1 s.
    pub samples: Vec<Sample>,
    lowest_z: f64,
    recording: bool,
}

impl std::fmt::Debug for Runner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runner").field("robot", &self.robot).field("now_us", &self.now.as_us()).finish_non_exhaustive()
    }
}

impl Runner {
    fn new(robot: Robot, groups: Groups) -> Result<Self> {
        let config = ControllerConfig::standard(Board::Emulated, [0, 0, 0]);
        let controller = Controller::new(config);
        let ambient = robot.file().svj.ambient_c;
        let mut r = Runner {
            capstan_m: config.motors.map(|m| f64::from(m.capstan_radius_m)),
            robot,
            controller,
            motors: [SimMotor::micro_gearmotor(); N_MOTORS],
            temperature_c: [ambient; N_HEATERS],
            soft: [false; N_HEATERS],
            groups,
            full_power_w: config.heaters.map(|h| f64::from(h.full_power_w())),
            heater_energy_j: 0.0,
            heater_mode: [HeaterMode::Off; N_HEATERS],
            seq: 0,
            now: Instant(0),
            samples: Vec::new(),
            lowest_z: f64::INFINITY,
            recording: false,
        };
        r.send(Command::Hello)?;
        r.send(Command::Arm)?;
        for c in 0..N_MOTORS as u8 {
            r.send(Command::ZeroHere { channel: c })?;
        }
        Ok(r)
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    fn send(&mut self, command: Command) -> Result<()> {
        self.seq = self.seq.wrapping_add(1);
        let reply = self.controller.handle(&Request { seq: self.seq, command }, self.now);
        reply.result.map(|_| ()).map_err(|e| RobotError::Controller(format!("{command:?} refused: {e:?}")))
    }

    fn heater(&mut self, channel: usize, mode: HeaterMode) -> Result<()> {
        self.heater_mode[channel] = mode;
        self.send(Command::Heater { channel: channel as u8, mode, lease_ms: LEASE_MS })
    }

    pub(crate) fn motor_move(&mut self, channel: usize, position_m: f64, speed_m_s: f64) -> Result<()> {
        self.send(Command::MotorMove {
            channel: channel as u8,
            position_m: position_m as f32,
            speed_m_s: speed_m_s as f32,
        })
    }

    pub(crate) fn winding_m(&self, channel: usize) -> f64 {
        (f64::from(self.motors[channel].angle_rad()) * self.capstan_m[channel]).max(0.0)
    }

    /// One control period; `physics` false holds the robot's world still (a set-up wait
    /// while nothing moves: only the controller, motors and temperatures advance).
    pub(crate) fn tick(&mut self, physics: bool) -> Result<()> {
        self.now = self.now.plus_us(10_000);
        // The host's side: the watchdog fed, every heater lease renewed.
        self.send(Command::Heartbeat)?;
        for c in 0..N_HEATERS {
            if self.heater_mode[c] != HeaterMode::Off {
                let mode = self.heater_mode[c];
                self.send(Command::Heater { channel: c as u8, mode, lease_ms: LEASE_MS })?;
            }
        }
        let inputs = reconf_control::Inputs {
            encoder_counts: core::array::from_fn(|i| self.motors[i].count()),
            temperatures_c: [None; N_HEATERS],
        };
        let out = self.controller.tick(self.now, &inputs);
        if let Some(f) = self.controller.fault() {
            return Err(RobotError::Controller(format!("fault latched: {f}")));
        }
        for (m, d) in self.motors.iter_mut().zip(out.motor_duty) {
            m.step(d, PERIOD_S as f32);
        }
        let th = self.robot.file().svj;
        for c in 0..N_HEATERS {
            let p = f64::from(out.heater_duty[c]) * self.full_power_w[c];
            // Every joint of a group has its own wire on the channel's driver: each takes `p`.
            let joints = self.groups[c].len() + usize::from(c == CENTRAL_HEATER) * CENTRAL_SVJS;
            self.heater_energy_j += p * PERIOD_S * joints as f64;
            let t = &mut self.temperature_c[c];
            *t += PERIOD_S / th.capacity_j_per_k * (p - th.loss_w_per_k * (*t - th.ambient_c));
            let soft = if *t >= th.soft_above_c {
                true
            } else if *t <= th.rigid_below_c {
                false
            } else {
                self.soft[c]
            };
            if soft != self.soft[c] {
                self.soft[c] = soft;
                for &(leg, module, joint) in &self.groups[c] {
                    self.robot.set_leg_svj(leg, module, joint, soft)?;
                }
                if c == CENTRAL_HEATER {
                    self.robot.set_central_soft(soft);
                }
            }
        }
        let legs = [0, 1, 2, 3].map(|i| self.winding_m(i));
        self.robot.set_commands(legs, self.winding_m(4))?;
        if physics {
            self.robot.step()?;
            if self.recording {
                self.lowest_z = self.lowest_z.min(self.robot.lowest_plate_z_m());
            }
            if self.robot.steps().is_multiple_of(10) {
                let (_, heading_rad) = self.robot.heading();
                let c = self.robot.centre_of_mass();
                self.samples.push(Sample {
                    t_s: self.now.as_us() as f64 * 1e-6,
                    com_m: [c.x, c.y, c.z],
                    heading_rad,
                    tendons_m: core::array::from_fn(|i| self.winding_m(i)),
                    feet_m: self.robot.feet_m(),
                    central_gap_m: self.robot.central().gap_m,
                });
            }
        }
        Ok(())
    }

    pub(crate) fn time_s(&self) -> f64 {
        self.now.as_us() as f64 * 1e-6
    }

    /// Ticks until `done` or the step's timeout.
    fn run_until(&mut self, what: &str, physics: bool, mut done: impl FnMut(&Runner) -> bool) -> Result<()> {
        let start = self.time_s();
        while !done(self) {
            if self.time_s() - start > STEP_TIMEOUT_S {
                return Err(invalid(format!("set-up step '{what}' did not finish within {STEP_TIMEOUT_S} s")));
            }
            self.tick(physics)?;
        }
        Ok(())
    }

    fn wait_s(&mut self, s: f64) -> Result<()> {
        let end = self.time_s() + s;
        self.run_until("wait", true, |r| r.time_s() >= end)
    }

    fn soften(&mut self, channel: usize) -> Result<()> {
        self.heater(channel, HeaterMode::Soften)?;
        // Nothing moves while a joint warms: the world waits.
        self.run_until("soften", false, |r| r.soft[channel])?;
        self.heater(channel, HeaterMode::Hold)
    }

    fn cool(&mut self, channel: usize) -> Result<()> {
        self.heater(channel, HeaterMode::Off)?;
        self.run_until("cool", false, |r| !r.soft[channel])
    }

    fn pull(&mut self, channels: &[usize], position_m: f64, speed_m_s: f64) -> Result<()> {
        for &c in channels {
            self.motor_move(c, position_m, speed_m_s)?;
        }
        let moving = channels.to_vec();
        let duration = position_m.abs() / speed_m_s + 0.5;
        self.wait_s(duration)?;
        let end = self.time_s() + SETTLE_MAX_S;
        self.run_until("settle", true, |r| {
            r.time_s() >= end
                || (r.robot.is_still(0.002) && moving.iter().all(|&c| r.controller.motors()[c].is_settled()))
        })
    }

    /// Steps until the robot is still, for at most [`SETTLE_MAX_S`].
    pub(crate) fn settle(&mut self) -> Result<()> {
        let end = self.time_s() + SETTLE_MAX_S;
        self.run_until("settle", true, |r| r.time_s() >= end || r.robot.is_still(0.002))
    }
}

/// Runs a gait on the simulated robot: builds the robot for its layout, sequences the
/// set-up, runs the controller's gait and reports each cycle.
pub fn run_gait(file: &RobotFile, run: &GaitRun) -> Result<(GaitReport, Runner)> {
    run_gait_observed(file, run, &mut |_, _| Ok(()))
}

/// What [`run_gait_observed`] shows its observer.
#[derive(Debug, Clone, Copy)]
pub enum Observation<'a> {
    /// A set-up step or a gait cycle has ended: its name and the controller's clock, s.
    Stage(&'a str, f64),
    /// One 0.1 s sample of the gait.
    Step(&'a Sample),
}

/// An observer of a run (drawing, recording); an error it returns stops the run.
pub type Observer<'a> = dyn FnMut(Observation<'_>, &Robot) -> Result<()> + 'a;

/// Builds the robot for `run`'s gait and sequences its set-up (stand, contract or bend,
/// zero the motors, soften the gait's joints, settle): the state a gait starts from.
pub(crate) fn prepare(file: &RobotFile, run: &GaitRun, observe: &mut Observer<'_>) -> Result<(Runner, Layout)> {
    if run.cycles == 0 {
        return Err(invalid("cycles must be at least 1"));
    }
    if !(run.speed_m_s.is_finite() && run.speed_m_s > 0.0 && run.speed_m_s <= 0.1) {
        return Err(invalid(format!("motor speed {} mm/s must be in (0, 100]", run.speed_m_s * 1e3)));
    }
    if !(run.displacement_m.is_finite() && run.displacement_m > 0.0 && run.displacement_m <= 0.05) {
        return Err(invalid(format!("displacement {} mm must be in (0, 50]", run.displacement_m * 1e3)));
    }
    if run.legs == 0 || run.legs & !reconf_protocol::legs::ALL != 0 {
        return Err(invalid(format!("leg mask {:#06b} must name one or more of the four legs", run.legs)));
    }
    let pulls_body = reconf_control::sequencer::pulls_body(run.gait);
    let body_ok = if pulls_body { run.body_displacement_m > 0.0 } else { run.body_displacement_m >= 0.0 };
    if !(run.body_displacement_m.is_finite() && body_ok && run.body_displacement_m <= 0.06) {
        return Err(invalid(format!(
            "body displacement {} mm must be in (0, 60] for inching and in [0, 60] otherwise",
            run.body_displacement_m * 1e3
        )));
    }
    let settings = GaitSettings {
        walk_displacement_m: if run.gait == Gait::Walk {
            run.displacement_m
        } else {
            default_displacement_m(Gait::Walk)
        },
        crawl_displacement_m: if run.gait == Gait::Crawl {
            run.displacement_m
        } else {
            default_displacement_m(Gait::Crawl)
        },
    };
    let layout = Layout::new(file, &settings)?;
    let robot = Robot::new(file.clone(), layout.leg_yaw_rad)?;
    let mut groups: Groups = Default::default();
    let all_legs = 0..4;
    let actuated = |leg: usize| run.legs & (1 << leg) != 0;
    match run.gait {
        Gait::Walk => {
            for leg in all_legs {
                for j in 0..3 {
                    groups[SETUP_HEATER].push((leg, 0, j));
                }
                if actuated(leg) {
                    groups[GAIT_HEATER].push((leg, 1, layout.walk_joint[leg]));
                }
            }
        }
        Gait::Crawl | Gait::Inch => {
            for leg in all_legs {
                for &j in &layout.bend_pair {
                    groups[SETUP_HEATER].push((leg, 0, j));
                }
                if !actuated(leg) {
                    continue;
                }
                if run.gait == Gait::Crawl {
                    for &j in &layout.crawl_pair[leg] {
                        groups[GAIT_HEATER].push((leg, 1, j));
                    }
                } else {
                    for j in 0..3 {
                        groups[GAIT_HEATER].push((leg, 3, j));
                    }
                }
            }
        }
    }
    let mut r = Runner::new(robot, groups)?;
    let legs = [0, 1, 2, 3];
    // Stand and settle on straight legs.
    r.wait_s(1.0)?;
    r.settle()?;
    observe(Observation::Stage("stand", r.time_s()), &r.robot)?;
    match run.gait {
        Gait::Walk => {
            // Collapse the central body, then module 1 of every leg, each left rigid.
            let contract = file.central.walk_contract_mm * 1e-3;
            if contract > 0.0 {
                r.soften(CENTRAL_HEATER)?;
                r.pull(&[4], contract, 0.01)?;
                r.cool(CENTRAL_HEATER)?;
                observe(Observation::Stage("central body contracted", r.time_s()), &r.robot)?;
            }
            r.soften(SETUP_HEATER)?;
            r.wait_s(0.5)?;
            observe(Observation::Stage("module 1 soft", r.time_s()), &r.robot)?;
            r.pull(&legs, file.legs.walk_collapse_mm * 1e-3, 0.01)?;
            r.cool(SETUP_HEATER)?;
            observe(Observation::Stage("module 1 collapsed", r.time_s()), &r.robot)?;
        }
        Gait::Crawl | Gait::Inch => {
            r.soften(SETUP_HEATER)?;
            r.pull(&legs, layout.bend_displacement_m, 0.005)?;
            r.cool(SETUP_HEATER)?;
            observe(Observation::Stage("module 1 bent", r.time_s()), &r.robot)?;
            if run.gait == Gait::Inch {
                r.soften(CENTRAL_HEATER)?;
            }
        }
    }
    // The motors' present windings become their zero: the gait pulls from there.
    // (Each motor then holds there: a stopped gearmotor would unwind under the tendon.)
    for c in 0..N_MOTORS {
        r.send(Command::ZeroHere { channel: c as u8 })?;
        r.motor_move(c, 0.0, 0.01)?;
    }
    r.soften(GAIT_HEATER)?;
    r.settle()?;
    observe(Observation::Stage("gait joints soft", r.time_s()), &r.robot)?;
    if run.gait == Gait::Inch {
        // The thesis sets the prepared robot between the walls: collapse module 4 of every
        // leg, place the walls along the robot, release, and the legs' return presses them.
        r.pull(&legs, run.displacement_m, 0.01)?;
        r.robot.place_walls()?;
        r.pull(&legs, 0.0, 0.01)?;
        observe(Observation::Stage("between the walls", r.time_s()), &r.robot)?;
    }
    Ok((r, layout))
}

/// [`run_gait`], showing `observe` each set-up step and cycle as it ends and every 0.1 s
/// sample of the gait.
pub fn run_gait_observed(file: &RobotFile, run: &GaitRun, observe: &mut Observer<'_>) -> Result<(GaitReport, Runner)> {
    let (mut r, layout) = prepare(file, run, observe)?;
    let setup_s = r.time_s();
    r.send(Command::Gait(reconf_protocol::GaitParams {
        gait: run.gait,
        cycles: run.cycles,
        displacement_m: run.displacement_m as f32,
        body_displacement_m: run.body_displacement_m as f32,
        speed_m_s: run.speed_m_s as f32,
        legs: run.legs,
    }))?;
    r.recording = true;
    r.samples.clear();
    let cycle_s = f64::from(reconf_control::sequencer::cycle_s(run.gait));
    let mut cycles = Vec::with_capacity(usize::from(run.cycles));
    let start = Snapshot::take(&r);
    let mut last = start;
    for k in 0..run.cycles {
        let end = setup_s + f64::from(k + 1) * cycle_s;
        while r.time_s() < end - 1e-9 {
            let seen = r.samples.len();
            r.tick(true)?;
            if let Some(sample) = r.samples.get(seen) {
                observe(Observation::Step(sample), &r.robot)?;
            }
        }
        let now = Snapshot::take(&r);
        observe(Observation::Stage(&format!("cycle {}", k + 1), r.time_s()), &r.robot)?;
        cycles.push(now.since(&last, &start));
        last = now;
    }
    let overall = last.since(&start, &start);
    let gait = match run.gait {
        Gait::Walk => "walk",
        Gait::Crawl => "crawl",
        Gait::Inch => "inch",
    };
    let report = GaitReport { gait, setup_s, cycles, overall, lowest_plate_mm: r.lowest_z * 1e3, layout };
    Ok((report, r))
}

/// The figures a report is the difference of.
#[derive(Debug, Clone, Copy)]
struct Snapshot {
    t: f64,
    com: nalgebra::Vector3<f64>,
    heading: f64,
    motor_j: f64,
    heater_j: f64,
}

impl Snapshot {
    fn take(r: &Runner) -> Self {
        let (_, heading) = r.robot.heading();
        Snapshot {
            t: r.time_s(),
            com: r.robot.centre_of_mass(),
            heading,
            motor_j: r.robot.motor_work_j(),
            heater_j: r.heater_energy_j,
        }
    }

    /// This snapshot since `from`, along the heading at `start`.
    fn since(&self, from: &Snapshot, start: &Snapshot) -> CycleReport {
        let (s, c) = start.heading.sin_cos();
        let d = self.com - from.com;
        let forward = d.x * c + d.y * s;
        let lateral = -d.x * s + d.y * c;
        let dt = (self.t - from.t).max(1e-9);
        let turn = crate::robot::heading_change_rad(from.heading, self.heading);
        CycleReport {
            distance_mm: forward * 1e3,
            speed_mm_s: forward * 1e3 / dt,
            cycle_s: dt,
            lateral_drift_mm: lateral * 1e3,
            heading_change_deg: rad_to_deg(turn),
            motor_energy_j: self.motor_j - from.motor_j,
            heater_energy_j: self.heater_j - from.heater_j,
        }
    }
}
