//! The recorder under storage failures: a full disk mid-take (a tiny tmpfs, when this
//! process may mount one) and unwritable paths. Recording must stop with a clear error
//! value and keep every frame it reported safe.

#[path = "../../../tests/independent_reader.rs"]
mod independent_reader;

mod common;

use mocap_core::bvh::Bvh;
use mocap_core::glam::Quat;
use mocap_core::sample::{DecodedSample, Payload};
use mocap_core::skeleton::Skeleton;
use mocap_core::solve::Calibration;
use mocap_record::{RecordError, Recorder, RecorderEvent, RecorderSettings, recover};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mocap_failures_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn calibration() -> Calibration {
    common::thesis_calibration(0.0)
}

fn settings(bvh: &Path) -> RecorderSettings {
    let mut s = RecorderSettings::new(bvh, Skeleton::humanoid(1.75).unwrap(), 0.0);
    s.calibration = Some(calibration());
    s.fps = 240.0;
    s
}

/// Pushes 10 sensors at 240 Hz, one batch per 1/90 s of sensor time, until the recorder
/// stops by itself or `seconds` of sensor time have passed.
fn feed(recorder: &mut Recorder, seconds: f64) -> Option<RecorderEvent> {
    feed_with(recorder, seconds, false)
}

/// [`feed`], with `samples` each reading also kept as a decoded sample (for the raw take).
fn feed_with(recorder: &mut Recorder, seconds: f64, samples: bool) -> Option<RecorderEvent> {
    let keys: Vec<_> = calibration().sensors.iter().map(|s| s.key).collect();
    let mut tick = 0u64;
    let deadline = Instant::now() + Duration::from_secs(60);
    while (tick as f64) / 240.0 < seconds && Instant::now() < deadline {
        for _ in 0..3 {
            let t = tick as f64 / 240.0;
            for (i, k) in keys.iter().enumerate() {
                let q = Quat::from_rotation_x((t + i as f64) as f32);
                if samples {
                    let sample = DecodedSample {
                        sensor: k.id,
                        sequence: None,
                        device_time_us: None,
                        payload: Payload::Orientation(q),
                    };
                    recorder.push_sample(*k, t, q, &sample);
                } else {
                    recorder.push(*k, t, q);
                }
            }
            tick += 1;
        }
        recorder.end_frame();
        while let Some(e) = recorder.poll_event() {
            if matches!(e, RecorderEvent::Failed(_) | RecorderEvent::Finished(_)) {
                return Some(e);
            }
        }
        std::thread::sleep(Duration::from_micros(300));
    }
    None
}

/// A tmpfs mounted for the test, unmounted when dropped.
struct Mount(PathBuf);

impl Mount {
    fn tiny(at: &Path, size: &str) -> Option<Mount> {
        Mount::with(at, &format!("size={size}"))
    }

    fn with(at: &Path, options: &str) -> Option<Mount> {
        std::fs::create_dir_all(at).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(at)
            .output()
            .is_ok_and(|o| o.status.success());
        ok.then(|| Mount(at.to_owned()))
    }
}

impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

#[test]
#[cfg_attr(
    not(has_tmpfs_mount),
    ignore = "needs root to mount a tmpfs (the file-size-limit test of `mocap record` covers write errors)"
)]
fn a_full_disk_stops_the_take_with_an_error_and_keeps_every_safe_frame() {
    let dir = temp_dir("full");
    let mnt = dir.join("tiny");
    let mount = Mount::tiny(&mnt, "160k").expect("cannot mount a tmpfs (needs root)");
    let mut recorder = Recorder::start(settings(&mnt.join("take.bvh"))).unwrap();
    recorder.wait_started().unwrap();
    let event = feed(&mut recorder, 60.0).expect("the disk fills up");
    let RecorderEvent::Failed(err) = event else {
        panic!("expected a failure, got {event:?}");
    };
    let message = err.to_string();
    println!("{message}");
    let RecordError::Write {
        frames_safe,
        journal,
        error,
        ..
    } = err
    else {
        panic!("expected a write error: {message}");
    };
    assert_eq!(error.raw_os_error(), Some(28), "ENOSPC: {error}");
    assert!(message.contains("No space left on device"), "{message}");
    assert!(message.contains("mocap recover"), "{message}");
    assert!(frames_safe > 100, "{frames_safe}");
    assert!(recorder.progress().stopped);
    // Pushing after the failure is harmless.
    feed(&mut recorder, 0.1);
    drop(recorder);

    let out = dir.join("recovered.bvh");
    let r = recover(&journal, &out, mocap_record::Existing::Refuse).unwrap();
    assert!(r.frames >= frames_safe, "{} < {frames_safe}", r.frames);
    let bvh = Bvh::parse(std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(bvh.frame_count() as u64, r.frames);
    independent_reader::check(&out, &bvh);
    println!(
        "disk full after {frames_safe} safe frames; {} recovered",
        r.frames
    );
    drop(mount);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[cfg_attr(
    not(has_tmpfs_mount),
    ignore = "needs root to mount a tmpfs (the file-size-limit test of `mocap record` covers write errors)"
)]
fn a_full_disk_under_the_raw_take_counts_the_journals_frames_as_safe() {
    // The raw take on a tiny tmpfs, the journal beside the BVH elsewhere: when the raw
    // take fills its disk, the frames the journal still buffered reach its file, and the
    // error says how many (it said 0 while the journal held dozens).
    let dir = temp_dir("raw_full");
    let mnt = dir.join("tiny");
    let mount = Mount::tiny(&mnt, "64k").expect("cannot mount a tmpfs (needs root)");
    let mut s = settings(&dir.join("take.bvh"));
    s.raw = Some(mnt.join("take.raw"));
    let mut recorder = Recorder::start(s).unwrap();
    recorder.wait_started().unwrap();
    let event = feed_with(&mut recorder, 60.0, true).expect("the raw take's disk fills up");
    let RecorderEvent::Failed(RecordError::Write {
        frames_safe,
        journal,
        path,
        ..
    }) = event
    else {
        panic!("expected a write error, got {event:?}");
    };
    assert_eq!(path, mnt.join("take.raw"));
    drop(recorder);
    let r = recover(
        &journal,
        &dir.join("recovered.bvh"),
        mocap_record::Existing::Refuse,
    )
    .unwrap();
    println!(
        "raw take full: {frames_safe} frames told safe, {} recovered",
        r.frames
    );
    assert!(frames_safe > 0, "{frames_safe}");
    assert_eq!(r.frames, frames_safe);
    drop(mount);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[cfg_attr(
    not(has_tmpfs_mount),
    ignore = "needs root to mount a tmpfs (read-only)"
)]
fn a_read_only_directory_is_refused_before_the_take_starts() {
    let dir = temp_dir("read_only");
    let mnt = dir.join("ro");
    let mount = Mount::with(&mnt, "ro,size=64k").expect("cannot mount a tmpfs (needs root)");
    let err = settings(&mnt.join("take.bvh"))
        .check_paths(&[], &[])
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("does not take new files") && err.contains("take.bvh"),
        "{err}"
    );
    assert!(std::fs::read_dir(&mnt).unwrap().next().is_none());
    drop(mount);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[cfg_attr(
    not(has_python_bvh),
    ignore = "needs python3 with the bvh package (python3 -m pip install bvh==0.3)"
)]
fn the_independent_bvh_reader_reads_our_takes() {
    let dir = temp_dir("independent");
    let out = dir.join("take.bvh");
    let mut s = settings(&out);
    s.frame_limit = Some(120);
    let mut recorder = Recorder::start(s).unwrap();
    recorder.wait_started().unwrap();
    let event = feed(&mut recorder, 2.0).expect("the take ends at its frame limit");
    assert!(matches!(event, RecorderEvent::Finished(_)), "{event:?}");
    drop(recorder);
    let ours = Bvh::parse(std::fs::read(&out).unwrap()).unwrap();
    let found = independent_reader::read(&out);
    assert_eq!(found.frames, 120);
    assert_eq!(found.rows, ours.frame_count());
    assert_eq!(found.joints, ours.joints().len());
    assert_eq!(found.channels, ours.channel_count());
    assert!((found.frame_time - 1.0 / 240.0).abs() < 1e-12);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unwritable_paths_fail_before_the_take_with_the_path_named() {
    let dir = temp_dir("unwritable");
    let file = dir.join("a_file");
    std::fs::write(&file, b"x").unwrap();
    // Refused at the start, with the path named (before any frame is made).
    let Err(err) = Recorder::start(settings(&file.join("take.bvh"))) else {
        panic!("a file as the directory was accepted");
    };
    assert!(matches!(err, RecordError::Paths(_)), "{err}");
    assert!(err.to_string().contains("a_file"), "{err}");

    let mut s = settings(&dir.join("ok.bvh"));
    s.raw = Some(file.join("take.raw"));
    let Err(err) = Recorder::start(s) else {
        panic!("a file as the raw take's directory was accepted");
    };
    assert!(err.to_string().contains("take.raw"), "{err}");
    // Nothing was recorded, so no journal is left to look like an unfinished take.
    assert!(!dir.join("ok.bvh").exists());
    assert!(!dir.join("ok.bvh.journal").exists());

    for bad in [0.0, -1.0, 241.0, f64::NAN] {
        let mut s = settings(&dir.join("x.bvh"));
        s.fps = bad;
        assert!(matches!(Recorder::start(s), Err(RecordError::Settings(_))));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A named pipe: opening it for writing blocks until a reader opens it, which stalls the
/// writer thread exactly like a hung disk or network file system.
fn fifo(path: &Path) {
    let ok = Command::new("mkfifo")
        .arg(path)
        .status()
        .is_ok_and(|s| s.success());
    assert!(ok, "mkfifo {}", path.display());
}

/// Opens the pipe for reading and throws away what arrives, on a thread.
fn drain_fifo(path: &Path) -> std::thread::JoinHandle<()> {
    let path = path.to_owned();
    std::thread::spawn(move || {
        let mut f = std::fs::File::open(&path).unwrap();
        let _ = std::io::copy(&mut f, &mut std::io::sink());
    })
}

#[test]
fn a_stop_is_never_lost_when_the_writer_queue_is_full() {
    let dir = temp_dir("queue_full");
    let raw = dir.join("take.raw");
    fifo(&raw);
    let mut s = settings(&dir.join("take.bvh"));
    s.raw = Some(raw.clone());
    s.existing = mocap_record::Existing::Replace;
    s.queue_capacity = 2;
    let mut recorder = Recorder::start(s).unwrap();
    // The writer is stuck opening the raw take: the queue fills and readings are dropped.
    let keys: Vec<_> = calibration().sensors.iter().map(|s| s.key).collect();
    for tick in 0..240u32 {
        let t = f64::from(tick) / 240.0;
        for k in &keys {
            recorder.push(*k, t, Quat::IDENTITY);
        }
        recorder.end_frame();
    }
    assert!(
        recorder.progress().dropped_readings > 0,
        "the queue never filled"
    );
    let started = Instant::now();
    recorder.stop(None);
    assert!(
        started.elapsed() < Duration::from_millis(500),
        "stop blocked"
    );
    // The writer gets going again; the stop it could not be sent must still reach it.
    let reader = drain_fifo(&raw);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(recorder.finish());
    });
    let outcome = rx
        .recv_timeout(Duration::from_secs(20))
        .expect("finish() hung: the stop request was lost");
    let summary = outcome.unwrap();
    assert!(summary.frames > 0);
    reader.join().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn finish_and_drop_give_up_after_the_stop_timeout_on_a_stalled_writer() {
    let dir = temp_dir("stalled");
    let raw = dir.join("take.raw");
    fifo(&raw);
    let mut s = settings(&dir.join("take.bvh"));
    s.raw = Some(raw.clone());
    s.existing = mocap_record::Existing::Replace;
    s.stop_timeout = Duration::from_millis(300);
    let recorder = Recorder::start(s.clone()).unwrap();
    let started = Instant::now();
    let err = recorder.finish().unwrap_err();
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
    assert!(matches!(err, RecordError::StopTimedOut { .. }), "{err}");
    assert!(err.to_string().contains("take.bvh.journal"), "{err}");
    // Dropping is bounded the same way.
    let mut s2 = s;
    s2.bvh = dir.join("second.bvh");
    let recorder = Recorder::start(s2).unwrap();
    let started = Instant::now();
    drop(recorder);
    assert!(started.elapsed() < Duration::from_secs(5));
    // One reader unblocks both writers (each blocked opening the pipe), so they end.
    drain_fifo(&raw).join().unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
}

/// An existing journal path is never replaced, and the refusal says what is there: an
/// unfinished take's journal (recover it), or a file that is no journal at all.
#[test]
fn an_existing_journal_path_is_refused_with_what_is_there() {
    let dir = temp_dir("existing_journal");
    let s = settings(&dir.join("take.bvh"));
    let journal = s.journal_path();
    std::fs::write(&journal, "my notes, not a journal\n").unwrap();
    let err = s.check_paths(&[], &[]).unwrap_err().to_string();
    assert!(
        err.contains("a file that is not a journal is already there"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(&journal).unwrap(),
        "my notes, not a journal\n"
    );
    std::fs::write(
        &journal,
        format!("{}\nv1\n", mocap_record::journal::JOURNAL_MAGIC),
    )
    .unwrap();
    let err = s.check_paths(&[], &[]).unwrap_err().to_string();
    assert!(err.contains("recover it with `mocap recover`"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
