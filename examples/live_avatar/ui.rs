//! The egui panels and keyboard shortcuts. Every button sends the same message a script
//! or the smoke test would (`StartCalibration`, `ResetHeading`, `ResetActorPosition`,
//! `StartRecording`, ...).

use crate::avatar::AvatarRoot;
use crate::scene::ViewMode;
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPrimaryContextPass, egui};
use bevy_mocap::playback::BvhPlayback;
use bevy_mocap::prelude::*;
use bevy_mocap::recording::{ActiveRecording, RecoverableTakes};
use mocap_core::frames::ZUP_TO_YUP;
use mocap_core::solve::CalibrationPhase;
use std::path::PathBuf;

pub struct UiPlugin;

impl Plugin for UiPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<UiState>()
            .add_systems(EguiPrimaryContextPass, panels)
            .add_systems(Update, (shortcuts, frame_time))
            .add_observer(|e: On<CalibrationStarted>, mut ui: ResMut<UiState>| {
                ui.calibration = format!("calibrating {}", e.entity)
            })
            .add_observer(|e: On<CalibrationFinished>, mut ui: ResMut<UiState>| {
                ui.calibration = format!("calibrated ({:?})", e.method)
            })
            .add_observer(|e: On<CalibrationFailed>, mut ui: ResMut<UiState>| {
                ui.calibration = format!("failed: {}", e.error)
            })
            .add_observer(|e: On<HeadingReset>, mut ui: ResMut<UiState>| {
                ui.calibration = format!("heading reset on {} sensors", e.sensors)
            })
            .add_observer(|e: On<RecordingStarted>, mut ui: ResMut<UiState>| {
                ui.recording = format!("recording (journal {})", e.journal.display())
            })
            .add_observer(|e: On<RecordingFinished>, mut ui: ResMut<UiState>| {
                ui.recording = format!("wrote {} ({} frames)", e.path.display(), e.frames)
            })
            .add_observer(|e: On<RecordingFailed>, mut ui: ResMut<UiState>| {
                ui.recording = format!("failed: {}", e.error)
            })
            .add_observer(|e: On<RigTakeWritten>, mut ui: ResMut<UiState>| {
                ui.recording = format!(
                    "wrote {} on the character's skeleton ({} frames)",
                    e.path.display(),
                    e.frames
                )
            });
    }
}

/// What the panels remember between frames.
#[derive(Resource)]
pub struct UiState {
    pub calibration: String,
    pub recording: String,
    pub take_name: String,
    pub fps: f64,
    pub recording_started: Option<f64>,
    pub playback_path: String,
    pub playback_error: String,
    pub ports: Vec<mocap_ingest::discovery::PortInfo>,
    pub frame_ms: f64,
    /// The part of the window the panels leave free, in egui points, and the points'
    /// size in pixels: the 3D view is fitted into it (`scene::fit_viewer_viewport`), so
    /// the avatar is never behind a panel.
    pub free_rect: Option<(egui::Rect, f32)>,
}

impl Default for UiState {
    fn default() -> Self {
        UiState {
            calibration: "not calibrated".into(),
            recording: String::new(),
            take_name: "take1.bvh".into(),
            fps: 100.0,
            recording_started: None,
            playback_path: crate::assets_dir()
                .join("clips/cmu_131_01.bvh")
                .to_string_lossy()
                .into_owned(),
            playback_error: String::new(),
            ports: mocap_ingest::discovery::list_ports(),
            frame_ms: 0.0,
            free_rect: None,
        }
    }
}

fn frame_time(time: Res<Time<Real>>, mut ui: ResMut<UiState>) {
    let ms = time.delta_secs_f64() * 1000.0;
    ui.frame_ms = if ui.frame_ms == 0.0 {
        ms
    } else {
        ui.frame_ms * 0.95 + ms * 0.05
    };
}

/// Requests the UI and the keyboard share.
pub fn toggle_recording(
    commands: &mut Commands,
    actor: Entity,
    recording: bool,
    ui: &mut UiState,
    args: &crate::Args,
    now: f64,
) {
    if recording {
        commands.write_message(StopRecording { actor });
        ui.recording_started = None;
    } else {
        let _ = std::fs::create_dir_all(&args.recordings);
        // Never replace an earlier take: `take1.bvh` taken means `take1-2.bvh`, and so on.
        ui.take_name = free_take_name(&args.recordings, &ui.take_name);
        let path = args.recordings.join(&ui.take_name);
        commands.write_message(StartRecording {
            actor,
            path,
            fps: ui.fps,
            raw: None,
            // With a glTF character, also write the take on its own skeleton.
            rig_bvh: args.character.is_some().then(|| {
                args.recordings
                    .join(&ui.take_name)
                    .with_extension("rig.bvh")
            }),
            overwrite: false,
        });
        ui.recording_started = Some(now);
    }
}

/// `name` if no take (nor its journal or rig take) uses it in `dir`, else the first free
/// `stem-N.ext`.
fn free_take_name(dir: &std::path::Path, name: &str) -> String {
    let taken = |n: &str| {
        let p = dir.join(n);
        p.exists()
            || p.with_extension("rig.bvh").exists()
            || dir.join(format!("{n}.journal")).exists()
    };
    if !taken(name) {
        return name.to_owned();
    }
    let path = std::path::Path::new(name);
    let stem = path
        .file_stem()
        .map_or("take".into(), |s| s.to_string_lossy());
    let ext = path
        .extension()
        .map_or("bvh".into(), |s| s.to_string_lossy());
    (2..)
        .map(|n| format!("{stem}-{n}.{ext}"))
        .find(|n| !taken(n))
        .unwrap_or_else(|| name.to_owned())
}

#[allow(clippy::too_many_arguments)] // a Bevy system: each argument is a query or resource
fn shortcuts(
    keys: Res<ButtonInput<KeyCode>>,
    mut commands: Commands,
    mut mode: ResMut<ViewMode>,
    avatar: Query<(
        &AvatarRoot,
        Option<&ActiveRecording>,
        Option<&mut BvhPlayback>,
    )>,
    mut ui: ResMut<UiState>,
    args: Res<crate::Args>,
    time: Res<Time<Real>>,
    mut contexts: EguiContexts,
) {
    if contexts
        .ctx_mut()
        .is_ok_and(|c| c.egui_wants_keyboard_input())
    {
        return;
    }
    let Ok((root, rec, _)) = avatar.single() else {
        return;
    };
    if keys.just_pressed(KeyCode::KeyK) {
        commands.write_message(StartCalibration { actor: root.actor });
    }
    if keys.just_pressed(KeyCode::KeyH) {
        commands.write_message(ResetHeading { actor: root.actor });
    }
    if keys.just_pressed(KeyCode::KeyP) {
        crate::avatar::reset_position(&mut commands, root.actor);
    }
    if keys.just_pressed(KeyCode::KeyR) {
        toggle_recording(
            &mut commands,
            root.actor,
            rec.is_some(),
            &mut ui,
            &args,
            time.elapsed_secs_f64(),
        );
    }
    if keys.just_pressed(KeyCode::KeyC) {
        *mode = match *mode {
            ViewMode::ThirdPerson => ViewMode::FirstPerson,
            ViewMode::FirstPerson => ViewMode::ThirdPerson,
        };
    }
}

/// A stick figure of the pose the person should hold.
fn silhouette(ui: &mut egui::Ui, ski: bool) {
    let (rect, _) = ui.allocate_exact_size(egui::vec2(120.0, 130.0), egui::Sense::hover());
    let p = ui.painter();
    let s = egui::Stroke::new(3.0, egui::Color32::from_rgb(230, 200, 120));
    let at = |x: f32, y: f32| rect.center() + egui::vec2(x, y);
    let (hip, neck, head) = if ski {
        (at(-6.0, 20.0), at(6.0, -22.0), at(12.0, -38.0))
    } else {
        (at(0.0, 15.0), at(0.0, -28.0), at(0.0, -44.0))
    };
    p.circle_stroke(head, 9.0, s);
    p.line_segment([hip, neck], s);
    if ski {
        for dx in [-4.0, 4.0] {
            p.line_segment([neck, at(6.0 + dx, 18.0)], s); // arms hang down
            p.line_segment([hip, at(10.0 + dx, 38.0)], s); // knees forward
            p.line_segment([at(10.0 + dx, 38.0), at(0.0 + dx, 60.0)], s);
        }
    } else {
        p.line_segment([at(-55.0, -26.0), at(55.0, -26.0)], s); // arms out
        p.line_segment([hip, at(-10.0, 60.0)], s);
        p.line_segment([hip, at(10.0, 60.0)], s);
    }
}

/// A small dial of a sensor's orientation: its x axis (red) and z axis (blue) in the
/// Bevy world, seen from the front.
/// The bone drop-down of a SlimeVR sensor: "(none)" or any bone of the skeleton.
fn slime_bone_picker(
    ui: &mut egui::Ui,
    key: mocap_core::solve::SensorKey,
    sensor: mocap_ingest::slimevr::SlimeSensorId,
    skeleton: &mocap_core::skeleton::Skeleton,
    slime: &mut crate::live_sources::SlimeAssignments,
) {
    let current = slime.bone(sensor);
    let mut chosen = current;
    egui::ComboBox::from_id_salt(("slimevr_bone", key.link, key.id.0))
        .selected_text(current.map_or("(none)".to_owned(), |j| j.to_string()))
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut chosen, None, "(none)");
            for bone in skeleton.bones() {
                ui.selectable_value(&mut chosen, Some(bone.joint), bone.joint.to_string());
            }
        })
        .response
        .on_hover_text(format!("SlimeVR sensor {sensor}"));
    if chosen != current {
        slime.assign(sensor, chosen);
    }
}

fn orientation_dial(ui: &mut egui::Ui, q: Option<Quat>) {
    let (rect, _) = ui.allocate_exact_size(egui::vec2(22.0, 22.0), egui::Sense::hover());
    let p = ui.painter();
    p.circle_stroke(
        rect.center(),
        10.0,
        egui::Stroke::new(1.0, egui::Color32::GRAY),
    );
    if let Some(q) = q {
        let q = ZUP_TO_YUP * q;
        for (axis, color) in [
            (Vec3::X, egui::Color32::from_rgb(230, 80, 80)),
            (Vec3::Z, egui::Color32::from_rgb(90, 140, 240)),
        ] {
            let v = q * axis;
            p.line_segment(
                [rect.center(), rect.center() + egui::vec2(v.x, -v.y) * 9.0],
                egui::Stroke::new(2.0, color),
            );
        }
    }
}

/// The avatar with everything the panels show about it.
type AvatarQuery<'w, 's> = Query<
    'w,
    's,
    (
        &'static AvatarRoot,
        &'static MocapActor,
        Option<&'static CalibrationInProgress>,
        Option<&'static ActiveRecording>,
        Option<&'static mut BvhPlayback>,
        Option<&'static ActorHeading>,
    ),
>;

#[allow(clippy::too_many_arguments)] // a Bevy system: each argument is a query or resource
fn panels(
    mut contexts: EguiContexts,
    mut commands: Commands,
    mut ui_state: ResMut<UiState>,
    readings: Res<SensorReadings>,
    mut links: ResMut<MocapLinks>,
    mut avatar: AvatarQuery,
    recoverable: Option<Res<RecoverableTakes>>,
    args: Res<crate::Args>,
    time: Res<Time<Real>>,
    app_time: Res<Time>,
    mode: Res<ViewMode>,
    mut slime: Option<ResMut<crate::live_sources::SlimeAssignments>>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut viewport_ui = egui::Ui::new(
        ctx.clone(),
        "viewport".into(),
        egui::UiBuilder::new()
            .layer_id(egui::LayerId::background())
            .max_rect(ctx.viewport_rect()),
    );
    let Ok((root, actor, calibrating, recording, mut playback, heading)) = avatar.single_mut()
    else {
        return Ok(());
    };
    let now = app_time.elapsed_secs_f64();
    let ui_state = &mut *ui_state;

    egui::Panel::top("top").show(&mut viewport_ui, |ui| {
        ui.horizontal(|ui| {
            ui.strong("bevy_mocap live avatar");
            ui.separator();
            ui.label(format!(
                "frame {:.1} ms ({:.0} fps)",
                ui_state.frame_ms,
                1000.0 / ui_state.frame_ms.max(0.01)
            ));
            ui.separator();
            ui.label(match *mode {
                ViewMode::ThirdPerson => {
                    "third person (C: first person; right-drag: orbit, wheel: zoom)"
                }
                ViewMode::FirstPerson => "first person (C: third person)",
            });
            ui.separator();
            ui.label(
                "keys: K calibrate · H heading reset · P reset position · R record · C camera",
            );
        });
    });

    egui::Panel::left("sensors")
        .default_size(400.0)
        .show(&mut viewport_ui, |ui| {
            ui.heading("Sensors");
            // Samples the serial links' plausibility gates rejected (norm, rate of turn,
            // off path, unconfirmed), per sensor.
            let rejected: Vec<(u16, mocap_core::sample::SensorId, u64)> = links
                .serial_stats()
                .into_iter()
                .flat_map(|(link, stats)| {
                    stats
                        .sensors
                        .into_iter()
                        .map(move |s| (link, s.id, s.errors.implausible()))
                })
                .collect();
            // SlimeVR sensors carry no per-sample sequence: their losses are counted by
            // the server from packet numbers, per (tracker, IMU).
            let slime_missed: Vec<(mocap_core::solve::SensorKey, u64)> = links
                .slimevr_stats()
                .map(|stats| {
                    stats
                        .trackers
                        .iter()
                        .flat_map(|t| &t.sensors)
                        .filter_map(|s| {
                            links
                                .slimevr_trackers()
                                .iter()
                                .find(|(mac, _)| *mac == s.id.mac)
                                .map(|&(_, link)| {
                                    let id = mocap_core::sample::SensorId(s.id.imu);
                                    (mocap_core::solve::SensorKey { link, id }, s.missed)
                                })
                        })
                        .collect()
                })
                .unwrap_or_default();
            egui::Grid::new("sensor_table")
                .striped(true)
                .show(ui, |ui| {
                    for h in [
                        "sensor", "bone", "link", "Hz", "drops", "rejected", "seen", "noise",
                        "heading", "orient.",
                    ] {
                        ui.strong(h);
                    }
                    ui.end_row();
                    for (key, s) in readings.iter() {
                        let color = if s.stale {
                            egui::Color32::from_rgb(240, 90, 80)
                        } else {
                            ui.visuals().text_color()
                        };
                        let bone = actor
                            .map
                            .binding(key)
                            .map_or("(unmapped)".to_owned(), |b| b.joint.to_string());
                        ui.colored_label(color, key.id.to_string());
                        // A SlimeVR sensor's bone is chosen here (saved to the map file).
                        match (links.slimevr_sensor(key), slime.as_deref_mut()) {
                            (Some(sensor), Some(slime)) => {
                                slime_bone_picker(ui, key, sensor, &actor.skeleton, slime)
                            }
                            _ => {
                                ui.colored_label(color, bone);
                            }
                        }
                        ui.colored_label(color, &s.link_name);
                        ui.colored_label(color, format!("{:.0}", s.rate_hz));
                        let slime_drops = slime_missed
                            .iter()
                            .find(|(k, _)| *k == key)
                            .map_or(0, |&(_, n)| n);
                        ui.colored_label(color, format!("{}", s.missed + s.rejected + slime_drops));
                        let gated = rejected
                            .iter()
                            .find(|&&(l, id, _)| l == key.link && id == key.id)
                            .map_or(0, |&(_, _, n)| n);
                        ui.colored_label(color, format!("{gated}"));
                        ui.colored_label(
                            color,
                            if s.stale {
                                format!("{:.1} s ago", now - s.last_seen)
                            } else {
                                format!("{:.0} ms", (now - s.last_seen) * 1000.0)
                            },
                        );
                        // A fused sensor's reading noise, as the smoothing measures it.
                        match links.reading_noise_deg(key) {
                            Some(n) => ui.colored_label(color, format!("{n:.2}°")).on_hover_text(
                                "reading noise (σ per axis) the smoothing measures from the \
                                 readings; a quieter sensor is smoothed less",
                            ),
                            // A raw sensor whose gyro reached its range: say so here.
                            None if s.gyro_clipped > 0 => ui
                                .colored_label(
                                    egui::Color32::from_rgb(230, 160, 60),
                                    format!("clip {}×", s.gyro_clipped),
                                )
                                .on_hover_text(format!(
                                    "the gyro reached its full-scale range {} time(s): the \
                                     sensor turned faster than it measures, and its heading \
                                     may be off since; calibrate again (K) to set it",
                                    s.gyro_clipped
                                )),
                            None => ui.colored_label(color, "–").on_hover_text(
                                "raw sensor (fused on the host, not smoothed again), \
                                 smoothing off, or not measured yet",
                            ),
                        };
                        // The heading correction of this sensor's segment: the turn
                        // applied, the drift rate it cancels, how well the body's
                        // constraints see it, whether it is held at rest, and whether its
                        // heading, lost when its gyro clipped, is being found again.
                        let correction = actor.map.binding(key).and_then(|b| {
                            heading.and_then(|h| h.corrections().find(|c| c.joint == b.joint))
                        });
                        match correction {
                            Some(c) => ui
                                .colored_label(
                                    color,
                                    format!(
                                        "{:+.1}°{}{}",
                                        // Rounded first: a hair below 0 shows as +0.0,
                                        // not -0.0.
                                        (c.angle.to_degrees() * 10.0).round() / 10.0 + 0.0,
                                        if c.at_rest { " ·" } else { "" },
                                        if c.reanchoring { " 🔄" } else { "" }
                                    ),
                                )
                                .on_hover_text(format!(
                                    "heading correction {:+.2}°, cancelling {:+.2}°/min of \
                                     drift; confidence {:.0}% (how well hinges, posture and \
                                     rest see this sensor){}{}",
                                    c.angle.to_degrees(),
                                    c.rate.to_degrees() * 60.0,
                                    c.confidence * 100.0,
                                    if c.at_rest {
                                        "; at rest: heading held"
                                    } else {
                                        ""
                                    },
                                    if c.reanchoring {
                                        "; its gyro clipped: heading being found again from \
                                         the body"
                                    } else {
                                        ""
                                    }
                                )),
                            None => ui.colored_label(color, "–"),
                        };
                        orientation_dial(ui, s.latest.map(|l| l.orientation));
                        ui.end_row();
                    }
                });
            if readings.iter().next().is_none() {
                ui.label("no sensor data yet");
            }
            if let Some(slime) = &slime {
                let listening = links
                    .slimevr_addr()
                    .map_or("not listening".to_owned(), |a| format!("UDP {a}"));
                ui.label(format!(
                    "SlimeVR: {listening}, {} trackers · map: {} (recalibrate after a change)",
                    links.slimevr_trackers().len(),
                    if slime.status.is_empty() {
                        "not saved yet"
                    } else {
                        &slime.status
                    }
                ));
            }
            for e in links.source_errors() {
                ui.colored_label(egui::Color32::from_rgb(240, 90, 80), e);
            }
            ui.separator();
            ui.heading("Serial ports");
            if ui.button("refresh").clicked() {
                ui_state.ports = mocap_ingest::discovery::list_ports();
            }
            let open: Vec<(u16, String)> = links
                .serial_links()
                .into_iter()
                .map(|(l, p)| (l, p.to_owned()))
                .collect();
            for port in ui_state.ports.clone() {
                ui.horizontal(|ui| {
                    ui.label(format!("{} ({})", port.path, port.kind.name()));
                    // An FTDI adapter's latency timer holds every reading back by up to
                    // that long (docs/HARDWARE.md says how to set 1 ms).
                    if let Some(t) = port
                        .latency_timer
                        .filter(|&t| t > mocap_ingest::discovery::LATENCY_TIMER_LIMIT)
                    {
                        ui.colored_label(
                            egui::Color32::from_rgb(240, 180, 60),
                            format!("holds readings {} ms", t.as_millis()),
                        )
                        .on_hover_text(mocap_ingest::discovery::latency_timer_hint(&port.path, t));
                    }
                    match open.iter().find(|(_, p)| *p == port.path) {
                        Some(&(link, _)) => {
                            if ui.button("disconnect").clicked() {
                                links.disconnect_serial(link);
                            }
                        }
                        None => {
                            if ui.button("connect").clicked() {
                                links.connect_serial(&port.path, args.baud, args.protocol);
                            }
                        }
                    }
                });
            }
        });

    egui::Panel::right("controls")
        .default_size(280.0)
        .show(&mut viewport_ui, |ui| {
            ui.heading("Calibration");
            match calibrating.map(CalibrationInProgress::phase) {
                Some(CalibrationPhase::Countdown { remaining }) => {
                    ui.label("Stand in a T-pose: arms straight out, look ahead");
                    ui.label(
                        egui::RichText::new(format!("{}", remaining.ceil() as i64))
                            .size(56.0)
                            .strong(),
                    );
                    silhouette(ui, false);
                }
                Some(CalibrationPhase::CaptureTPose { .. }) => {
                    ui.label(egui::RichText::new("Hold still…").size(28.0));
                    silhouette(ui, false);
                }
                Some(CalibrationPhase::MoveToSecondPose | CalibrationPhase::Settle) => {
                    ui.label(egui::RichText::new("Now the ski pose").size(24.0));
                    ui.label(
                        "arms straight down, knees bent forward, lean forward, then hold still",
                    );
                    silhouette(ui, true);
                }
                Some(CalibrationPhase::CaptureSecondPose { .. }) => {
                    ui.label(egui::RichText::new("Hold still…").size(28.0));
                    silhouette(ui, true);
                }
                Some(CalibrationPhase::Done) | None => {
                    ui.label(&ui_state.calibration);
                }
            }
            ui.horizontal(|ui| {
                if ui.button("Calibrate [K]").clicked() {
                    commands.write_message(StartCalibration { actor: root.actor });
                }
                if ui.button("Heading reset [H]").clicked() {
                    commands.write_message(ResetHeading { actor: root.actor });
                }
            });
            // Back to the room's centre (root motion drifts with the distance walked).
            if ui.button("Reset position [P]").clicked() {
                crate::avatar::reset_position(&mut commands, root.actor);
            }
            ui.separator();
            ui.heading("Recording");
            ui.horizontal(|ui| {
                ui.label("file");
                ui.text_edit_singleline(&mut ui_state.take_name);
            });
            ui.add(egui::Slider::new(&mut ui_state.fps, 24.0..=240.0).text("fps"));
            let label = if recording.is_some() {
                "Stop [R]"
            } else {
                "Record [R]"
            };
            if ui.button(label).clicked() {
                toggle_recording(
                    &mut commands,
                    root.actor,
                    recording.is_some(),
                    ui_state,
                    &args,
                    time.elapsed_secs_f64(),
                );
            }
            if let Some(r) = recording {
                let elapsed = ui_state
                    .recording_started
                    .map_or(0.0, |s| time.elapsed_secs_f64() - s);
                ui.label(format!(
                    "{}: {:.1} s, {} frames",
                    r.path().display(),
                    elapsed,
                    r.frames()
                ));
            }
            ui.label(&ui_state.recording);
            if let Some(rec) = &recoverable {
                for journal in &rec.0 {
                    ui.horizontal(|ui| {
                        ui.label(format!("unfinished: {}", journal.display()));
                        if ui.button("recover").clicked() {
                            let out = PathBuf::from(
                                journal
                                    .to_string_lossy()
                                    .trim_end_matches(".journal")
                                    .to_owned(),
                            );
                            // Refuses to replace a BVH already at that name (the message says so).
                            ui_state.recording = match mocap_record::recover::recover(
                                journal,
                                &out,
                                mocap_record::Existing::Refuse,
                            ) {
                                Ok(_) => format!("recovered {}", out.display()),
                                Err(e) => format!("recovery failed: {e}"),
                            };
                        }
                    });
                }
            }
            ui.separator();
            ui.heading("BVH playback");
            ui.text_edit_singleline(&mut ui_state.playback_path);
            match playback.as_deref_mut() {
                None => {
                    if ui.button("Play on the avatar").clicked() {
                        match BvhPlayback::load(
                            std::path::Path::new(&ui_state.playback_path),
                            &actor.skeleton,
                        ) {
                            Ok(p) => {
                                commands.entity(root.actor).insert(p);
                                ui_state.playback_error.clear();
                            }
                            Err(e) => ui_state.playback_error = e.to_string(),
                        }
                    }
                }
                Some(p) => {
                    let d = p.duration();
                    ui.add(egui::Slider::new(&mut p.time, 0.0..=d).text("s"));
                    ui.add(egui::Slider::new(&mut p.speed, -2.0..=2.0).text("speed"));
                    ui.checkbox(&mut p.looping, "loop");
                    ui.horizontal(|ui| {
                        if ui
                            .button(if p.speed == 0.0 { "play" } else { "pause" })
                            .clicked()
                        {
                            p.speed = if p.speed == 0.0 { 1.0 } else { 0.0 };
                        }
                        if ui.button("back to live").clicked() {
                            commands.entity(root.actor).remove::<BvhPlayback>();
                        }
                    });
                }
            }
            if !ui_state.playback_error.is_empty() {
                ui.colored_label(
                    egui::Color32::from_rgb(240, 90, 80),
                    &ui_state.playback_error,
                );
            }
        });
    // What the panels left: the 3D view goes there.
    ui_state.free_rect = Some((
        viewport_ui.available_rect_before_wrap(),
        ctx.pixels_per_point(),
    ));
    Ok(())
}
