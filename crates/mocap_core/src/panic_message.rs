//! The text of a caught panic, for the worker threads (serial links, the recorder's
//! writer, rig-take conversion) that report a panic as an error instead of dying silently.

use std::any::Any;

/// The message of a panic payload from `std::panic::catch_unwind` (`panic!` with a string
/// literal or a format); a fixed text for any other payload.
pub fn panic_message(payload: &(dyn Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic without a message".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literal_and_formatted_panics_keep_their_text() {
        let caught = |f: fn()| std::panic::catch_unwind(f).unwrap_err();
        assert_eq!(panic_message(&*caught(|| panic!("boom"))), "boom");
        assert_eq!(panic_message(&*caught(|| panic!("boom {}", 7))), "boom 7");
        assert_eq!(
            panic_message(&*caught(|| std::panic::panic_any(3u8))),
            "panic without a message"
        );
    }
}
