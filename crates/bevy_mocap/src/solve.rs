//! Per frame: solve each calibrated actor from the latest readings, then write its rig's
//! joint rotations (before transform propagation, so the frame's `GlobalTransform`s
//! already show this frame's samples).

use crate::actor::{ActorPose, MocapActor};
use crate::readings::SensorReadings;
use crate::rig::MocapRig;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use mocap_core::fusion::{FilterKind, filter_for};
use mocap_core::glam::Quat;
use mocap_core::skeleton::Joint;
use mocap_core::solve::flight::mass_share;
use mocap_core::solve::{BodyAcceleration, SolvedBody, fill_body, measure_segments};

/// Per-actor state of the rest-based heading hold ([`MocapActor::yaw_hold`]; the math is
/// `mocap_core::solve::yaw_hold`).
#[derive(Component, Default, Debug)]
pub struct YawHold(mocap_core::solve::YawHold);

/// Interval of the root solver's steps between app frames, seconds (sensor clock).
const ROOT_STEP: f64 = 0.01;
/// Longest stretch of samples replayed for the root solver in one app frame, seconds.
const MAX_CATCH_UP: f64 = 2.0;

/// Every live actor (not one playing a BVH) with its solver state.
type SolvedActors<'w, 's> = Query<
    'w,
    's,
    (
        &'static mut MocapActor,
        &'static mut ActorPose,
        &'static mut YawHold,
        Option<&'static mut crate::root::ActorRootMotion>,
        Option<&'static mut crate::heading::ActorHeading>,
        Option<&'static mut crate::root::ActorFreeFall>,
        Option<&'static mut crate::tilt::ActorAccelerationTilt>,
    ),
    Without<crate::playback::BvhPlayback>,
>;

/// `PostUpdate` ([`crate::MocapSystems::Solve`]): heading hold, then per actor the
/// measured segments, the tilt raw sensors' host filter has from the body's acceleration
/// taken out ([`crate::tilt::ActorAccelerationTilt`]), the heading correction
/// ([`crate::heading::ActorHeading`]), the body fill, and root motion
/// ([`crate::root::ActorRootMotion`]: where the body stands in the room; raw sensors'
/// accelerometers, through [`crate::root::ActorFreeFall`], tell it when the body is in
/// flight).
pub(crate) fn solve_actors(
    mut actors: SolvedActors,
    readings: Res<SensorReadings>,
    config: Option<Res<crate::MocapConfig>>,
) {
    let filter_of = |key| {
        config.as_ref().map_or(FilterKind::default(), |c| {
            filter_for(c.fusion.default, &c.fusion.per_sensor, key)
        })
    };
    for (mut actor, mut pose, mut hold, mut root, mut heading, mut free_fall, mut tilt) in
        &mut actors
    {
        if actor.yaw_hold {
            apply_yaw_hold(&mut actor, &mut hold, &readings);
        }
        let actor = &*actor;
        let Some(calibration) = &actor.calibration else {
            continue;
        };
        if let Some(f) = free_fall.as_mut() {
            for s in &calibration.sensors {
                if let Some(state) = readings.get(s.key) {
                    for &(t, force) in &state.specific_forces {
                        f.0.push(s.key, t, force, mass_share(s.joint));
                    }
                }
            }
        }
        // Once the actor has a raw sensor fused by a filter the tilt models, every
        // calibrated segment's site is followed (tracking is idempotent; an actor of
        // fused sensors pays nothing), and the tilt is taken out of those sensors.
        let mut tilt = tilt.as_mut().filter(|t| t.enabled);
        let mut modelled = [false; Joint::COUNT];
        if let Some(t) = &tilt {
            for s in &calibration.sensors {
                modelled[s.joint.index()] = readings.get(s.key).is_some_and(|state| state.raw)
                    && t.tilt.models(filter_of(s.key));
            }
        }
        if !modelled.contains(&true) {
            tilt = None;
        }
        if let Some(tilt) = tilt.as_mut() {
            for s in &calibration.sensors {
                tilt.tilt.track(s.joint);
            }
        }
        let mut accel_at = |t: f64| {
            free_fall
                .as_mut()
                .map_or(BodyAcceleration::default(), |f| f.0.at(t))
        };
        let previous = pose.time;
        pose.time = actor
            .clock(&readings)
            .map_or(pose.time, |t| t.max(pose.time));
        let now = pose.time;
        let solve = |t: Option<f64>,
                     heading: &mut Option<Mut<crate::heading::ActorHeading>>,
                     tilt: &Option<&mut Mut<crate::tilt::ActorAccelerationTilt>>|
         -> SolvedBody {
            let mut measured = match t {
                Some(t) => measure_segments(calibration, |k| readings.at(k, t)),
                None => measure_segments(calibration, |k| readings.latest(k)),
            };
            if let Some(tilt) = tilt {
                let heading = heading.as_ref();
                tilt.tilt.correct(&mut measured, |joint| {
                    modelled[joint.index()].then(|| {
                        heading
                            .and_then(|h| h.0.correction(joint))
                            .map_or(0.0, |c| c.angle)
                    })
                });
            }
            if let Some(h) = heading.as_mut() {
                // The corrector learns every ROOT_STEP of sensor time; a live frame sooner
                // than that after the last step only has the corrections applied.
                let at = t.unwrap_or(now);
                let due =
                    h.0.last_time()
                        .is_none_or(|last| at - last >= ROOT_STEP - 1e-9);
                if due {
                    h.0.apply(at, &mut measured);
                } else {
                    h.0.correct(at, &mut measured);
                }
            }
            fill_body(&actor.skeleton, measured)
        };
        // Steps are found, and headings corrected, from how the body moves between
        // frames, so both run at sensor rate whatever the app's frame rate: this frame's
        // samples are replayed at ROOT_STEP intervals (at most MAX_CATCH_UP seconds of
        // them) up to one step before the live frame, then the live frame (steps are at
        // most two ROOT_STEPs apart). A frame without a new sample repeats the time,
        // which gives the same root, feet and corrections again.
        let last = root.as_ref().and_then(|r| r.0.time()).or_else(|| {
            heading
                .as_ref()
                .filter(|_| previous > 0.0)
                .map(|_| previous)
        });
        if let Some(last) = last {
            let mut t = (last + ROOT_STEP).max(now - MAX_CATCH_UP);
            // Up to a step before the live frame: at an app rate near the sensor rate
            // the live frames alone are the steps.
            while t < now - ROOT_STEP + 1e-9 {
                let mut step = solve(Some(t), &mut heading, &tilt);
                if let Some(r) = root.as_mut() {
                    r.0.apply_with(t, &mut step, accel_at(t));
                }
                if let Some(tilt) = tilt.as_mut() {
                    tilt.tilt.observe(t, &step);
                }
                t += ROOT_STEP;
            }
        }
        let mut solved = solve(None, &mut heading, &tilt);
        if let Some(r) = root.as_mut() {
            r.0.apply_with(now, &mut solved, accel_at(now));
        }
        if let Some(tilt) = tilt.as_mut() {
            tilt.tilt.observe(now, &solved);
        }
        pose.solved = Some(solved);
    }
}

fn apply_yaw_hold(actor: &mut MocapActor, hold: &mut YawHold, readings: &SensorReadings) {
    let MocapActor {
        map, calibration, ..
    } = actor;
    let Some(calibration) = calibration.as_mut() else {
        return;
    };
    for b in &map.bindings {
        if let Some(latest) = readings.get(b.key).and_then(|state| state.latest) {
            hold.0
                .update(calibration, b.key, latest.orientation, latest.time);
        }
    }
}

/// `PostUpdate` ([`crate::MocapSystems::WritePose`]): writes joint rotations. Non-finite
/// rotations are never written (debug builds assert they cannot occur).
pub(crate) fn write_rigs(
    actors: Query<(&ActorPose, &MocapRig)>,
    mut transforms: Query<&mut Transform>,
    mut scratch: Local<Vec<(Entity, Quat)>>,
) {
    for (pose, rig) in &actors {
        let Some(solved) = &pose.solved else { continue };
        scratch.clear();
        rig.drive(&solved.world, &mut scratch);
        for &(entity, rotation) in scratch.iter() {
            let valid = rotation.is_finite() && rotation.is_normalized();
            debug_assert!(
                valid,
                "mocap: computed a non-unit rotation {rotation} for {entity}"
            );
            if !valid {
                continue;
            }
            if let Ok(mut t) = transforms.get_mut(entity) {
                t.rotation = rotation;
            }
        }
    }
}
