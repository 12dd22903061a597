//! Opens the configured sources at startup and, every frame in `PreUpdate`, drains them
//! into [`SensorReadings`] and [`SensorSample`] messages. Raw sensors get their own host
//! filter, fed every sample in timestamp order.
//!
//! A source that cannot open (a SlimeVR port in use, an unreadable clip) is logged with
//! `error!` and listed in [`MocapLinks::source_errors`]; the others run. Serial links that
//! fail keep retrying (their link events are logged as they happen); SlimeVR trackers'
//! connections, silences and returns are logged the same way.

use crate::readings::{GyroClipped, SensorReadings, SensorSample, TimedOrientation, UnknownSensor};
use crate::sources::{ClipSource, MocapSource, SerialSource, SimulatedSuit};
use crate::{MocapConfig, MocapSettings};
use bevy_ecs::prelude::*;
use bevy_log::{error, info, warn};
use bevy_time::Time;
use mocap_core::fusion::HostFusion;
use mocap_core::fusion::gyro_clipped;
use mocap_core::glam::Quat;
use mocap_core::protocol::GateSettings;
use mocap_core::sample::{DecodedSample, Payload};
use mocap_core::sim::{ReceivedSuit, Suit, load_clip};
use mocap_core::solve::SensorKey;
use mocap_ingest::slimevr::{
    Mac, SlimeConfig, SlimeEvent, SlimeSensorId, SlimeServer, SlimeStats, TrackerEvent,
};
use mocap_ingest::{Ingest, IngestConfig, IngestEvent, LinkConfig, LinkEvent, LinkId};
use mocap_record::sensor_map::{MapEntry, SensorMapError, SlimeSensorName};
use std::net::SocketAddr;
use std::sync::Mutex;
use std::time::Instant;

/// The in-process simulated suit, received through a decoder and plausibility gates per
/// link as the serial link threads run them.
struct SimulatedLinks {
    stream: ReceivedSuit,
    first_link: u16,
    /// App time at which the suit started.
    started: Option<f64>,
}

/// One sample of this frame as it was decoded, with the orientation the plugin solved
/// with (`IDENTITY` for status reports, which carry none): what a raw take stores.
#[derive(Clone, Copy, Debug)]
pub(crate) struct DecodedReading {
    pub key: SensorKey,
    pub time: f64,
    pub orientation: Quat,
    pub sample: DecodedSample,
}

/// Every open source. Created at `Startup` from [`MocapConfig`].
#[derive(Resource)]
pub struct MocapLinks {
    ingest: Option<Ingest>,
    /// Serial link ids → link index.
    serial: Vec<(LinkId, u16)>,
    sim: Option<SimulatedLinks>,
    names: Vec<String>,
    epoch: Instant,
    /// Injected samples with their source time (`None`: the host time of the drain).
    injected: Vec<(u16, DecodedSample, Option<f64>)>,
    /// This frame's accepted samples as decoded, kept only while `keep_decoded` (a raw
    /// take is being recorded).
    decoded: Vec<DecodedReading>,
    keep_decoded: bool,
    /// One host filter per raw sensor (the same code the recorder's re-solve uses).
    fusion: Mutex<HostFusion>,
    /// The SlimeVR tracker server, if one is configured and listening.
    slime: Option<SlimeServer>,
    /// Whether a SlimeVR source is configured (maps may name trackers even if its port
    /// could not be bound).
    slime_configured: bool,
    /// SlimeVR tracker → link index, in the order they were named or discovered.
    slime_links: Vec<(Mac, u16)>,
    /// Sources that could not be opened, as messages for people.
    errors: Vec<String>,
}

impl MocapLinks {
    /// A calibration starts: serial links send the calibration call
    /// ([`mocap_ingest::Ingest::call_for_calibration`]: streaming sensors leave it unread;
    /// `mocap simulate --pty` does the calibration poses), SlimeVR trackers get a vibrate
    /// packet ([`SlimeServer::call_for_calibration`]: the firmware ignores it, `mocap
    /// simulate --slimevr` does the poses), and the built-in simulated actor moves into
    /// the T-pose and does the poses, as a person asked to would, unless it is in them
    /// already ([`mocap_core::sim::Timeline::recall`]). Every source is called, whichever
    /// actor calibrates: with two simulated performers on one source, calibrating one
    /// calls both.
    pub(crate) fn call_for_calibration(&mut self) {
        if let Some(ingest) = &self.ingest {
            ingest.call_for_calibration();
        }
        if let Some(slime) = &self.slime {
            slime.call_for_calibration();
        }
        if let Some(sim) = &mut self.sim
            && sim.stream.recall_prelude()
        {
            info!("mocap: the simulated actor moves into the T-pose for the calibration");
        }
    }

    /// Name of a link (port path, `sim/link0`, `injected/…`).
    pub fn link_name(&self, link: u16) -> Option<&str> {
        self.names.get(usize::from(link)).map(String::as_str)
    }

    /// Number of links.
    pub fn link_count(&self) -> usize {
        self.names.len()
    }

    /// Statistics of the serial links (bytes, reconnects, decode errors), if any.
    pub fn serial_stats(&self) -> Vec<(u16, mocap_ingest::LinkStats)> {
        let Some(ingest) = &self.ingest else {
            return Vec::new();
        };
        ingest
            .stats()
            .into_iter()
            .filter_map(|(id, s)| {
                self.serial
                    .iter()
                    .find(|(l, _)| *l == id)
                    .map(|&(_, idx)| (idx, s))
            })
            .collect()
    }

    /// A fused sensor's reading noise as the plugin's smoothing measures it, degrees (σ per
    /// axis); `None` for raw sensors, sensors not seen yet (or before three readings), or
    /// with smoothing off.
    pub fn reading_noise_deg(&self, key: SensorKey) -> Option<f32> {
        self.fusion
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .noise_deg(key)
    }

    /// The simulated suit, if one runs (its ground truth is what tests compare with).
    pub fn simulated_suit(&self) -> Option<&Suit> {
        self.sim.as_ref().map(|s| s.stream.suit())
    }

    /// App time at which the simulated suit started (its time 0), once it has.
    pub fn simulation_started_at(&self) -> Option<f64> {
        self.sim.as_ref().and_then(|s| s.started)
    }

    /// Adds a link for samples pushed with [`MocapLinks::inject`] (custom sources, tests);
    /// returns its index.
    pub fn add_injected_link(&mut self, name: impl Into<String>) -> u16 {
        self.names.push(name.into());
        (self.names.len() - 1) as u16
    }

    /// Opens a serial port while the app runs; returns its new link index. (Actor maps
    /// refer to link indices: bind the new sensors with a map that names this index.)
    pub fn connect_serial(
        &mut self,
        port: &str,
        baud: u32,
        protocol: mocap_core::protocol::Protocol,
    ) -> u16 {
        let index = self.names.len() as u16;
        let ingest = self
            .ingest
            .get_or_insert_with(|| Ingest::new(IngestConfig::default()));
        let id = ingest.add_link(
            LinkConfig::new(port)
                .with_baud(baud)
                .with_protocol(protocol),
        );
        self.serial.push((id, index));
        self.names.push(port.to_owned());
        index
    }

    /// Closes a serial link opened at startup or with [`MocapLinks::connect_serial`]; its
    /// index stays reserved (sensors on it turn stale). Returns `false` if `link` is not
    /// an open serial link.
    pub fn disconnect_serial(&mut self, link: u16) -> bool {
        let Some(i) = self.serial.iter().position(|&(_, l)| l == link) else {
            return false;
        };
        let (id, _) = self.serial.remove(i);
        self.ingest
            .as_mut()
            .is_some_and(|ingest| ingest.remove_link(id))
    }

    /// Link indices of the open serial links, with their port paths.
    pub fn serial_links(&self) -> Vec<(u16, &str)> {
        self.serial
            .iter()
            .map(|&(_, l)| (l, self.names[usize::from(l)].as_str()))
            .collect()
    }

    /// Queues a decoded sample as if it had just arrived on `link`; it is processed in the
    /// next `PreUpdate`, stamped with the host time of that moment.
    pub fn inject(&mut self, link: u16, sample: DecodedSample) {
        self.injected.push((link, sample, None));
    }

    /// Queues a decoded sample of `link` taken at `time` seconds on its source's clock
    /// (like the simulated suit's samples, which carry sensor time); it is processed in
    /// the next `PreUpdate`. For sources stepped by the app, e.g. several simulated
    /// performers in a benchmark or a test.
    pub fn inject_at(&mut self, link: u16, time: f64, sample: DecodedSample) {
        self.injected.push((link, sample, Some(time)));
    }

    /// Whether the drain keeps this frame's decoded samples ([`MocapLinks::decoded`]).
    pub(crate) fn keeps_decoded(&self) -> bool {
        self.keep_decoded
    }

    /// Keeps (or stops keeping) the decoded samples, from the next drain on.
    pub(crate) fn keep_decoded(&mut self, keep: bool) {
        self.keep_decoded = keep;
        if !keep {
            self.decoded = Vec::new();
        }
    }

    /// This frame's accepted samples (and status reports) as decoded, in the order of the
    /// [`SensorSample`] messages; empty unless kept.
    pub(crate) fn decoded(&self) -> &[DecodedReading] {
        &self.decoded
    }

    /// Where the SlimeVR tracker server listens (the actual port when 0 was configured),
    /// if it runs.
    pub fn slimevr_addr(&self) -> Option<SocketAddr> {
        self.slime.as_ref().map(SlimeServer::local_addr)
    }

    /// The SlimeVR server's statistics (trackers, sensors, packet losses, errors).
    pub fn slimevr_stats(&self) -> Option<SlimeStats> {
        self.slime.as_ref().map(SlimeServer::stats)
    }

    /// SlimeVR trackers with their link indices, in link order (named by the source or a
    /// map, or discovered).
    pub fn slimevr_trackers(&self) -> &[(Mac, u16)] {
        &self.slime_links
    }

    /// The key a SlimeVR sensor has (or will have when it sends): a new tracker gets the
    /// next link index now. `None` when no SlimeVR source is configured.
    pub fn slimevr_key(&mut self, sensor: SlimeSensorId) -> Option<SensorKey> {
        if !self.slime_configured {
            return None;
        }
        Some(SensorKey {
            link: slime_link(&mut self.slime_links, &mut self.names, sensor.mac),
            id: mocap_core::sample::SensorId(sensor.imu),
        })
    }

    /// The SlimeVR sensor behind `key`, if it is one.
    pub fn slimevr_sensor(&self, key: SensorKey) -> Option<SlimeSensorId> {
        self.slime_links
            .iter()
            .find(|&&(_, l)| l == key.link)
            .map(|&(mac, _)| SlimeSensorId { mac, imu: key.id.0 })
    }

    /// Makes a body map of a map file's entries, SlimeVR sensors (`slimevr = "MAC/IMU"`)
    /// given their keys ([`MocapLinks::slimevr_key`]: trackers not heard from yet get link
    /// indices now). Errors name the entry (a SlimeVR entry without a SlimeVR source).
    pub fn resolve_sensor_map(
        &mut self,
        entries: Vec<MapEntry>,
        path: &str,
    ) -> Result<mocap_core::solve::BodyMap, SensorMapError> {
        mocap_record::sensor_map::resolve_sensor_map(entries, path, |s: SlimeSensorName| {
            self.slimevr_key(SlimeSensorId {
                mac: Mac(s.mac),
                imu: s.imu,
            })
        })
    }

    /// Loads a sensor map file that may name SlimeVR sensors (see
    /// [`MocapLinks::resolve_sensor_map`]).
    pub fn load_sensor_map(
        &mut self,
        path: &std::path::Path,
    ) -> Result<mocap_core::solve::BodyMap, SensorMapError> {
        let entries = mocap_record::sensor_map::load_sensor_map_entries(path)?;
        self.resolve_sensor_map(entries, &path.display().to_string())
    }

    /// Sources that could not be opened at startup, as messages for people.
    pub fn source_errors(&self) -> &[String] {
        &self.errors
    }

    fn host_seconds(&self, t: Instant) -> f64 {
        t.saturating_duration_since(self.epoch).as_secs_f64()
    }
}

/// The link index of a SlimeVR tracker, adding a link for a new one.
fn slime_link(links: &mut Vec<(Mac, u16)>, names: &mut Vec<String>, mac: Mac) -> u16 {
    if let Some(&(_, l)) = links.iter().find(|(m, _)| *m == mac) {
        return l;
    }
    let link = names.len() as u16;
    names.push(format!("slimevr/{mac}"));
    links.push((mac, link));
    link
}

fn load_simulated(sim: &SimulatedSuit, first_link: u16) -> Result<SimulatedLinks, String> {
    let bytes: std::sync::Arc<[u8]> = match &sim.clip {
        ClipSource::Bytes(b) => b.clone(),
        ClipSource::File(path) => std::fs::read(path)
            .map_err(|e| format!("cannot read clip {}: {e}", path.display()))?
            .into(),
    };
    let (skeleton, clip) =
        load_clip(&bytes, sim.suit.body_height).map_err(|e| format!("clip: {e}"))?;
    let suit = Suit::new(sim.suit.clone(), skeleton, clip).map_err(|e| e.to_string())?;
    let stream = ReceivedSuit::new(
        suit,
        sim.protocol,
        sim.decimals,
        sim.faults,
        GateSettings::default(),
    )
    .map_err(|e| e.to_string())?;
    Ok(SimulatedLinks {
        stream,
        first_link,
        started: None,
    })
}

/// `Startup`: opens every configured source.
pub(crate) fn open_sources(mut commands: Commands, config: Res<MocapConfig>) {
    let mut fusion = HostFusion::new(config.fusion.default);
    fusion.set_smoothing(config.fusion.smoothing);
    for &(key, kind) in &config.fusion.per_sensor {
        fusion.set_kind_for(key, kind);
    }
    let mut links = MocapLinks {
        ingest: None,
        serial: Vec::new(),
        sim: None,
        names: Vec::new(),
        epoch: Instant::now(),
        injected: Vec::new(),
        decoded: Vec::new(),
        keep_decoded: false,
        fusion: Mutex::new(fusion),
        slime: None,
        slime_configured: false,
        slime_links: Vec::new(),
        errors: Vec::new(),
    };
    for source in &config.sources {
        match source {
            MocapSource::Serial(SerialSource {
                port,
                baud,
                protocol,
            }) => {
                let index = links.names.len() as u16;
                let ingest = links
                    .ingest
                    .get_or_insert_with(|| Ingest::new(IngestConfig::default()));
                let id = ingest.add_link(
                    LinkConfig::new(port.clone())
                        .with_baud(*baud)
                        .with_protocol(*protocol),
                );
                links.serial.push((id, index));
                links.names.push(port.clone());
                info!("mocap: reading {port} at {baud} baud ({})", protocol.name());
            }
            MocapSource::Simulated(sim) => {
                if links.sim.is_some() {
                    error!("mocap: only one simulated suit is supported; ignoring the second");
                    continue;
                }
                let first = links.names.len() as u16;
                match load_simulated(sim, first) {
                    Ok(s) => {
                        for l in 0..s.stream.stream().link_count() {
                            links.names.push(format!("sim/link{l}"));
                        }
                        info!(
                            "mocap: simulated suit with {} sensors on {} links",
                            s.stream.suit().sensors().len(),
                            s.stream.stream().link_count()
                        );
                        links.sim = Some(s);
                    }
                    Err(e) => {
                        error!("mocap: simulated suit not started: {e}");
                        links
                            .errors
                            .push(format!("simulated suit not started: {e}"));
                    }
                }
            }
            MocapSource::SlimeVr(slime) => {
                if links.slime_configured {
                    error!("mocap: only one SlimeVR server is supported; ignoring the second");
                    links
                        .errors
                        .push("only one SlimeVR server is supported; the second is ignored".into());
                    continue;
                }
                links.slime_configured = true;
                for &mac in &slime.trackers {
                    slime_link(&mut links.slime_links, &mut links.names, mac);
                }
                match SlimeServer::start(SlimeConfig::on_port(slime.port)) {
                    Ok(server) => {
                        info!(
                            "mocap: listening for SlimeVR trackers on UDP {}",
                            server.local_addr()
                        );
                        links.slime = Some(server);
                    }
                    Err(e) => {
                        error!("mocap: SlimeVR trackers cannot connect: {e}");
                        links
                            .errors
                            .push(format!("SlimeVR trackers cannot connect: {e}"));
                    }
                }
            }
        }
    }
    commands.insert_resource(links);
}

/// The once-per-occasion notices about sensors the drain sends.
#[derive(bevy_ecs::system::SystemParam)]
pub(crate) struct SensorNotices<'w> {
    unknown: MessageWriter<'w, UnknownSensor>,
    clipped: MessageWriter<'w, GyroClipped>,
}

/// `PreUpdate`: drains every source into the readings and the message stream, then
/// reports sensors no actor maps.
pub(crate) fn drain_sources(
    mut links: ResMut<MocapLinks>,
    mut readings: ResMut<SensorReadings>,
    mut samples: MessageWriter<SensorSample>,
    settings: Res<MocapSettings>,
    time: Res<Time>,
    actors: Query<&crate::actor::MocapActor>,
    notices: SensorNotices,
) {
    let SensorNotices {
        unknown,
        mut clipped,
    } = notices;
    let now = time.elapsed_secs_f64();
    for s in readings.states_mut() {
        s.this_frame.clear();
        s.specific_forces.clear();
    }
    readings.clipped_this_frame_mut().clear();
    let links = &mut *links;
    let host_now = links.host_seconds(Instant::now());
    let slime_samples = drain_slimevr(links);
    links.decoded.clear();
    let mut ctx = Ctx {
        decoded: links.keep_decoded.then_some(&mut links.decoded),
        readings: &mut readings,
        samples: &mut samples,
        names: &links.names,
        fusion: links.fusion.get_mut().unwrap_or_else(|p| p.into_inner()),
        now,
        clipped: &mut clipped,
    };

    if let Some(ingest) = &links.ingest {
        for event in ingest.receiver().try_iter() {
            match event {
                IngestEvent::Sample(s) => {
                    if let Some(&(_, link)) = links.serial.iter().find(|(id, _)| *id == s.link) {
                        // When it was taken: a binary sensor's own clock takes the
                        // link's jitter out (mocap_ingest::device_clock).
                        let t = s
                            .sample_time
                            .saturating_duration_since(links.epoch)
                            .as_secs_f64();
                        ctx.process(link, s.sample, t);
                    }
                }
                IngestEvent::Link(LinkEvent::Failed { error, .. }) => {
                    warn!("mocap: {error} (retrying)")
                }
                IngestEvent::Link(LinkEvent::Lost { error, .. }) => {
                    warn!("mocap: {error} (reconnecting)")
                }
                IngestEvent::Link(
                    LinkEvent::GarbageOnly { hint, .. } | LinkEvent::Buffered { hint, .. },
                ) => warn!("mocap: {hint}"),
                IngestEvent::Link(LinkEvent::Connected { link }) => {
                    info!("mocap: link {} connected", link.0)
                }
            }
        }
    }
    for (link, sample, t) in slime_samples {
        ctx.process(link, sample, t);
    }
    for (link, sample, time) in std::mem::take(&mut links.injected) {
        ctx.process(link, sample, time.unwrap_or(host_now));
    }
    if let Some(sim) = &mut links.sim {
        let started = *sim.started.get_or_insert(now);
        let sim_now = now - started;
        // Catch up at most two seconds per frame, so a long stall cannot snowball.
        let mut budget = (2.0 / sim.stream.suit().period()) as usize;
        while sim.stream.suit().time() <= sim_now + 1e-9
            && budget > 0
            && !sim.stream.suit().finished()
        {
            budget -= 1;
            let mut decoded = Vec::new();
            let t = sim.stream.tick(|l, r| {
                if let Ok(s) = r {
                    decoded.push((l, s));
                }
            });
            for (l, s) in decoded {
                ctx.process(sim.first_link + l, s, t);
            }
        }
    }
    let stale_after = settings.stale_after();
    for s in readings.states_mut() {
        s.refresh(now, stale_after);
    }
    report_unknown_sensors(&mut readings, &actors, unknown);
}

/// The SlimeVR server's queued samples with their links and host times (new trackers get
/// links), tracker events logged.
fn drain_slimevr(links: &mut MocapLinks) -> Vec<(u16, DecodedSample, f64)> {
    let Some(server) = &links.slime else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for event in server.receiver().try_iter() {
        match event {
            SlimeEvent::Sample(s) => {
                let link = slime_link(&mut links.slime_links, &mut links.names, s.sensor.mac);
                let t = s
                    .host_time
                    .saturating_duration_since(links.epoch)
                    .as_secs_f64();
                out.push((link, s.sample, t));
            }
            SlimeEvent::Tracker(TrackerEvent::Connected { mac, addr, again }) => {
                let link = slime_link(&mut links.slime_links, &mut links.names, mac);
                info!(
                    "mocap: SlimeVR tracker {mac} (link {link}) {} from {addr}",
                    if again { "reconnected" } else { "connected" }
                );
            }
            SlimeEvent::Tracker(TrackerEvent::Stale { mac }) => {
                warn!("mocap: SlimeVR tracker {mac} went silent")
            }
            SlimeEvent::Tracker(TrackerEvent::Returned { mac }) => {
                info!("mocap: SlimeVR tracker {mac} is back")
            }
            SlimeEvent::Tracker(TrackerEvent::Acceleration { .. }) => {}
        }
    }
    out
}

struct Ctx<'a, 'w, 'c> {
    readings: &'a mut SensorReadings,
    samples: &'a mut MessageWriter<'w, SensorSample>,
    names: &'a [String],
    fusion: &'a mut HostFusion,
    now: f64,
    /// Where decoded samples are kept, if they are.
    decoded: Option<&'a mut Vec<DecodedReading>>,
    /// Gyro bursts at the range, as they begin.
    clipped: &'a mut MessageWriter<'c, GyroClipped>,
}

impl Ctx<'_, '_, '_> {
    /// One decoded sample of `link` taken at source time `t`.
    fn process(&mut self, link: u16, sample: DecodedSample, t: f64) {
        let key = SensorKey {
            link,
            id: sample.sensor,
        };
        let names = self.names;
        let state = self.readings.entry(key, || {
            names
                .get(usize::from(link))
                .cloned()
                .unwrap_or_else(|| format!("link{link}"))
        });
        if let Payload::Status(_) = sample.payload {
            if let Some(d) = self.decoded.as_mut() {
                d.push(DecodedReading {
                    key,
                    // On the sensor's continued clock, as its orientations are.
                    time: t + state.clock_offset(),
                    orientation: Quat::IDENTITY,
                    sample,
                });
            }
            return;
        }
        let Some(t) = state.plausible_time(t, self.now) else {
            return;
        };
        state.raw |= matches!(sample.payload, Payload::Raw(_));
        // Fused readings through their smoother, raw ones through their host filter.
        let orientation = self.fusion.orientation(key, t, &sample);
        let clipped = matches!(sample.payload, Payload::Raw(imu) if gyro_clipped(&imu));
        if let Payload::Raw(imu) = sample.payload {
            let bursts = self.fusion.gyro_clip_bursts(key);
            if bursts > state.gyro_clipped {
                state.gyro_clipped = bursts;
                self.clipped.write(GyroClipped {
                    key,
                    range_dps: imu.gyro_range.full_scale_dps(),
                    bursts,
                });
                if mocap_core::fusion::host::clip_burst_worth_telling(bursts) {
                    warn!(
                        "mocap: {} sensor {}: the gyro reached its ±{:.0} °/s range (the sensor \
                         turned faster than it measures; burst {bursts}); its orientation is off \
                         for a few seconds, while the filter levels it again and the actor's \
                         heading correction finds its heading from the body",
                        state.link_name,
                        key.id,
                        imu.gyro_range.full_scale_dps()
                    );
                }
            }
        }
        match orientation.filter(|q| q.is_finite() && (q.length() - 1.0).abs() < 0.05) {
            Some(q) => {
                let sample_t = TimedOrientation {
                    time: t,
                    orientation: q.normalize(),
                };
                state.accept(sample_t, sample.sequence, self.now);
                if let Payload::Raw(imu) = sample.payload {
                    state
                        .specific_forces
                        .push((t, sample_t.orientation * imu.accel));
                }
                if let Some(d) = self.decoded.as_mut() {
                    d.push(DecodedReading {
                        key,
                        time: t,
                        orientation: sample_t.orientation,
                        sample,
                    });
                }
                self.samples.write(SensorSample {
                    key,
                    sample: sample_t,
                });
            }
            None => state.rejected += 1,
        }
        if clipped && !self.readings.clipped_this_frame().contains(&key) {
            self.readings.clipped_this_frame_mut().push(key);
        }
    }
}

/// `PreUpdate`, after draining: reports sensors no actor maps, once each (each sensor
/// is checked when it first appears while at least one actor exists).
fn report_unknown_sensors(
    readings: &mut SensorReadings,
    actors: &Query<&crate::actor::MocapActor>,
    mut unknown: MessageWriter<UnknownSensor>,
) {
    if actors.is_empty() {
        return;
    }
    let mut fresh = Vec::new();
    for (key, state) in readings.iter_mut() {
        if !state.mapping_checked {
            state.mapping_checked = true;
            if !actors.iter().any(|a| a.map.binding(key).is_some()) {
                fresh.push(key);
            }
        }
    }
    for key in fresh {
        if readings.report_unknown_once(key) {
            warn!("mocap: {key} is not mapped to any bone (check the actor's sensor map)");
            unknown.write(UnknownSensor { key });
        }
    }
}
