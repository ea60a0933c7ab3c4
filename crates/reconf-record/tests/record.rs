//! Round trips, truncation at every cut, the background flush, and bad input.

use std::path::PathBuf;
use std::time::Duration;

use reconf_origami::geometry::alternating_stack;
use reconf_record::inspect::{export_csv, info};
use reconf_record::recover::{Item, recover, scan};
use reconf_record::writer::seconds_to_ns;
use reconf_record::{Compression, RecordError, Recorder, RecorderOptions, RunInfo, RunRecorder};
use reconf_sim::{Sim, SimConfig};
use reconf_units::M_PER_MM;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reconf-record-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// A two-module simulation recorded for `steps` control steps; returns the end-effector
/// track (mm) it recorded.
fn record_sim(path: &std::path::Path, steps: usize, compression: Compression) -> Vec<[f64; 3]> {
    let modules = alternating_stack(2, 0.05).expect("stack");
    let mut sim = Sim::new(SimConfig::new(modules.clone())).expect("sim");
    sim.reset(&[1.0; 6]).expect("reset");
    let options = RecorderOptions { compression, ..RecorderOptions::default() };
    let info = RunInfo { source: "test".into(), ..RunInfo::default() };
    let mut rec = RunRecorder::create(path, options, &modules, false, false, &info).expect("create");
    let mut track = Vec::new();
    rec.record_sim(&sim).expect("record");
    track.push(sim.state().end_effector_m.map(|v| v / M_PER_MM).into());
    for k in 0..steps {
        sim.set_command([0.0, 0.0, (k as f64 * 0.5).min(10.0) * M_PER_MM]).expect("command");
        sim.control_step().expect("step");
        rec.record_sim(&sim).expect("record");
        track.push(sim.state().end_effector_m.map(|v| v / M_PER_MM).into());
    }
    rec.finish().expect("finish");
    track
}

#[test]
fn a_simulation_reads_back_with_every_topic_and_the_same_track() {
    let d = dir("sim");
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let path = d.join(format!("{compression:?}.mcap"));
        let track = record_sim(&path, 30, compression);
        let i = info(&path).expect("info");
        assert!(i.complete, "{i:?}");
        let count = |t: &str| i.channels.iter().find(|c| c.topic == t).map_or(0, |c| c.messages);
        for topic in ["/end_effector", "/tendons", "/modules", "/energy", "/contacts"] {
            assert_eq!(count(topic), 31, "{topic}");
        }
        // Two module frames and the end effector per step; the static scene once plus the
        // moving links every step.
        assert_eq!(count("/tf"), 3 * 31);
        assert_eq!(count("/scene"), 32);
        assert_eq!(
            i.compression,
            match compression {
                Compression::Zstd => "zstd",
                Compression::Lz4 => "lz4",
                Compression::None => "",
            }
        );
        assert!((i.end_s.expect("end") - 3.0).abs() < 1e-9, "{:?}", i.end_s);
        let names: Vec<&str> = i.metadata.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["reconf.run", "reconf.stack"]);
        let mut csv = Vec::new();
        assert_eq!(export_csv(&path, "/end_effector", &mut csv).expect("export"), 31);
        let csv = String::from_utf8(csv).expect("utf-8");
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some("log_time_s,t_s,x_mm,y_mm,z_mm,speed_mm_s"));
        for (line, want) in lines.zip(&track) {
            let v: Vec<f64> = line.split(',').map(|c| c.parse().expect("number")).collect();
            for k in 0..3 {
                assert!((v[2 + k] - want[k]).abs() < 1e-12, "{line} vs {want:?}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Every message of `path` as (topic, log time, data), in file order.
fn messages(bytes: &[u8]) -> Vec<(String, u64, Vec<u8>)> {
    let mut out = Vec::new();
    scan(bytes, |report, item| {
        if let Item::Message(h, data) = item {
            out.push((report.channels[&h.channel_id].topic.clone(), h.log_time, data.to_vec()));
        }
        Ok(())
    })
    .expect("scan");
    out
}

#[test]
fn recover_keeps_a_prefix_at_every_cut_and_always_writes_a_valid_file() {
    let d = dir("cut");
    let path = d.join("whole.mcap");
    // A small chunk size: many chunks, so cuts land before, inside and after them.
    let modules = alternating_stack(2, 0.05).expect("stack");
    let mut sim = Sim::new(SimConfig::new(modules.clone())).expect("sim");
    sim.reset(&[1.0; 6]).expect("reset");
    let options = RecorderOptions { chunk_bytes: 4096, ..RecorderOptions::default() };
    let run =
        RunInfo { source: "test".into(), stack_file: Some(("s.toml".into(), b"x = 1".to_vec())), ..RunInfo::default() };
    let mut rec = RunRecorder::create(&path, options, &modules, false, false, &run).expect("create");
    for k in 0..40 {
        sim.set_command([0.0, (k as f64 * 0.25) * M_PER_MM, 0.0]).expect("command");
        sim.control_step().expect("step");
        rec.record_sim(&sim).expect("record");
    }
    rec.finish().expect("finish");
    let whole = std::fs::read(&path).expect("read");
    let all = messages(&whole);
    assert!(all.len() > 300);
    let cut_path = d.join("cut.mcap");
    let out_path = d.join("out.mcap");
    let mut last = 0;
    let mut kept_counts = std::collections::BTreeSet::new();
    let step = (whole.len() / 400).max(1);
    for cut in (0..=whole.len()).step_by(step).chain([whole.len() - 1, whole.len()]) {
        std::fs::write(&cut_path, &whole[..cut]).expect("write");
        match recover(&cut_path, &out_path, Compression::Zstd) {
            Err(RecordError::Format(m)) => {
                assert!(cut < 8, "cut {cut}: {m}");
                continue;
            }
            Err(e) => panic!("cut {cut}: {e}"),
            Ok(r) => {
                let out = std::fs::read(&out_path).expect("read");
                let i = info(&out_path).expect("recovered file reads");
                assert!(i.complete, "cut {cut}: recovered file must be whole: {i:?}");
                // Every file mcap's own indexed reader accepts too.
                let summary = mcap::Summary::read(&out).expect("summary").expect("has a summary");
                let stats = summary.stats.expect("statistics");
                assert_eq!(stats.message_count, r.messages);
                let got = messages(&out);
                assert_eq!(got.len() as u64, r.messages);
                assert_eq!(&all[..got.len()], &got[..], "cut {cut}: not a prefix");
                assert!(got.len() >= last, "cut {cut}: fewer messages than a shorter cut");
                last = got.len();
                kept_counts.insert(got.len());
                if cut == whole.len() {
                    assert_eq!(got.len(), all.len());
                    assert!(r.input_complete && r.attachments == 1 && r.metadata == 2);
                }
            }
        }
    }
    // The cuts saw many different prefixes (the chunks are small).
    assert!(kept_counts.len() > 10, "{kept_counts:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn messages_reach_the_file_within_the_flush_period_without_further_writes() {
    let d = dir("flush");
    let path = d.join("live.mcap");
    let options = RecorderOptions { flush_period: Duration::from_millis(200), ..RecorderOptions::default() };
    let mut rec = Recorder::create(&path, options).expect("create");
    let ch = rec.channel("/log", reconf_record::foxglove::LOG).expect("channel");
    for k in 0..5u64 {
        let t = seconds_to_ns(k as f64);
        rec.write(ch, t, &reconf_record::foxglove::Log::new(t, reconf_record::foxglove::Level::Info, "t", "x"))
            .expect("write");
    }
    // No more writes: the background flusher must hand the chunk over on its own.
    std::thread::sleep(Duration::from_millis(600));
    let snapshot = d.join("snapshot.mcap");
    std::fs::copy(&path, &snapshot).expect("copy while open");
    let out = d.join("out.mcap");
    let r = recover(&snapshot, &out, Compression::Zstd).expect("recover");
    assert_eq!(r.messages, 5);
    assert!(!r.input_complete);
    rec.finish().expect("finish");
    assert!(info(&path).expect("info").complete);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_input_is_a_clear_error() {
    let d = dir("bad");
    let junk = d.join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file").expect("write");
    let e = recover(&junk, &d.join("o.mcap"), Compression::Zstd).expect_err("junk");
    assert!(matches!(e, RecordError::Format(_)) && e.to_string().contains("not an MCAP file"), "{e}");
    assert!(matches!(info(&junk), Err(RecordError::Format(_))));
    let e = recover(&junk, &junk, Compression::Zstd).expect_err("same path");
    assert!(matches!(e, RecordError::Invalid(_)));
    assert!(matches!(info(&d.join("missing.mcap")), Err(RecordError::Io(_))));
    let path = d.join("ok.mcap");
    record_sim(&path, 2, Compression::Zstd);
    let e = export_csv(&path, "/nope", &mut Vec::new()).expect_err("unknown topic");
    assert!(e.to_string().contains("/end_effector"), "lists the topics: {e}");
    assert!(Compression::parse("gzip").is_err());
    let e = Recorder::create(d.join("no-such-dir").join("x.mcap"), RecorderOptions::default()).expect_err("no dir");
    assert!(matches!(e, RecordError::Io(_)));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_robot_recording_draws_the_inching_walls_where_they_were_placed() {
    use reconf_record::RobotRecorder;
    use reconf_robot::gait::Sample;
    use reconf_robot::{Robot, RobotFile};
    let d = dir("walls");
    let path = d.join("robot.mcap");
    let mut robot = Robot::new(RobotFile::default(), [0.0; 4]).expect("robot");
    let w = robot.place_walls().expect("a standing robot fits between the walls");
    let meta = std::collections::BTreeMap::new();
    let mut rec = RobotRecorder::create(&path, RecorderOptions::default(), &robot, meta).expect("create");
    let com = robot.centre_of_mass();
    let sample = Sample {
        t_s: 0.1,
        com_m: [com.x, com.y, com.z],
        heading_rad: 0.0,
        tendons_m: [0.0; 5],
        feet_m: robot.feet_m(),
        central_gap_m: robot.central().gap_m,
    };
    rec.record(&robot, &sample).expect("record");
    rec.finish().expect("finish");
    let bytes = std::fs::read(&path).expect("read");
    let (_, _, data) = messages(&bytes).into_iter().find(|(t, _, _)| t == "/scene").expect("a scene");
    let scene: serde_json::Value = serde_json::from_slice(&data).expect("json");
    let entities = scene["entities"].as_array().expect("entities");
    for (name, side) in [("left_wall", 1.0), ("right_wall", -1.0)] {
        let wall = entities.iter().find(|e| e["id"] == name).unwrap_or_else(|| panic!("no {name}"));
        let at = &wall["cubes"][0]["pose"]["position"];
        let n = w.left();
        let off = side * (0.5 * w.gap_m + 0.005);
        for (k, want) in [("x", w.centre_m[0] + off * n[0]), ("y", w.centre_m[1] + off * n[1])] {
            let got = at[k].as_f64().unwrap_or(f64::NAN);
            assert!((got - want).abs() < 1e-9, "{name} {k}: {got} vs {want}");
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}
