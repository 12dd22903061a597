//! The plausibility gates on the simulated suit performing the CMU clip (calibration
//! prelude, then a dance), ten sensors at 100 Hz in the text protocol with two decimals,
//! as the thesis' firmware sends: on a clean link they reject (almost) nothing; with one
//! bit flipped in 5 % or 20 % of the lines, every sample they accept is within a few
//! degrees of what the sensor sent. Run with `--nocapture` for the figures.

use mocap_core::frames::angle_between;
use mocap_core::protocol::{DecodeErrorKind, ErrorCounts, GateSettings, GatedDecoder, Protocol};
use mocap_core::sample::Payload;
use mocap_core::sim::{LinkFaults, Suit, SuitConfig, SuitStream, load_clip};

const CLIP: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/clips/cmu_131_01.bvh"
);

struct Outcome {
    sent: u64,
    accepted: u64,
    /// Accepted samples further than 1°, 3°, 6° from what the sensor sent.
    off: [u64; 3],
    worst_deg: f32,
    errors: ErrorCounts,
}

fn run(corrupt: f64, rate_hz: f64, gate: GateSettings) -> Outcome {
    run_on(Protocol::Text, 2, corrupt, rate_hz, gate)
}

fn run_on(
    protocol: Protocol,
    decimals: u8,
    corrupt: f64,
    rate_hz: f64,
    gate: GateSettings,
) -> Outcome {
    let bytes = std::fs::read(CLIP).unwrap_or_else(|e| panic!("{CLIP} (in the repo): {e}"));
    let config = SuitConfig {
        rate_hz,
        seed: 5,
        ..SuitConfig::default()
    };
    let (skeleton, clip) = load_clip(&bytes, config.body_height).unwrap();
    let suit = Suit::new(config, skeleton, clip).unwrap();
    let end = suit.timeline().duration();
    let faults = LinkFaults {
        corrupt_probability: corrupt,
        ..LinkFaults::default()
    };
    let mut stream = SuitStream::new(suit, protocol, decimals, faults).unwrap();
    let mut decoders: Vec<GatedDecoder> = (0..stream.link_count())
        .map(|_| GatedDecoder::new(protocol, gate))
        .collect();
    let mut links = Vec::new();
    let mut out = Outcome {
        sent: 0,
        accepted: 0,
        off: [0; 3],
        worst_deg: 0.0,
        errors: ErrorCounts::default(),
    };
    while stream.suit().time() < end {
        let t = stream.suit().time();
        links.iter_mut().for_each(Vec::clear);
        let sent: Vec<_> = stream.tick(&mut links).to_vec();
        out.sent += sent.len() as u64;
        for (link, bytes) in links.iter().enumerate() {
            decoders[link].feed(bytes, t, |r| {
                let Ok(s) = r else { return };
                let Payload::Orientation(q) = s.payload else {
                    return;
                };
                // What this sensor sent in this tick (a flipped id names no sent sample).
                let Some(truth) = sent
                    .iter()
                    .find(|x| mocap_core::sim::link_of(x.sensor) == (link, s.sensor))
                else {
                    out.off[2] += 1;
                    return;
                };
                let Payload::Orientation(want) = truth.sample.payload else {
                    return;
                };
                out.accepted += 1;
                let e = angle_between(q, want).to_degrees();
                out.worst_deg = out.worst_deg.max(e);
                for (n, limit) in out.off.iter_mut().zip([1.0, 3.0, 6.0]) {
                    *n += u64::from(e > limit);
                }
            });
        }
    }
    for d in &decoders {
        out.errors.merge(&d.errors());
    }
    out
}

fn show(label: &str, o: &Outcome) {
    println!(
        "{label}: {} sent, {} accepted; off >1°: {}, >3°: {}, >6°: {}; worst {:.2}°; rejected {:?}",
        o.sent,
        o.accepted,
        o.off[0],
        o.off[1],
        o.off[2],
        o.worst_deg,
        o.errors.nonzero().collect::<Vec<_>>()
    );
}

#[test]
fn a_clean_link_loses_almost_nothing_to_the_gates() {
    for rate in [100.0, 200.0] {
        let o = run(0.0, rate, GateSettings::default());
        show(&format!("clean, {rate} Hz"), &o);
        let gated = o.errors.implausible();
        assert_eq!(o.errors.unreadable(), 0);
        assert_eq!(
            o.off[1], 0,
            "a clean sample is its own truth up to rounding"
        );
        // The clip's hardest jerks exceed the path gate for a handful of samples (each
        // then costs one sample); the first two samples of each sensor are withheld.
        assert!(
            gated as f64 <= 1e-3 * o.sent as f64,
            "{gated} of {}",
            o.sent
        );
        assert_eq!(o.accepted, o.sent - 20 - gated);
    }
}

#[test]
fn precise_streams_lose_almost_nothing_to_the_sensors_noise_either() {
    // Four decimals, or the binary protocol's 16-bit quaternions: the rounding leaves the
    // allowance, and the sensor's own noise (the simulated DMP's 0.3° per axis, three
    // samples' worth in the path gate's prediction) must not read as corruption. It did:
    // 370 of the 17 280 at four decimals.
    for (protocol, decimals) in [(Protocol::Text, 4), (Protocol::Binary, 2)] {
        let o = run_on(protocol, decimals, 0.0, 100.0, GateSettings::default());
        show(
            &format!("clean, {protocol:?} ({decimals} decimals if text), 100 Hz"),
            &o,
        );
        let gated = o.errors.implausible();
        assert_eq!(o.errors.unreadable(), 0);
        assert!(
            gated as f64 <= 1e-3 * o.sent as f64,
            "{gated} of {}",
            o.sent
        );
    }
}

#[test]
fn accepted_samples_of_corrupted_links_are_within_a_few_degrees() {
    for corrupt in [0.05, 0.2] {
        let o = run(corrupt, 100.0, GateSettings::default());
        show(
            &format!(
                "{} % of the lines with a flipped bit, 100 Hz",
                corrupt * 100.0
            ),
            &o,
        );
        assert_eq!(o.off[2], 0, "accepted samples more than 6° off");
        assert!(
            o.off[1] as f64 <= 1e-3 * o.accepted as f64,
            "{} > 3°",
            o.off[1]
        );
        assert!(o.errors.get(DecodeErrorKind::OffPath) > 0);
        // A flipped bit costs its line (a flipped newline two); hardly anything more.
        assert!(o.accepted as f64 > (1.0 - 1.2 * corrupt) * o.sent as f64);
    }
}
