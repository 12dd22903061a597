//! Parsers for the numbers on the command line: each value is range-checked where it is
//! parsed, so an absurd one (`--fps 1e-320`, `--duration 1e30`, `NaN`) is a usage error
//! (exit code 2, with the allowed range) before anything runs.

/// The longest duration any option takes: a week, in seconds.
pub const MAX_SECONDS: f64 = 7.0 * 24.0 * 3600.0;

fn number(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("`{s}` is not a finite number"))
    }
}

fn within(s: &str, lo: f64, hi: f64, unit: &str) -> Result<f64, String> {
    let v = number(s)?;
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be between {lo} and {hi}{unit}"))
    }
}

/// An output frame rate, frames per second.
pub fn fps(s: &str) -> Result<f64, String> {
    within(
        s,
        mocap_record::MIN_FPS,
        mocap_record::MAX_FPS,
        " frames per second",
    )
}

/// A positive duration of at most a week, seconds.
pub fn seconds(s: &str) -> Result<f64, String> {
    let v = number(s)?;
    if v > 0.0 && v <= MAX_SECONDS {
        Ok(v)
    } else {
        Err(format!(
            "must be more than 0 and at most {MAX_SECONDS} seconds (a week)"
        ))
    }
}

/// A duration of zero to a week, seconds.
pub fn non_negative_seconds(s: &str) -> Result<f64, String> {
    within(s, 0.0, MAX_SECONDS, " seconds")
}

/// A probability.
pub fn probability(s: &str) -> Result<f64, String> {
    within(s, 0.0, 1.0, "")
}

/// A simulated sensor's sample rate, Hz.
pub fn sample_rate(s: &str) -> Result<f64, String> {
    within(s, 1.0, 1000.0, " Hz")
}

/// Events per second (link outages).
pub fn per_second(s: &str) -> Result<f64, String> {
    within(s, 0.0, 100.0, " per second")
}

/// A link's largest delivery delay, milliseconds (up to the 250 ms a take's frames wait
/// for a late sensor).
pub fn delay_ms(s: &str) -> Result<f64, String> {
    within(s, 0.0, 250.0, " ms")
}

/// An actor's stature, metres.
pub fn stature(s: &str) -> Result<f32, String> {
    let range = mocap_core::skeleton::STATURE_RANGE_M;
    within(s, f64::from(*range.start()), f64::from(*range.end()), " m").map(|v| v as f32)
}

/// An angle of zero to 180 degrees.
pub fn degrees(s: &str) -> Result<f32, String> {
    within(s, 0.0, 180.0, "°").map(|v| v as f32)
}

/// A drift rate, degrees per minute.
pub fn degrees_per_minute(s: &str) -> Result<f32, String> {
    within(s, 0.0, 3600.0, " °/min").map(|v| v as f32)
}

/// A serial baud rate.
pub fn baud(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    if (300..=4_000_000).contains(&v) {
        Ok(v)
    } else {
        Err("must be between 300 and 4000000 baud".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_numbers_are_refused_with_the_range() {
        for bad in ["1e-320", "0", "-5", "NaN", "inf", "241", "x"] {
            assert!(fps(bad).is_err(), "--fps {bad}");
        }
        assert_eq!(fps("100"), Ok(100.0));
        for bad in ["1e30", "0", "-1", "NaN", "604801"] {
            assert!(seconds(bad).is_err(), "--duration {bad}");
        }
        assert_eq!(seconds("604800"), Ok(MAX_SECONDS));
        assert_eq!(non_negative_seconds("0"), Ok(0.0));
        assert!(probability("1.5").unwrap_err().contains("between 0 and 1"));
        assert!(baud("0").is_err() && baud("115200").is_ok());
        assert!(stature("100").is_err() && stature("1.8").is_ok());
    }
}
