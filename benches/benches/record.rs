//! Recording overhead (`reconf-record`): one control step (0.1 s, ten physics steps) of a
//! two-module simulation, bare and recorded (every topic `simulate --record` writes, zstd),
//! and the recording of one step alone (serialising, indexing, compressing, flushing).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use reconf_origami::geometry::alternating_stack;
use reconf_record::{Compression, RecorderOptions, RunInfo, RunRecorder};
use reconf_sim::{Sim, SimConfig};

fn sim() -> Sim {
    let mut s = Sim::new(SimConfig::new(alternating_stack(2, 0.05).expect("stack"))).expect("sim");
    s.reset(&[1.0; 6]).expect("reset");
    s
}

fn control_step(s: &mut Sim, k: &mut u64) {
    *k += 1;
    let phase = (*k % 60) as f64 / 60.0 * std::f64::consts::TAU;
    let d = [4e-3 * (1.0 - phase.cos()), 3e-3 * (1.0 - (phase + 2.0).cos()), 2e-3 * (1.0 - (phase + 4.0).cos())];
    s.set_command(d).expect("command");
    s.control_step().expect("stable");
}

fn recorder(path: &std::path::Path, compression: Compression) -> RunRecorder {
    let modules = alternating_stack(2, 0.05).expect("stack");
    let options = RecorderOptions { compression, ..RecorderOptions::default() };
    RunRecorder::create(path, options, &modules, false, false, &RunInfo::default()).expect("recorder")
}

fn recording(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("reconf-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let mut g = c.benchmark_group("control step, N = 2");
    let (mut s, mut k) = (sim(), 0);
    g.bench_function("bare", |b| b.iter(|| control_step(&mut s, &mut k)));
    for compression in [Compression::Zstd, Compression::Lz4] {
        let (mut s, mut k) = (sim(), 0);
        let mut rec = recorder(&dir.join(format!("{compression:?}.mcap")), compression);
        g.bench_function(format!("recorded ({compression:?})"), |b| {
            b.iter(|| {
                control_step(&mut s, &mut k);
                rec.record_sim(&s).expect("record");
            })
        });
        rec.finish().expect("finish");
    }
    g.finish();
    let s = sim();
    for compression in [Compression::Zstd, Compression::None] {
        let mut rec = recorder(&dir.join("alone.mcap"), compression);
        c.bench_function(&format!("record one control step alone, N = 2 ({compression:?})"), |b| {
            b.iter(|| rec.record_sim(black_box(&s)).expect("record"))
        });
        rec.finish().expect("finish");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(benches, recording);
criterion_main!(benches);
