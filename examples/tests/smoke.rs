//! Smoke tests of the examples as a person sees them: each runs under Xvfb with Mesa's
//! software Vulkan on the simulated suit, calibrates through the same message the UI
//! sends (`--calibrate-at`), saves two screenshots a second apart, and the test checks
//! that the character is in view (its pixels in the view's middle) and that its pose
//! changed between the two: the live avatar demo (the skin-coloured mannequin), and
//! `drive_character` and `layered` (the grey RiggedFigure, bound by `SceneRig`).
//!
//! Marked ignored by the build script where `xvfb-run` is missing; under `CI=true` it runs
//! (and fails without it).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// An example binary cargo built next to this test (`target/<profile>/examples/`).
fn example_binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent()
        .and_then(Path::parent)
        .unwrap()
        .join("examples")
        .join(name)
}

fn have(cmd: &str) -> bool {
    Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {cmd}"))
        .output()
        .is_ok_and(|o| o.status.success())
}

/// RGB pixels of a PNG screenshot.
fn load_rgb(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())),
    ));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let px = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (info.width as usize, info.height as usize, px)
}

/// The mannequin's skin: clearly orange (red > green > blue, red well above blue). The
/// room is grey, the mirror frame dark brown, the UI dark grey.
fn is_skin(p: [u8; 3]) -> bool {
    let [r, g, b] = p.map(i32::from);
    r > 90 && r > g && g > b && r - b > 50
}

/// Skin pixels in the middle of the 3D view (between the two side panels).
fn skin_mask(w: usize, h: usize, px: &[[u8; 3]]) -> Vec<bool> {
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            (x > w * 36 / 100 && x < w * 76 / 100 && y > h / 10 && y < h * 95 / 100)
                && is_skin(px[i])
        })
        .collect()
}

/// What an example run under Xvfb left: its two screenshots (decoded, same size) and its
/// output, with the context every failure message carries.
struct Run {
    width: usize,
    height: usize,
    first: Vec<[u8; 3]>,
    second: Vec<[u8; 3]>,
    log: String,
    context: String,
}

impl Run {
    /// How many pixels each screenshot has in `mask`, and how many changed between them.
    fn counts(
        &self,
        mask: impl Fn(usize, usize, &[[u8; 3]]) -> Vec<bool>,
    ) -> (usize, usize, usize) {
        let (ma, mb) = (
            mask(self.width, self.height, &self.first),
            mask(self.width, self.height, &self.second),
        );
        let count = |m: &[bool]| m.iter().filter(|&&x| x).count();
        let changed = ma.iter().zip(&mb).filter(|(x, y)| x != y).count();
        (count(&ma), count(&mb), changed)
    }
}

/// Runs an example under Xvfb, in a fresh folder of its own, with the automation flags
/// (calibrate at 0.3 s, a screenshot at `secs - 1` and one at exit, `extra` before them);
/// checks that it exited cleanly, calibrated and left both screenshots.
fn run_under_xvfb(name: &str, extra: &[&str], secs: u32) -> Run {
    assert!(
        have("xvfb-run"),
        "xvfb-run is required for the smoke tests (apt-get install xvfb xauth mesa-vulkan-drivers)"
    );
    let bin = example_binary(name);
    assert!(
        bin.exists(),
        "{} was not built (cargo test builds examples)",
        bin.display()
    );
    let dir = std::env::temp_dir().join(format!("{name}-smoke-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (dir.join("first.png"), dir.join("second.png"));
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let started = Instant::now();
    let out = Command::new("timeout")
        .args(["300", "xvfb-run", "-a", "-s", "-screen 0 1280x720x24"])
        .arg(&bin)
        .args(extra)
        .args(["--calibrate-at", "0.3", "--exit-after"])
        .arg(secs.to_string())
        .arg("--screenshot-at")
        .arg(format!("{}={}", secs - 1, a.display()))
        .arg("--screenshot")
        .arg(&b)
        .env("BEVY_ASSET_ROOT", &repo)
        .current_dir(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let context = format!(
        "{name}: screenshots in {}\nstdout:\n{stdout}\nstderr (tail):\n{}",
        dir.display(),
        stderr
            .lines()
            .rev()
            .take(40)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect::<Vec<_>>()
            .join("\n")
    );
    assert!(
        out.status.success(),
        "{name} failed ({:?} after {:?})\n{context}",
        out.status,
        started.elapsed()
    );
    let log = format!("{stdout}{stderr}");
    assert!(
        log.contains("calibration finished"),
        "{name} did not calibrate\n{context}"
    );
    assert!(a.exists() && b.exists(), "screenshots missing\n{context}");
    let (width, height, first) = load_rgb(&a);
    let (w2, h2, second) = load_rgb(&b);
    assert_eq!((width, height), (w2, h2), "{context}");
    Run {
        width,
        height,
        first,
        second,
        log,
        context,
    }
}

#[test]
#[cfg_attr(
    not(has_xvfb),
    ignore = "needs xvfb-run and Mesa (apt-get install xvfb xauth mesa-vulkan-drivers libxkbcommon-x11-0)"
)]
fn the_demo_shows_a_moving_calibrated_avatar() {
    let run = run_under_xvfb("live_avatar", &["--recordings", "recordings"], 16);
    let context = &run.context;
    let (na, nb, changed) = run.counts(skin_mask);
    println!(
        "avatar pixels {na} / {nb}, changed {changed}; frame stats: {}",
        run.log
            .lines()
            .find(|l| l.contains("frame time"))
            .unwrap_or("?")
    );
    assert!(
        na > 1500 && nb > 1500,
        "the avatar is not in view ({na} / {nb} skin pixels)\n{context}"
    );
    assert!(
        changed > 2000,
        "the pose did not change between the screenshots ({changed} pixels)\n{context}"
    );
}

/// The RiggedFigure's pixels: light grey (its untextured material under the light) on the
/// examples' dark background.
fn is_figure(p: [u8; 3]) -> bool {
    let [r, g, b] = p.map(i32::from);
    r > 110 && (r - g).abs() < 25 && (g - b).abs() < 25
}

/// The figure's pixels in the middle of the view.
fn figure_mask(w: usize, h: usize, px: &[[u8; 3]]) -> Vec<bool> {
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            x > w * 3 / 10 && x < w * 7 / 10 && y > h / 10 && is_figure(px[i])
        })
        .collect()
}

/// Runs an example showing the RiggedFigure and checks that it bound its rig, calibrated,
/// and shows a figure that moves.
fn run_example(name: &str, extra: &[&str], secs: u32) {
    let run = run_under_xvfb(name, extra, secs);
    let context = &run.context;
    assert!(
        run.log.contains("bound with"),
        "{name}: the rig was not bound\n{context}"
    );
    let (na, nb, changed) = run.counts(figure_mask);
    println!("{name}: figure pixels {na} / {nb}, changed {changed}");
    assert!(
        na > 3000 && nb > 3000,
        "{name}: the figure is not in view ({na} / {nb})\n{context}"
    );
    assert!(
        changed > 300,
        "{name}: the pose did not change ({changed} pixels)\n{context}"
    );
}

#[test]
#[cfg_attr(
    not(has_xvfb),
    ignore = "needs xvfb-run and Mesa (apt-get install xvfb xauth mesa-vulkan-drivers libxkbcommon-x11-0)"
)]
fn drive_character_binds_and_drives_the_bundled_figure() {
    run_example("drive_character", &[], 12);
}

#[test]
#[cfg_attr(
    not(has_xvfb),
    ignore = "needs xvfb-run and Mesa (apt-get install xvfb xauth mesa-vulkan-drivers libxkbcommon-x11-0)"
)]
fn layered_drives_the_upper_body_over_the_figures_clip() {
    run_example("layered", &["--weight", "1"], 12);
}
