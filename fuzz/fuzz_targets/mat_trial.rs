//! The BROAD `.mat` trial loader: any bytes fail with an error or give a trial whose
//! series all have the same length; never a panic, an out-of-bounds index or an
//! unbounded allocation (libFuzzer's -rss_limit_mb catches the latter).
#![no_main]

use libfuzzer_sys::fuzz_target;
use mocap_broad::Trial;

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = Trial::parse(std::path::Path::new("fuzz.mat"), data) {
        let n = t.len();
        assert!(t.accel.len() == n && t.mag.len() == n);
        assert!(t.reference.len() == n && t.movement.len() == n);
        assert!(t.rate_hz.is_finite() && t.rate_hz > 0.0);
    }
});
