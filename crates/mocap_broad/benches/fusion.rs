//! Filter throughput (updates/s) for every filter in 6D and 9D, and the speed ratio of our VQF-class
//! filter to the `vqf-rs` crate on the same samples, measured in the same run.
//!
//! Data: the 17 000 samples of the trimmed BROAD trial 01 in tests/data/broad (the full
//! trial's first 17 000 samples were used before the trimmed copy existed), else a
//! synthetic recording (printed which). `cargo bench -p mocap_broad --bench fusion`

use criterion::{Criterion, Throughput};
use mocap_broad::Trial;
use mocap_core::fusion::{FilterKind, FusionMode};
use mocap_core::glam::{DQuat, DVec3};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

const SAMPLES: usize = 17_000;

/// Gyro, accel, mag samples and their interval.
struct Data {
    gyro: Vec<DVec3>,
    accel: Vec<DVec3>,
    mag: Vec<DVec3>,
    dt: f64,
}

fn load() -> Data {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/broad/01_undisturbed_slow_rotation_A.mat");
    if let Ok(t) = Trial::load(&path) {
        eprintln!("bench data: {} ({SAMPLES} samples)", t.name);
        let n = SAMPLES.min(t.len());
        return Data {
            gyro: t.gyro[..n].to_vec(),
            accel: t.accel[..n].to_vec(),
            mag: t.mag[..n].to_vec(),
            dt: t.dt(),
        };
    }
    eprintln!(
        "bench data: synthetic (BROAD trial 01 not found at {})",
        path.display()
    );
    let dt = 1.0 / 285.714;
    let mut q = DQuat::IDENTITY;
    let mut d = Data {
        gyro: Vec::new(),
        accel: Vec::new(),
        mag: Vec::new(),
        dt,
    };
    for i in 0..SAMPLES {
        let t = i as f64 * dt;
        let w = DVec3::new((0.9 * t).sin(), (0.6 * t).cos(), 0.5 * (0.3 * t).sin()) * 2.0;
        d.gyro.push(w);
        d.accel.push(q.inverse() * DVec3::new(0.0, 0.0, 9.81));
        d.mag.push(q.inverse() * DVec3::new(0.0, 20.0, -40.0));
        q = (q * DQuat::from_scaled_axis(w * dt)).normalize();
    }
    d
}

/// Runs one of our filters over the data; returns the last orientation (kept alive).
fn run_ours(kind: FilterKind, mode: FusionMode, d: &Data) -> DQuat {
    let mut f = kind.build(mode);
    let use_mag = mode.uses_mag();
    for i in 0..d.gyro.len() {
        let mag = use_mag.then_some(d.mag[i]);
        let _ = f.update(d.gyro[i], d.accel[i], mag, d.dt);
    }
    f.orientation_f64()
}

/// Runs vqf-rs (default parameters) over the data.
fn run_vqf_rs(mode: FusionMode, d: &Data) -> [f64; 4] {
    let mut f = vqf_rs::VQF::new(d.dt, None, None, None);
    for i in 0..d.gyro.len() {
        let mag = mode.uses_mag().then(|| d.mag[i].to_array());
        f.update(d.gyro[i].to_array(), d.accel[i].to_array(), mag);
    }
    let q = match mode {
        FusionMode::SixAxis => f.quat_6d(),
        FusionMode::NineAxis => f.quat_9d(),
    };
    [q.0, q.1, q.2, q.3]
}

/// Best-of-rounds seconds per full pass, ours and vqf-rs interleaved so both see the same load.
fn ratio(mode: FusionMode, d: &Data) -> (f64, f64) {
    let (mut ours, mut theirs) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..15 {
        let t = Instant::now();
        black_box(run_ours(FilterKind::Vqf, mode, black_box(d)));
        ours = ours.min(t.elapsed().as_secs_f64());
        let t = Instant::now();
        black_box(run_vqf_rs(mode, black_box(d)));
        theirs = theirs.min(t.elapsed().as_secs_f64());
    }
    (ours, theirs)
}

fn main() {
    let data = load();
    let n = data.gyro.len();
    let mut c = Criterion::default()
        .configure_from_args()
        .sample_size(20)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    for mode in FusionMode::ALL {
        let mut group = c.benchmark_group(format!("fusion_{}", mode.name()));
        group.throughput(Throughput::Elements(n as u64));
        for kind in FilterKind::ALL {
            group.bench_function(kind.name(), |b| {
                b.iter(|| run_ours(kind, mode, black_box(&data)))
            });
        }
        group.bench_function("vqf-rs", |b| b.iter(|| run_vqf_rs(mode, black_box(&data))));
        group.finish();
    }
    c.final_summary();
    for mode in FusionMode::ALL {
        let (ours, theirs) = ratio(mode, &data);
        println!(
            "{}: vqf {:.2} M updates/s, vqf-rs {:.2} M updates/s, speed ratio vqf / vqf-rs = {:.2}x",
            mode.name(),
            n as f64 / ours / 1e6,
            n as f64 / theirs / 1e6,
            theirs / ours
        );
    }
}
