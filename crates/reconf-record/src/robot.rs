//! Recording a quadruped run (`reconf-cli simulate-robot --record`).
//!
//! Topics (log time: the controller's clock, set-up first; publish time: the wall clock):
//! `/tf` (`world -> front_body, rear_body, <leg>_base`, and each leg's `<leg>_module<k>`),
//! `/scene` (the ground, the walls and the bodies once; each leg's plates locked to their
//! frames; links and the central tendons redrawn every sample), `/log` (each set-up step
//! and cycle as it ends) and `/robot` (centre of mass, heading, body gap, motor windings and
//! feet in mm, every 0.1 s of the gait). Foxglove topics in metres, as the viewer expects.

use std::collections::BTreeMap;
use std::path::Path;

use rapier3d_f64::prelude::RigidBodyHandle;
use reconf_origami::Pose;
use reconf_robot::Robot;
use reconf_robot::gait::Sample;
use reconf_robot::robot::LEG_NAMES;
use reconf_sim::chain::npose;
use serde::Serialize;

use crate::foxglove::{
    self, Color, CubePrimitive, FrameTransform, Level, Log, Pose as FPose, Quaternion, SceneEntity, SceneUpdate, Time,
    Vector3,
};
use crate::scene::StackScene;
use crate::writer::{ChannelId, Recorder, RecorderOptions, RecordingSummary, seconds_to_ns};
use crate::{Result, schemas};

/// The root frame of a robot recording.
pub const WORLD_FRAME: &str = "world";
const BODY: Color = Color::rgba(0.3, 0.3, 0.35, 1.0);
const GROUND: Color = Color::rgba(0.8, 0.8, 0.8, 0.35);
const WALL: Color = Color::rgba(0.55, 0.55, 0.6, 0.4);

#[derive(Serialize)]
struct RobotMsg {
    t_s: f64,
    com_mm: [f64; 3],
    heading_deg: f64,
    central_gap_mm: f64,
    tendons_mm: [f64; 5],
    feet_mm: [[f64; 3]; 4],
}

/// Writes a quadruped run.
#[derive(Debug)]
pub struct RobotRecorder {
    rec: Recorder,
    tf: ChannelId,
    scene: ChannelId,
    log: ChannelId,
    robot: ChannelId,
    legs: Vec<StackScene>,
    /// Each leg's root frame, `<leg>_base`.
    leg_frames: [String; 4],
    static_written: bool,
}

fn cube(position: [f64; 3], size: [f64; 3], color: Color) -> CubePrimitive {
    CubePrimitive {
        pose: FPose { position: Vector3::from_array(position), orientation: Quaternion::IDENTITY },
        size: Vector3::from_array(size),
        color,
    }
}

impl RobotRecorder {
    /// A recording of `robot`'s run; `metadata` goes into `reconf.run`, the robot file (TOML)
    /// is attached as `robot.toml`.
    pub fn create(
        path: impl AsRef<Path>,
        options: RecorderOptions,
        robot: &Robot,
        mut metadata: BTreeMap<String, String>,
    ) -> Result<Self> {
        let mut rec = Recorder::create(path, options)?;
        let tf = rec.channel("/tf", foxglove::FRAME_TRANSFORM)?;
        let scene = rec.channel("/scene", foxglove::SCENE_UPDATE)?;
        let log = rec.channel("/log", foxglove::LOG)?;
        let channel = rec.channel("/robot", schemas::ROBOT)?;
        metadata.entry("source".into()).or_insert_with(|| "reconf-cli simulate-robot".into());
        metadata.insert("log_time".into(), "the controller's clock from power-up (set-up first), ns".into());
        metadata.insert("publish_time".into(), "wall clock (Unix epoch), ns".into());
        metadata.insert("units".into(), "/robot: mm, deg; foxglove topics: m".into());
        rec.metadata("reconf.run", metadata)?;
        rec.attach("robot.toml", "text/x-toml", 0, robot.file().to_toml().as_bytes())?;
        rec.flush()?;
        let legs = robot
            .legs()
            .iter()
            .zip(LEG_NAMES)
            .map(|(c, name)| {
                StackScene::with_frames(&c.spec().modules, true, &format!("{name}_base"), &format!("{name}_"))
            })
            .collect();
        let leg_frames = LEG_NAMES.map(|name| format!("{name}_base"));
        Ok(Self { rec, tf, scene, log, robot: channel, legs, leg_frames, static_written: false })
    }

    /// A `foxglove.Log` line at `t_s`.
    pub fn log(&mut self, t_s: f64, level: Level, name: &str, message: &str) -> Result<()> {
        let t = seconds_to_ns(t_s);
        self.rec.write(self.log, t, &Log::new(t, level, name, message))
    }

    fn write_static(&mut self, t: u64, robot: &Robot) -> Result<()> {
        let mut update = SceneUpdate { deletions: Vec::new(), entities: Vec::new() };
        let mut ground = SceneEntity::new(Time::from_ns(t), WORLD_FRAME, "ground", false);
        ground.cubes.push(cube([0.0, 0.0, -0.0005], [2.0, 2.0, 0.001], GROUND));
        update.entities.push(ground);
        if let Some(w) = robot.walls() {
            let n = w.left();
            let half = 0.5 * w.gap_m + 0.005;
            let turn = Quaternion { x: 0.0, y: 0.0, z: (0.5 * w.heading_rad).sin(), w: (0.5 * w.heading_rad).cos() };
            for (side, name) in [(1.0, "left_wall"), (-1.0, "right_wall")] {
                let mut e = SceneEntity::new(Time::from_ns(t), WORLD_FRAME, name, false);
                let at = [w.centre_m[0] + side * half * n[0], w.centre_m[1] + side * half * n[1], 0.1];
                let mut wall = cube(at, [2.0, 0.01, 0.2], WALL);
                wall.pose.orientation = turn;
                e.cubes.push(wall);
                update.entities.push(e);
            }
        }
        let b = &robot.file().body;
        let size = [1e-3 * b.length_mm, 1e-3 * b.width_mm, 1e-3 * b.height_mm];
        for name in ["front_body", "rear_body"] {
            let mut e = SceneEntity::new(Time::from_ns(t), name, name, true);
            e.cubes.push(cube([0.0; 3], size, BODY));
            update.entities.push(e);
        }
        for leg in &self.legs {
            let none = crate::scene::StaticScene { obstacles: &[], ground: false, payload: None, goal_m: None };
            update.entities.extend(leg.static_update(t, &none).entities);
        }
        self.rec.write(self.scene, t, &update)?;
        self.static_written = true;
        Ok(())
    }

    /// One sample of the gait: frames, the legs' links and tendons, and `/robot`.
    pub fn record(&mut self, robot: &Robot, sample: &Sample) -> Result<()> {
        let t = seconds_to_ns(sample.t_s);
        if !self.static_written {
            self.write_static(t, robot)?;
        }
        let world = robot.world();
        let pose_of = |h: RigidBodyHandle| world.bodies.get(h).map(|b| npose(b.position()));
        let (front, rear) = robot.bodies();
        let mut frames: [(&str, Option<Pose>); 6] = [
            ("front_body", pose_of(front)),
            ("rear_body", pose_of(rear)),
            (&self.leg_frames[0], None),
            (&self.leg_frames[1], None),
            (&self.leg_frames[2], None),
            (&self.leg_frames[3], None),
        ];
        for (k, (chain, scene)) in robot.legs().iter().zip(&mut self.legs).enumerate() {
            let (parent, mount) = chain.mount();
            let Some(base) = world.bodies.get(parent).map(|b| npose(&(*b.position() * mount))) else { continue };
            let state = chain.state();
            self.rec.write(self.scene, t, scene.update(t, &state.shapes))?;
            let inverse = base.inverse();
            scene.set_poses(state.modules.iter().map(|m| inverse.compose(&m.pose)));
            for f in scene.transforms(t) {
                self.rec.write(self.tf, t, &f)?;
            }
            frames[2 + k].1 = Some(base);
        }
        for (child, p) in frames {
            let Some(p) = p else { continue };
            let f = FrameTransform {
                timestamp: Time::from_ns(t),
                parent_frame_id: WORLD_FRAME,
                child_frame_id: child,
                translation: Vector3::of(&p.translation),
                rotation: Quaternion::of(&p.rotation),
            };
            self.rec.write(self.tf, t, &f)?;
        }
        let mm = |v: [f64; 3]| v.map(|x| x * 1e3);
        let msg = RobotMsg {
            t_s: sample.t_s,
            com_mm: mm(sample.com_m),
            heading_deg: sample.heading_rad.to_degrees(),
            central_gap_mm: sample.central_gap_m * 1e3,
            tendons_mm: sample.tendons_m.map(|x| x * 1e3),
            feet_mm: sample.feet_m.map(mm),
        };
        self.rec.write(self.robot, t, &msg)
    }

    /// Writes the summary and index.
    pub fn finish(self) -> Result<RecordingSummary> {
        self.rec.finish()
    }
}
