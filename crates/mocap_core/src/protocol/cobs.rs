//! Consistent Overhead Byte Stuffing: removes every `0x00` from a frame so `0x00` can
//! delimit frames. Overhead: one byte per started 254 bytes (one byte for our frames).

/// Upper bound of the encoded size of `n` bytes (without the delimiter).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Appends the COBS encoding of `data` to `out` (no trailing delimiter).
pub fn encode(data: &[u8], out: &mut Vec<u8>) {
    let mut code_at = out.len();
    out.push(0);
    let mut code: u8 = 1;
    for &b in data {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
}

/// COBS stuffing was inconsistent: a zero byte inside, or a code running past the end.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CobsError;

/// Decodes one COBS block (delimiter already removed) into `out`, returning the length.
/// Fails on a zero byte inside the block, a code running past its end, or an `out` too small.
pub fn decode(encoded: &[u8], out: &mut [u8]) -> Result<usize, CobsError> {
    let mut read = 0;
    let mut write = 0;
    while read < encoded.len() {
        let code = encoded[read] as usize;
        let run = encoded.get(read + 1..read + code).ok_or(CobsError)?;
        if code == 0 || run.contains(&0) {
            return Err(CobsError);
        }
        out.get_mut(write..write + run.len())
            .ok_or(CobsError)?
            .copy_from_slice(run);
        write += run.len();
        read += code;
        if code != 0xFF && read < encoded.len() {
            *out.get_mut(write).ok_or(CobsError)? = 0;
            write += 1;
        }
    }
    Ok(write)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roundtrip(data: &[u8]) {
        let mut enc = Vec::new();
        encode(data, &mut enc);
        assert!(!enc.contains(&0), "encoded contains a zero: {enc:?}");
        assert!(enc.len() <= max_encoded_len(data.len()));
        let mut dec = vec![0; enc.len()];
        let n = decode(&enc, &mut dec).unwrap();
        assert_eq!(&dec[..n], data);
    }

    #[test]
    fn known_vectors() {
        let mut enc = Vec::new();
        encode(&[0x11, 0x22, 0x00, 0x33], &mut enc);
        assert_eq!(enc, [0x03, 0x11, 0x22, 0x02, 0x33]);
        enc.clear();
        encode(&[0x00], &mut enc);
        assert_eq!(enc, [0x01, 0x01]);
        enc.clear();
        encode(&[], &mut enc);
        assert_eq!(enc, [0x01]);
    }

    #[test]
    fn roundtrips_including_long_runs() {
        roundtrip(&[0, 0, 0]);
        roundtrip(&[1; 253]);
        roundtrip(&[1; 254]);
        roundtrip(&[1; 255]);
        let mixed: Vec<u8> = (0..600).map(|i| (i % 7) as u8).collect();
        roundtrip(&mixed);
    }

    #[test]
    fn rejects_inconsistent_blocks() {
        let mut out = [0u8; 16];
        assert_eq!(decode(&[0x05, 1, 2], &mut out), Err(CobsError));
        assert_eq!(decode(&[0x03, 1, 0, 2], &mut out), Err(CobsError));
        assert_eq!(decode(&[0x00], &mut out), Err(CobsError));
    }
}
