//! # mocap_record
//!
//! Recording motion-capture takes as BVH, Bevy-free, for the plugin and the `mocap` CLI.
//!
//! - **Sensor-timed frames.** The application pushes every reading with its sensor
//!   timestamp ([`Recorder::push`]); frames are made at exact times
//!   `take_start + k / fps` by slerp between the readings around them and solved with the
//!   calibration ([`FrameSampler`]), so a take stays correct however the application's own
//!   frame rate lags. Up to [`MAX_FPS`] frames per second, channel order configurable.
//! - **Nothing on the caller's thread.** A push is a `Vec` push; [`Recorder::end_frame`]
//!   is one channel send per application frame. Resampling, solving and all disk I/O run
//!   on the writer thread.
//! - **Crash-safe.** Frames go to a [journal] as they are made, handed to the OS
//!   every 250 ms and synced about once a second; a normal stop writes the BVH atomically
//!   (temporary file + rename) and removes the journal; after a crash [`recover()`] turns
//!   the journal into the BVH. A write error (disk full, unwritable path) stops the take
//!   with [`RecorderEvent::Failed`] naming the journal that keeps what was recorded.
//! - **Raw takes.** Optionally every sample as it arrived ([raw]), so
//!   [`resolve()`] can solve the take again with another calibration, filter or rate.
//!
//! Times are seconds on the readings' clock (any monotonic clock, the same for every
//! sensor); orientations are `sensor → sensor-world` (Z-up), as `mocap_core::solve` takes
//! them; the BVH is the canonical skeleton in the Bevy world (Y up), metres and degrees.
//! See docs/RECORDING.md for the file formats.
//!
//! | module | what it holds |
//! |---|---|
//! | [`recorder`] | [`Recorder`], its settings, events and progress counters |
//! | [`sampler`] | [`FrameSampler`]: readings → poses at exact frame times |
//! | [`journal`] | the journal format, [`JournalReader`] |
//! | [`raw`] | the raw-take format, [`RawReader`] |
//! | [`gltf_out`] | takes as glTF 2.0 binary (`.glb`): skeleton nodes, skin, animation, the mannequin |
//! | [`recover`](mod@recover) | journal → BVH (or `.glb`) |
//! | [`resolve`](mod@resolve) | raw take → BVH, optionally with another calibration or filter |
//! | [`rig_take`] | a finished take written again on a driven rig's own skeleton, on its own thread |
//! | [`session`] | [`TakeSession`]: fusion, timed calibration, then recording, for headless takes |
//! | [`truth`] | scoring a simulated take against the clip it was recorded from (the truth report) |
//! | [`header`] | the text header both formats start with |
//! | [`record`] | the checksummed record framing both formats share |
//! | [`files`] | paths compared as files, refusing to replace what was not asked for, atomic writes |
//! | [`sensor_map`] | sensor → bone maps in TOML files |
//! | [`calibration_file`] | calibrations in TOML files |

mod bvh_out;
pub mod calibration_file;
mod crc32;
mod error;
pub mod files;
pub mod gltf_out;
pub mod header;
pub mod journal;
pub mod raw;
pub mod record;
pub mod recorder;
pub mod recover;
pub mod resolve;
pub mod rig_take;
pub mod sampler;
pub mod sensor_map;
pub mod session;
mod settings;
pub mod truth;
mod writer;

pub use error::{FormatError, RecordError};
pub use files::{Existing, PathError};
pub use gltf_out::{GlbError, GlbOptions};
pub use header::TakeLayout;
pub use journal::JournalReader;
pub use raw::{RawEvent, RawReader, RawSample};
pub use record::Tail;
pub use recorder::{Progress, Recorder, RecorderEvent, RecorderSettings, TakeSummary};
pub use recover::{Recovered, recover};
pub use resolve::{CalibrationChoice, ResolveOptions, Resolved, resolve};
pub use sampler::FrameSampler;
pub use session::{SessionEvent, TakeSession, TakeStart};
pub use truth::{TakeInfo, TruthError, TruthReport, TruthScores, score_take};

/// The default output frame rate, frames per second.
pub const DEFAULT_FPS: f64 = 100.0;

/// The highest output frame rate, frames per second.
pub const MAX_FPS: f64 = 240.0;

/// The lowest output frame rate, frames per second (a slower "take" is a mistake, and
/// `1 / fps` must stay a sane frame time).
pub const MIN_FPS: f64 = 1.0;
