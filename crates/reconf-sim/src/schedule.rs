//! Tendon command schedules and the observed run loop.
//!
//! A [`Schedule`] gives the command of every control step: a [`Script`] of rows, each held
//! until the next; a seeded [`RandomWalk`] (the thesis's action: each displacement moves by a
//! uniform step in [-1, 1] mm, clipped to the reachable range); or a [`Ramp`] to held
//! displacements at 1 mm per control step. [`run_observed`] steps a [`Sim`] under a schedule
//! and shows an observer the state after every control step; the observer (drawing,
//! recording, a Ctrl-C check) may stop the run.
//!
//! | quantity | unit |
//! |---|---|
//! | command (tendon displacement: pull, 0 = rest length) | m (a script's columns are mm) |
//! | time | s |

use std::ops::ControlFlow;

use reconf_units::{M_PER_MM, m_to_mm, mm_to_m};

use crate::config::{PHYSICS_DT_S, STEPS_PER_CONTROL};
use crate::error::{Result, invalid};
use crate::sim::Sim;

/// The largest change of a displacement in one control step of a [`RandomWalk`] or a
/// [`Ramp`], m (1 mm).
pub const MAX_STEP_M: f64 = M_PER_MM;

/// One control step, s.
const CONTROL_DT_S: f64 = PHYSICS_DT_S * STEPS_PER_CONTROL as f64;

/// How far a command may lie past its limit and still be accepted, m (rounding of the
/// limit and of a millimetre input).
const LIMIT_TOLERANCE_M: f64 = 1e-12;

/// One row of a [`Script`]: the command from `t_s` on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptRow {
    /// When the row starts, s.
    pub t_s: f64,
    /// Commanded displacements, m.
    pub command_m: [f64; 3],
    /// The row's line in the script text, from 1 (for messages).
    pub line: usize,
}

/// A command script: rows of times and displacements, each held until the next.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    rows: Vec<ScriptRow>,
}

impl Script {
    /// The columns of a script (and its optional header line).
    pub const HEADER: &'static str = "t_s,d1_mm,d2_mm,d3_mm";

    /// Parses CSV text `t_s,d1_mm,d2_mm,d3_mm` (displacements in mm): an optional header
    /// on the first line, blank lines and `#` comments skipped, times that never decrease,
    /// at least one row. Errors name the line.
    pub fn parse(text: &str) -> Result<Script> {
        let mut rows: Vec<ScriptRow> = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let (line, number) = (line.trim(), n + 1);
            if line.is_empty() || line.starts_with('#') || (n == 0 && line.starts_with("t_s")) {
                continue;
            }
            let values: Vec<f64> = line
                .split(',')
                .map(|cell| cell.trim().parse::<f64>())
                .collect::<std::result::Result<_, _>>()
                .map_err(|e| invalid(format!("script line {number}: {e} (expected {})", Self::HEADER)))?;
            let [t_s, d1_mm, d2_mm, d3_mm] = values[..] else {
                return Err(invalid(format!("script line {number}: expected 4 numbers {}", Self::HEADER)));
            };
            if !values.iter().all(|v| v.is_finite()) {
                return Err(invalid(format!("script line {number}: expected 4 finite numbers {}", Self::HEADER)));
            }
            if let Some(previous) = rows.last()
                && t_s < previous.t_s
            {
                return Err(invalid(format!(
                    "script line {number}: t_s = {t_s} s is before the previous row's {} s (times must not decrease)",
                    previous.t_s
                )));
            }
            rows.push(ScriptRow { t_s, command_m: [d1_mm, d2_mm, d3_mm].map(mm_to_m), line: number });
        }
        if rows.is_empty() {
            return Err(invalid("script: no command rows"));
        }
        Ok(Script { rows })
    }

    /// The rows, in time order.
    pub fn rows(&self) -> &[ScriptRow] {
        &self.rows
    }

    /// The command at `t_s`: that of the last row that has started (1e-9 s of rounding
    /// allowed), `None` before the first.
    pub fn command_at(&self, t_s: f64) -> Option<[f64; 3]> {
        self.rows.iter().rev().find(|row| row.t_s <= t_s + 1e-9).map(|row| row.command_m)
    }
}

/// A reproducible random walk of the commands: every control step each displacement moves
/// by a uniform step in `[-MAX_STEP_M, MAX_STEP_M]` and is clipped to `[0, limit]`.
///
/// The generator is xorshift64* (Vigna 2016) on a seed spread by the golden-ratio
/// multiplier: integer arithmetic only, so a seed gives the same walk on every platform.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RandomWalk {
    state: u64,
}

impl RandomWalk {
    /// The walk for `seed`.
    pub fn new(seed: u64) -> Self {
        RandomWalk { state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1 }
    }

    /// A uniform number in [0, 1) (53 bits).
    pub fn uniform(&mut self) -> f64 {
        self.state ^= self.state >> 12;
        self.state ^= self.state << 25;
        self.state ^= self.state >> 27;
        (self.state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The command after `previous_m` (m), within `[0, limit_m]`.
    pub fn next_command(&mut self, previous_m: [f64; 3], limit_m: &[f64; 3]) -> [f64; 3] {
        let mut command_m = previous_m;
        for (c, limit) in command_m.iter_mut().zip(limit_m) {
            *c = (*c + (2.0 * self.uniform() - 1.0) * MAX_STEP_M).clamp(0.0, *limit);
        }
        command_m
    }
}

/// A ramp to held displacements: every control step each displacement moves towards its
/// goal by at most `MAX_STEP_M`, then holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    goal_m: [f64; 3],
}

impl Ramp {
    /// A ramp to `goal_m` (m).
    pub fn new(goal_m: [f64; 3]) -> Self {
        Ramp { goal_m }
    }

    /// The held displacements, m.
    pub fn goal_m(&self) -> [f64; 3] {
        self.goal_m
    }

    /// The command after `previous_m` (m).
    pub fn next_command(&self, previous_m: [f64; 3]) -> [f64; 3] {
        let mut command_m = previous_m;
        for (c, goal) in command_m.iter_mut().zip(self.goal_m) {
            *c += (goal - *c).clamp(-MAX_STEP_M, MAX_STEP_M);
        }
        command_m
    }

    /// Whether `command_m` is the goal (within 1e-12 m).
    pub fn reached(&self, command_m: &[f64; 3]) -> bool {
        command_m.iter().zip(self.goal_m).all(|(c, goal)| (c - goal).abs() < 1e-12)
    }
}

/// Where the tendon commands of a run come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Schedule {
    /// Rows held until the next.
    Script(Script),
    /// A seeded random walk.
    RandomWalk(RandomWalk),
    /// A ramp to held displacements.
    Ramp(Ramp),
}

impl Schedule {
    /// Checks every command the schedule will give against the tendons' limits
    /// ([`Sim::command_limit`], m): each within `[0, limit]`. A random walk clips itself.
    pub fn validate(&self, limit_m: &[f64; 3]) -> Result<()> {
        match self {
            Schedule::Script(script) => script.rows.iter().try_for_each(|row| {
                check_command(&row.command_m, limit_m).map_err(|e| invalid(format!("script line {}: {e}", row.line)))
            }),
            Schedule::RandomWalk(_) => Ok(()),
            Schedule::Ramp(ramp) => check_command(&ramp.goal_m, limit_m).map_err(invalid),
        }
    }

    /// The command of the control step that starts at `t_s`, after `previous_m` (m), with
    /// the tendons' limits `limit_m` (m).
    pub fn next_command(&mut self, t_s: f64, previous_m: [f64; 3], limit_m: &[f64; 3]) -> [f64; 3] {
        match self {
            Schedule::Script(script) => script.command_at(t_s).unwrap_or(previous_m),
            Schedule::RandomWalk(walk) => walk.next_command(previous_m, limit_m),
            Schedule::Ramp(ramp) => ramp.next_command(previous_m),
        }
    }

    /// Whether the schedule holds `command_m` from now on: a ramp at its goal.
    pub fn holds(&self, command_m: &[f64; 3]) -> bool {
        matches!(self, Schedule::Ramp(ramp) if ramp.reached(command_m))
    }
}

/// Why a command is refused (the tendon, its key and unit), or nothing.
fn check_command(command_m: &[f64; 3], limit_m: &[f64; 3]) -> std::result::Result<(), String> {
    for (i, (c, limit)) in command_m.iter().zip(limit_m).enumerate() {
        if !(c.is_finite() && *c >= 0.0 && *c <= limit + LIMIT_TOLERANCE_M) {
            // Rounded to 1e-9 mm so that a millimetre input reads as it was written.
            let given_mm = (m_to_mm(*c) * 1e9).round() / 1e9;
            return Err(format!(
                "tendon {} displacement d{}_mm = {given_mm} mm is outside [0, {:.3}] mm (0 = rest length; the \
                 most is every diagonal of its side folded, or every module flat for the central tendon)",
                i + 1,
                i + 1,
                m_to_mm(*limit)
            ));
        }
    }
    Ok(())
}

/// How long [`run_observed`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSettings {
    /// Control steps under the schedule; with `settle`, the most to run and wait for rest
    /// together.
    pub steps: usize,
    /// Once the schedule holds its command (a ramp at its goal), wait for the stack to come
    /// to rest ([`Sim::settle`]) with the steps left, then end.
    pub settle: bool,
}

/// What [`run_observed`] shows its observer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Observation {
    /// The state before the first control step.
    Start,
    /// Control step `k` (from 0) has ended.
    Step(usize),
    /// The held command was settled: whether the stack came to rest within the steps left.
    /// The run ends after it.
    Settled(bool),
}

/// An observer of a run (drawing, recording, a Ctrl-C check); `Break` stops the run.
pub type Observer<'a> = dyn FnMut(Observation, &Sim) -> ControlFlow<()> + 'a;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunReport {
    /// Control steps run under the schedule (the settling not counted).
    pub steps: usize,
    /// The stack was settled at the held command and came to rest.
    pub settled: bool,
    /// The observer stopped the run.
    pub stopped: bool,
}

/// Runs `sim` under `schedule` from its present command (rest after [`Sim::reset`]),
/// calling `observe` at the start and after every control step, until `settings.steps`
/// control steps have run, the held command has settled or the observer stops it.
///
/// The schedule is first checked against the tendons' limits ([`Schedule::validate`]). A
/// step that fails ([`crate::SimError::Unstable`]) ends the run with that error; `sim` keeps the
/// state it failed in.
pub fn run_observed(
    sim: &mut Sim,
    schedule: &mut Schedule,
    settings: &RunSettings,
    observe: &mut Observer<'_>,
) -> Result<RunReport> {
    let limit_m = sim.command_limit();
    schedule.validate(&limit_m)?;
    let mut report = RunReport { steps: 0, settled: false, stopped: false };
    if observe(Observation::Start, sim).is_break() {
        report.stopped = true;
        return Ok(report);
    }
    let mut command_m = sim.command();
    for step in 0..settings.steps {
        command_m = schedule.next_command(step as f64 * CONTROL_DT_S, command_m, &limit_m);
        sim.set_command(command_m)?;
        sim.control_step()?;
        report.steps = step + 1;
        if observe(Observation::Step(step), sim).is_break() {
            report.stopped = true;
            break;
        }
        if settings.settle && schedule.holds(&command_m) {
            report.settled = sim.settle(settings.steps - step - 1)?;
            report.stopped = observe(Observation::Settled(report.settled), sim).is_break();
            break;
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{SimConfig, SimError};
    use reconf_origami::geometry::alternating_stack;

    fn parse_error(text: &str) -> String {
        match Script::parse(text) {
            Err(SimError::InvalidParameter(message)) => message,
            other => panic!("{text:?} parsed: {other:?}"),
        }
    }

    #[test]
    fn scripts_parse_with_header_comments_and_held_rows() {
        let script =
            Script::parse("t_s,d1_mm,d2_mm,d3_mm\n# rest\n0,0,0,0\n\n0.5, 2, 0, 0\n1.0,4,1,0\n").expect("script");
        assert_eq!(script.rows().len(), 3);
        assert_eq!(script.rows()[1], ScriptRow { t_s: 0.5, command_m: [2e-3, 0.0, 0.0], line: 5 });
        assert_eq!(script.command_at(0.4), Some([0.0; 3]));
        assert_eq!(script.command_at(0.5 - 1e-10), Some([2e-3, 0.0, 0.0]));
        assert_eq!(script.command_at(7.0), Some([4e-3, 1e-3, 0.0]));
        let late = Script::parse("1,1,1,1\n").expect("script");
        assert_eq!(late.command_at(0.5), None);
    }

    #[test]
    fn script_errors_name_the_line() {
        assert!(parse_error("t_s,d1_mm,d2_mm,d3_mm\n0,1,x,0\n").starts_with("script line 2: "));
        assert!(parse_error("0,1,2\n").contains("line 1: expected 4 numbers t_s,d1_mm,d2_mm,d3_mm"));
        assert!(parse_error("0,1,2,inf\n").contains("line 1: expected 4 finite numbers"));
        let e = parse_error("0,0,0,0\n1,0,0,0\n0.5,0,0,0\n");
        assert!(e.contains("line 3: t_s = 0.5 s") && e.contains("times must not decrease"), "{e}");
        assert!(parse_error("t_s,d1_mm,d2_mm,d3_mm\n# nothing\n").contains("no command rows"));
    }

    #[test]
    fn commands_are_checked_against_the_limits_by_row_key_and_unit() {
        let limit_m = [10e-3, 10e-3, 10e-3];
        let script = Schedule::Script(Script::parse("0,1,2,3\n1,0,12.5,0\n").expect("script"));
        let Err(SimError::InvalidParameter(e)) = script.validate(&limit_m) else { panic!("accepted") };
        assert!(e.starts_with("script line 2: tendon 2 displacement d2_mm = 12.5 mm is outside [0, 10.000] mm"), "{e}");
        let Err(SimError::InvalidParameter(e)) = Schedule::Ramp(Ramp::new([-1e-3, 0.0, 0.0])).validate(&limit_m) else {
            panic!("accepted")
        };
        assert!(e.starts_with("tendon 1 displacement d1_mm = -1 mm"), "{e}");
        assert!(Schedule::Ramp(Ramp::new([10e-3, 0.0, f64::NAN])).validate(&limit_m).is_err());
        assert!(Schedule::Ramp(Ramp::new([10e-3, 0.0, 0.0])).validate(&limit_m).is_ok());
        assert!(Schedule::RandomWalk(RandomWalk::new(1)).validate(&limit_m).is_ok());
    }

    #[test]
    fn a_ramp_moves_a_millimetre_per_step_and_then_holds() {
        let mut schedule = Schedule::Ramp(Ramp::new([2.5e-3, 0.5e-3, 0.0]));
        let mut command_m = [0.0; 3];
        let mut seen = Vec::new();
        for step in 0..4 {
            command_m = schedule.next_command(step as f64 * 0.1, command_m, &[1.0; 3]);
            seen.push((command_m, schedule.holds(&command_m)));
        }
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-15);
        assert!(close(seen[0].0, [1e-3, 0.5e-3, 0.0]) && !seen[0].1);
        assert!(close(seen[1].0, [2e-3, 0.5e-3, 0.0]) && !seen[1].1);
        assert!(close(seen[2].0, [2.5e-3, 0.5e-3, 0.0]) && seen[2].1);
        assert_eq!(seen[3], seen[2]);
        let down = Ramp::new([0.0; 3]).next_command([3e-3, 0.2e-3, 0.0]);
        assert!(close(down, [2e-3, 0.0, 0.0]));
    }

    #[test]
    fn a_random_walk_is_reproducible_for_a_seed_and_bounded() {
        // The generator's first numbers for seed 7: any change to the algorithm changes the
        // commands that `reconf-cli simulate --random-seed` prints.
        let mut walk = RandomWalk::new(7);
        let first = [walk.uniform(), walk.uniform(), walk.uniform()];
        assert_eq!(first, [0.40281460385623424, 0.4058412559879635, 0.5910434835296531]);
        let limit_m = [5e-3, 3e-3, 4e-3];
        let walk_of = |seed: u64| {
            let mut schedule = Schedule::RandomWalk(RandomWalk::new(seed));
            let mut command_m = [0.0; 3];
            (0..200)
                .map(|step| {
                    command_m = schedule.next_command(step as f64 * 0.1, command_m, &limit_m);
                    command_m
                })
                .collect::<Vec<_>>()
        };
        let (a, b) = (walk_of(7), walk_of(7));
        assert_eq!(a, b);
        assert_ne!(a, walk_of(8));
        let mut previous = [0.0; 3];
        for command_m in &a {
            for i in 0..3 {
                assert!((0.0..=limit_m[i]).contains(&command_m[i]));
                assert!((command_m[i] - previous[i]).abs() <= MAX_STEP_M + 1e-15);
            }
            previous = *command_m;
        }
        assert!(a.iter().any(|c| c[1] == limit_m[1]), "the walk reaches a limit in 200 steps");
    }

    fn one_module() -> Sim {
        let mut config = SimConfig::new(alternating_stack(1, 0.05).expect("stack"));
        config.gravity = false;
        let mut sim = Sim::new(config).expect("sim");
        sim.reset(&[1.0; 3]).expect("reset");
        sim
    }

    #[test]
    fn the_run_stops_when_the_observer_asks() {
        let mut sim = one_module();
        let mut schedule = Schedule::Ramp(Ramp::new([3e-3, 0.0, 0.0]));
        let mut seen = Vec::new();
        let settings = RunSettings { steps: 50, settle: false };
        let report = run_observed(&mut sim, &mut schedule, &settings, &mut |o, sim| {
            seen.push((o, sim.command()[0]));
            if o == Observation::Step(1) { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
        })
        .expect("run");
        assert_eq!(report, RunReport { steps: 2, settled: false, stopped: true });
        assert_eq!(seen, [(Observation::Start, 0.0), (Observation::Step(0), 1e-3), (Observation::Step(1), 2e-3)]);
    }

    #[test]
    fn a_held_ramp_settles_and_ends_the_run() {
        let mut sim = one_module();
        let mut schedule = Schedule::Ramp(Ramp::new([2e-3, 0.0, 0.0]));
        let mut seen = Vec::new();
        let settings = RunSettings { steps: 300, settle: true };
        let report = run_observed(&mut sim, &mut schedule, &settings, &mut |o, _| {
            seen.push(o);
            ControlFlow::Continue(())
        })
        .expect("run");
        assert_eq!(report, RunReport { steps: 2, settled: true, stopped: false });
        assert_eq!(seen, [Observation::Start, Observation::Step(0), Observation::Step(1), Observation::Settled(true)]);
        let mut beyond = Schedule::Ramp(Ramp::new([1.0, 0.0, 0.0]));
        let refused = run_observed(&mut sim, &mut beyond, &settings, &mut |_, _| ControlFlow::Continue(()));
        assert!(matches!(refused, Err(SimError::InvalidParameter(_))));
    }
}
