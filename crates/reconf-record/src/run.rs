//! Recording a stack run: the physics simulation (`reconf-cli simulate`) or an environment
//! (the Python wrappers), one message set per control step.
//!
//! Topics (log time: the run's simulation clock from 0; publish time: the wall clock):
//! `/tf` (`foxglove.FrameTransform`), `/scene` (`foxglove.SceneUpdate`), `/log`
//! (`foxglove.Log`), `/tendons`, `/modules`, `/end_effector`, `/energy`, and for the physics
//! model `/contacts`; environments add `/env/episode` and `/env/step`. Lengths on the reconf
//! topics are millimetres (as every reconf interface), on the Foxglove topics metres (as the
//! viewer expects).

use std::collections::BTreeMap;
use std::path::Path;

use reconf_envs::EnvView;
use reconf_origami::ModuleGeometry;
use reconf_sim::{Routing, Sim};
use reconf_units::M_PER_MM;
use serde::Serialize;

use crate::foxglove::{self, Level, Log};
use crate::scene::{StackScene, StaticScene};
use crate::writer::{ChannelId, Recorder, RecorderOptions, RecordingSummary, Schema, seconds_to_ns};
use crate::{Result, schemas};

/// What the recording says about itself (written once as metadata and attachments).
#[derive(Debug, Clone, Default)]
pub struct RunInfo {
    /// What made the run, e.g. `reconf-cli simulate`.
    pub source: String,
    /// Metadata entries (`reconf.run`).
    pub metadata: BTreeMap<String, String>,
    /// The stack file, if the run read one: its name and bytes (attached as `text/x-toml`).
    pub stack_file: Option<(String, Vec<u8>)>,
}

#[derive(Debug, Clone, Copy)]
struct Channels {
    tf: ChannelId,
    scene: ChannelId,
    log: ChannelId,
    tendons: ChannelId,
    modules: ChannelId,
    end_effector: ChannelId,
    energy: ChannelId,
    contacts: Option<ChannelId>,
    episode: Option<ChannelId>,
    step: Option<ChannelId>,
}

#[derive(Serialize)]
struct TendonsMsg<'a> {
    t_s: f64,
    command_mm: &'a [f64],
    displacement_mm: &'a [f64],
    length_mm: &'a [f64],
    tension_n: &'a [f64],
}

#[derive(Serialize)]
struct ModulesMsg<'a> {
    t_s: f64,
    diagonal_mm: &'a [f64],
    svj_angle_rad: &'a [f64],
    energy_j: &'a [f64],
}

#[derive(Serialize)]
struct EndEffectorMsg {
    t_s: f64,
    x_mm: f64,
    y_mm: f64,
    z_mm: f64,
    speed_mm_s: f64,
}

#[derive(Serialize)]
struct EnergyMsg {
    t_s: f64,
    elastic_j: f64,
    kinetic_j: f64,
}

#[derive(Serialize)]
struct ContactsMsg {
    t_s: f64,
    count: usize,
    link_drift_mm: f64,
}

#[derive(Serialize)]
struct EpisodeMsg<'a> {
    t_s: f64,
    episode: u64,
    stiffness_nm_per_rad: &'a [f64],
    goal_mm: [f64; 3],
}

/// One environment step, as the environment reported it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EnvStepRecord<'a> {
    /// The action, in [-1, 1] per tendon.
    pub action: &'a [f64],
    /// The reward.
    pub reward: f64,
    /// The reward terms by name.
    #[serde(serialize_with = "terms_map")]
    pub terms: (&'a [&'a str], &'a [f64]),
    /// Ended in the task.
    pub terminated: bool,
    /// Cut (step limit or model failure).
    pub truncated: bool,
    /// The success test held.
    pub success: bool,
    /// End effector to goal, mm.
    pub distance_mm: f64,
    /// What collided.
    pub contact: Option<&'a str>,
    /// Why the model failed.
    pub error: Option<&'a str>,
}

fn terms_map<S: serde::Serializer>(terms: &(&[&str], &[f64]), s: S) -> std::result::Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut m = s.serialize_map(Some(terms.0.len()))?;
    for (k, v) in terms.0.iter().zip(terms.1) {
        m.serialize_entry(k, v)?;
    }
    m.end()
}

#[derive(Serialize)]
struct EnvStepMsg<'a> {
    t_s: f64,
    episode: u64,
    step: usize,
    #[serde(flatten)]
    record: &'a EnvStepRecord<'a>,
}

/// Records a stack run.
#[derive(Debug)]
pub struct RunRecorder {
    rec: Recorder,
    scene: StackScene,
    ch: Channels,
    central: bool,
    /// Scratch buffers reused every step.
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    /// Environment runs: episodes so far, and the clock offset of the current one (episodes
    /// follow each other on one time axis).
    episode: u64,
    offset_s: f64,
    last_t_s: f64,
    static_written: bool,
}

impl RunRecorder {
    /// A recording of a stack of `modules` (three zigzag tendons, or the central tendon).
    /// `env` adds the environment topics.
    pub fn create(
        path: impl AsRef<Path>,
        options: RecorderOptions,
        modules: &[ModuleGeometry],
        central: bool,
        env: bool,
        info: &RunInfo,
    ) -> Result<Self> {
        let mut rec = Recorder::create(path, options)?;
        let json = |rec: &mut Recorder, topic: &str, s: Schema| rec.channel(topic, s);
        let ch = Channels {
            tf: json(&mut rec, "/tf", foxglove::FRAME_TRANSFORM)?,
            scene: json(&mut rec, "/scene", foxglove::SCENE_UPDATE)?,
            log: json(&mut rec, "/log", foxglove::LOG)?,
            tendons: json(&mut rec, "/tendons", schemas::TENDONS)?,
            modules: json(&mut rec, "/modules", schemas::MODULES)?,
            end_effector: json(&mut rec, "/end_effector", schemas::END_EFFECTOR)?,
            energy: json(&mut rec, "/energy", schemas::ENERGY)?,
            contacts: if env { None } else { Some(json(&mut rec, "/contacts", schemas::CONTACTS)?) },
            episode: if env { Some(json(&mut rec, "/env/episode", schemas::EPISODE)?) } else { None },
            step: if env { Some(json(&mut rec, "/env/step", schemas::ENV_STEP)?) } else { None },
        };
        let mut meta = info.metadata.clone();
        meta.insert("source".into(), info.source.clone());
        meta.insert("modules".into(), modules.len().to_string());
        meta.insert("tendons".into(), if central { "central" } else { "three" }.into());
        meta.insert("log_time".into(), "simulation clock from 0 at the start, ns".into());
        meta.insert("publish_time".into(), "wall clock (Unix epoch), ns".into());
        meta.insert("units".into(), "reconf topics: mm, rad, N, J, N·m/rad; foxglove topics: m".into());
        rec.metadata("reconf.run", meta)?;
        let geometry: BTreeMap<String, String> = modules
            .iter()
            .enumerate()
            .flat_map(|(k, g)| {
                let mm = |v: &[f64]| v.iter().map(|x| format!("{:.4}", x / M_PER_MM)).collect::<Vec<_>>().join(",");
                [
                    (format!("module{}.chirality", k + 1), format!("{:?}", g.chirality()).to_lowercase()),
                    (format!("module{}.vertical_mm", k + 1), mm(g.vertical_lengths())),
                    (format!("module{}.diagonal_rest_mm", k + 1), mm(g.diagonal_rest_lengths())),
                    (format!("module{}.plate_offset_mm", k + 1), format!("{:.4}", g.plate_offset() / M_PER_MM)),
                    (
                        format!("module{}.plate_circumradius_mm", k + 1),
                        format!("{:.4}", g.plate_circumradius() / M_PER_MM),
                    ),
                    (format!("module{}.tube_stiffness_nm_per_rad", k + 1), format!("{}", g.tube_stiffness())),
                ]
            })
            .collect();
        rec.metadata("reconf.stack", geometry)?;
        if let Some((name, bytes)) = &info.stack_file {
            rec.attach(name, "text/x-toml", 0, bytes)?;
        }
        // The header, schemas and geometry reach the file at once: a run killed in its first
        // second still leaves a recoverable file.
        rec.flush()?;
        let n = modules.len();
        Ok(Self {
            rec,
            scene: StackScene::new(modules, central),
            ch,
            central,
            a: Vec::with_capacity(3 * n),
            b: Vec::with_capacity(3 * n),
            c: Vec::with_capacity(3 * n),
            d: Vec::with_capacity(3 * n),
            episode: 0,
            offset_s: 0.0,
            last_t_s: 0.0,
            static_written: false,
        })
    }

    /// The underlying recorder.
    pub fn recorder(&mut self) -> &mut Recorder {
        &mut self.rec
    }

    /// Draws the static part of the scene (plates, obstacles, ground, payload, goal) at
    /// `t_s`; again whenever it changes (a new goal).
    pub fn write_static(&mut self, t_s: f64, scene: &StaticScene<'_>) -> Result<()> {
        let t = seconds_to_ns(t_s);
        let update = self.scene.static_update(t, scene);
        self.rec.write(self.ch.scene, t, &update)?;
        self.static_written = true;
        Ok(())
    }

    /// A `foxglove.Log` line at `t_s`.
    pub fn log(&mut self, t_s: f64, level: Level, name: &str, message: &str) -> Result<()> {
        let t = seconds_to_ns(t_s);
        self.rec.write(self.ch.log, t, &Log::new(t, level, name, message))
    }

    /// A `foxglove.Log` line at an environment time (shifted onto the recording's axis).
    pub fn log_episode(&mut self, t_s: f64, level: Level, name: &str, message: &str) -> Result<()> {
        self.log(t_s + self.offset_s, level, name, message)
    }

    fn write_common(
        &mut self,
        t_s: f64,
        shapes: &[reconf_origami::ModuleShape],
        ee_mm: [f64; 3],
        speed: f64,
    ) -> Result<()> {
        let t = seconds_to_ns(t_s);
        let update = self.scene.update(t, shapes);
        self.rec.write(self.ch.scene, t, update)?;
        let ee = EndEffectorMsg { t_s, x_mm: ee_mm[0], y_mm: ee_mm[1], z_mm: ee_mm[2], speed_mm_s: speed };
        self.rec.write(self.ch.end_effector, t, &ee)
    }

    fn write_transforms(&mut self, t_s: f64) -> Result<()> {
        let t = seconds_to_ns(t_s);
        let Self { rec, scene, ch, .. } = self;
        for tf in scene.transforms(t) {
            rec.write(ch.tf, t, &tf)?;
        }
        Ok(())
    }

    /// One step of the physics simulation (call after each control step, and once before
    /// the first).
    pub fn record_sim(&mut self, sim: &Sim) -> Result<()> {
        let s = sim.state();
        let config = sim.config();
        let t_s = s.time_s;
        if !self.static_written {
            let scene = StaticScene {
                obstacles: &config.obstacles,
                ground: config.ground,
                payload: config.payload,
                goal_m: None,
            };
            self.write_static(t_s, &scene)?;
        }
        let ee_mm = [0, 1, 2].map(|k| s.end_effector_m[k] / M_PER_MM);
        self.write_common(t_s, &s.shapes, ee_mm, s.end_effector_velocity_m_s.norm() / M_PER_MM)?;
        self.scene.set_poses(s.modules.iter().map(|m| m.pose));
        self.write_transforms(t_s)?;
        let t = seconds_to_ns(t_s);
        let displacement = sim.displacement_m();
        let count = if config.routing == Routing::Central { 1 } else { 3 };
        let lengths =
            if config.routing == Routing::Central { [s.central_length_m, 0.0, 0.0] } else { s.tendon_lengths_m };
        let msg = TendonsMsg {
            t_s,
            command_mm: &s.command_m.map(|v| v / M_PER_MM)[..count],
            displacement_mm: &displacement.map(|v| v / M_PER_MM)[..count],
            length_mm: &lengths.map(|v| v / M_PER_MM)[..count],
            tension_n: &s.tensions_n[..count],
        };
        self.rec.write(self.ch.tendons, t, &msg)?;
        self.fill_modules(s.modules.iter().map(|m| (m.diagonals_m, m.svj_angles_rad, m.energy_j)));
        let msg = ModulesMsg { t_s, diagonal_mm: &self.a, svj_angle_rad: &self.b, energy_j: &self.c };
        self.rec.write(self.ch.modules, t, &msg)?;
        self.rec.write(self.ch.energy, t, &EnergyMsg { t_s, elastic_j: s.energy_j, kinetic_j: s.kinetic_j })?;
        if let Some(c) = self.ch.contacts {
            self.rec.write(c, t, &ContactsMsg { t_s, count: s.contacts, link_drift_mm: s.link_drift_m / M_PER_MM })?;
        }
        Ok(())
    }

    fn fill_modules(&mut self, modules: impl Iterator<Item = ([f64; 3], [f64; 3], f64)>) {
        self.a.clear();
        self.b.clear();
        self.c.clear();
        for (diag, svj, e) in modules {
            self.a.extend(diag.map(|v| v / M_PER_MM));
            self.b.extend(svj);
            self.c.push(e);
        }
    }

    /// The start of an environment episode (after `reset`): its design and goal, redrawn.
    pub fn record_env_reset(&mut self, view: &EnvView<'_>, stiffness: &[f64], goal_radius_m: f64) -> Result<()> {
        if self.episode > 0 {
            // The next episode starts one control period after the last step.
            self.offset_s = self.last_t_s + 0.1 - view.time_s;
        } else {
            self.offset_s = -view.time_s;
        }
        self.episode += 1;
        let t_s = view.time_s + self.offset_s;
        let scene = StaticScene {
            obstacles: view.obstacles,
            ground: view.base_plane,
            payload: view.payload,
            goal_m: Some((view.goal_m, goal_radius_m.max(0.001))),
        };
        self.write_static(t_s, &scene)?;
        if let Some(c) = self.ch.episode {
            let msg = EpisodeMsg {
                t_s,
                episode: self.episode,
                stiffness_nm_per_rad: stiffness,
                goal_mm: view.goal_m.map(|v| v / M_PER_MM),
            };
            self.rec.write(c, seconds_to_ns(t_s), &msg)?;
        }
        self.record_env_state(view, None)
    }

    /// One environment step (after `step`).
    pub fn record_env_step(&mut self, view: &EnvView<'_>, step: &EnvStepRecord<'_>) -> Result<()> {
        self.record_env_state(view, Some(step))
    }

    fn record_env_state(&mut self, view: &EnvView<'_>, step: Option<&EnvStepRecord<'_>>) -> Result<()> {
        let t_s = view.time_s + self.offset_s;
        let dt = t_s - self.last_t_s;
        let ee_mm = view.end_effector_m.map(|v| v / M_PER_MM);
        let speed = match step {
            Some(_) if dt > 0.0 => {
                let prev = self.scene_end_effector_mm();
                (0..3).map(|i| (ee_mm[i] - prev[i]).powi(2)).sum::<f64>().sqrt() / dt
            }
            _ => 0.0,
        };
        self.last_t_s = t_s;
        self.write_common(t_s, view.shapes, ee_mm, speed)?;
        self.write_transforms(t_s)?;
        let t = seconds_to_ns(t_s);
        let count = if self.central { 1 } else { 3 };
        self.d.clear();
        self.d.extend(view.tendon_m.iter().take(count).map(|v| v / M_PER_MM));
        let msg = TendonsMsg {
            t_s,
            command_mm: &self.d,
            displacement_mm: &self.d,
            length_mm: &[],
            tension_n: &view.tensions_n[..count],
        };
        self.rec.write(self.ch.tendons, t, &msg)?;
        let geometry = view.modules;
        self.fill_modules(view.shapes.iter().zip(geometry).map(|(s, g)| {
            let svj = [0, 1, 2].map(|i| g.svj_bend_angle(i, s.diagonals[i]));
            (s.diagonals, svj, f64::NAN)
        }));
        self.c.clear();
        let msg = ModulesMsg { t_s, diagonal_mm: &self.a, svj_angle_rad: &self.b, energy_j: &self.c };
        self.rec.write(self.ch.modules, t, &msg)?;
        self.rec.write(self.ch.energy, t, &EnergyMsg { t_s, elastic_j: view.energy_j, kinetic_j: 0.0 })?;
        if let (Some(c), Some(step)) = (self.ch.step, step) {
            let msg = EnvStepMsg { t_s, episode: self.episode, step: view.step, record: step };
            self.rec.write(c, t, &msg)?;
        }
        Ok(())
    }

    fn scene_end_effector_mm(&self) -> [f64; 3] {
        self.scene.end_effector().map(|v| v / M_PER_MM)
    }

    /// Writes the summary and the index and closes the file.
    pub fn finish(self) -> Result<RecordingSummary> {
        self.rec.finish()
    }
}
