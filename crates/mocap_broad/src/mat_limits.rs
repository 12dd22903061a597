//! Bounds on a MATLAB v5 file, checked before the `matfile` crate parses it.
//!
//! `matfile` trusts the file: it inflates zlib-compressed variables without a limit (a
//! few kilobytes can ask for gigabytes), multiplies a matrix's dimensions in `i32` (a
//! crafted `65536 × 65536` overflows: a panic in debug builds, a wrong element count in
//! release) and prints unsupported variable types to stdout. So [`normalise`] walks the
//! file's top-level data elements itself (the format: a 128-byte header, then elements of
//! `type: u32, size: u32, body`, padded to 8 bytes when not compressed) and hands
//! `matfile` an equivalent file it cannot get wrong:
//!
//! - the file is at most [`MAX_FILE_BYTES`], and all variables together inflate to at
//!   most [`MAX_INFLATED_BYTES`];
//! - every element's size fits in what the file (or the inflated stream) holds;
//! - compressed variables are inflated here, under that limit, and passed on
//!   uncompressed; a compressed variable inside a compressed one is refused;
//! - a numeric matrix has non-negative dimensions whose product (every partial product
//!   too) fits in `i32` and is no more elements than the variable has bytes;
//! - elements that are not matrices (which `matfile` skips anyway) are dropped.

use std::io::Read;

/// Largest `.mat` file read, bytes (a BROAD trial is about 1 MB).
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// Most bytes all compressed variables of one file may inflate to.
pub const MAX_INFLATED_BYTES: usize = 256 << 20;

const HEADER_LEN: usize = 128;
const MATRIX: u32 = 14;
const COMPRESSED: u32 = 15;
const UINT32: u32 = 6;
const INT32: u32 = 5;

#[derive(Clone, Copy)]
enum Endian {
    Little,
    Big,
}

impl Endian {
    fn u32(self, b: &[u8], at: usize) -> Option<u32> {
        let bytes: [u8; 4] = b.get(at..at.checked_add(4)?)?.try_into().ok()?;
        Some(match self {
            Endian::Little => u32::from_le_bytes(bytes),
            Endian::Big => u32::from_be_bytes(bytes),
        })
    }

    fn put_u32(self, v: u32, out: &mut Vec<u8>) {
        out.extend_from_slice(&match self {
            Endian::Little => v.to_le_bytes(),
            Endian::Big => v.to_be_bytes(),
        });
    }
}

/// Rounds up to a multiple of 8.
fn padded(n: usize) -> usize {
    n.div_ceil(8) * 8
}

/// The file's bytes as an equivalent uncompressed MATLAB v5 file within the limits (see
/// the module docs), or why not.
pub fn normalise(file: &[u8]) -> Result<Vec<u8>, String> {
    if file.len() as u64 > MAX_FILE_BYTES {
        return Err(format!(
            "{} bytes is more than the {MAX_FILE_BYTES}-byte limit",
            file.len()
        ));
    }
    if file.len() < HEADER_LEN {
        return Err(format!(
            "{} bytes is shorter than the {HEADER_LEN}-byte header",
            file.len()
        ));
    }
    let endian = match &file[126..128] {
        b"IM" => Endian::Little,
        b"MI" => Endian::Big,
        _ => return Err("no MATLAB v5 endian indicator at byte 126".into()),
    };
    let mut out = Vec::with_capacity(file.len());
    out.extend_from_slice(&file[..HEADER_LEN]);
    let mut inflated_total = 0usize;
    let mut pos = HEADER_LEN;
    // Fewer than 8 bytes left cannot hold a tag; matfile ignores them too.
    while file.len() - pos >= 8 {
        let (kind, size) = tag(endian, file, pos)?;
        let body_start = pos + 8;
        let body = file
            .get(body_start..body_start + size)
            .ok_or_else(|| truncated(pos, size, file.len() - body_start))?;
        match kind {
            MATRIX => {
                check_matrix(endian, body, pos)?;
                push_element(endian, MATRIX, body, &mut out);
                pos = (body_start + padded(size)).min(file.len());
            }
            COMPRESSED => {
                let limit = MAX_INFLATED_BYTES - inflated_total;
                let inflated = inflate(body, limit, pos)?;
                inflated_total += inflated.len();
                if inflated.len() >= 8 {
                    let (inner, inner_size) = tag(endian, &inflated, 0)?;
                    let inner_body = inflated
                        .get(8..8 + inner_size)
                        .ok_or_else(|| truncated(pos, inner_size, inflated.len() - 8))?;
                    match inner {
                        MATRIX => {
                            check_matrix(endian, inner_body, pos)?;
                            push_element(endian, MATRIX, inner_body, &mut out);
                        }
                        COMPRESSED => {
                            return Err(format!(
                                "element at byte {pos}: a compressed variable inside a compressed one"
                            ));
                        }
                        _ => {}
                    }
                }
                pos = body_start + size;
            }
            // Not a variable matfile reads: skip it (and its padding).
            _ => pos = (body_start + padded(size)).min(file.len()),
        }
    }
    Ok(out)
}

/// Type and byte size of the element whose tag starts at `at` (long format only: a
/// variable is never small enough for the 4-byte small format).
fn tag(endian: Endian, b: &[u8], at: usize) -> Result<(u32, usize), String> {
    let (Some(kind), Some(size)) = (endian.u32(b, at), endian.u32(b, at + 4)) else {
        return Err(format!("element at byte {at}: truncated tag"));
    };
    if kind & 0xFFFF_0000 != 0 {
        return Err(format!(
            "element at byte {at}: a small data element where a variable should be"
        ));
    }
    Ok((kind, size as usize))
}

fn truncated(at: usize, size: usize, left: usize) -> String {
    format!("element at byte {at} claims {size} bytes but only {left} follow")
}

fn push_element(endian: Endian, kind: u32, body: &[u8], out: &mut Vec<u8>) {
    endian.put_u32(kind, out);
    // Bodies come from slices of at most MAX_FILE_BYTES or MAX_INFLATED_BYTES.
    endian.put_u32(body.len() as u32, out);
    out.extend_from_slice(body);
    out.resize(out.len() + padded(body.len()) - body.len(), 0);
}

/// Inflates a zlib stream, refusing to produce more than `limit` bytes.
fn inflate(body: &[u8], limit: usize, at: usize) -> Result<Vec<u8>, String> {
    let decoder = libflate::zlib::Decoder::new(body)
        .map_err(|e| format!("element at byte {at}: not a zlib stream ({e})"))?;
    let mut out = Vec::new();
    decoder
        .take(limit as u64 + 1)
        .read_to_end(&mut out)
        .map_err(|e| format!("element at byte {at}: bad zlib data ({e})"))?;
    if out.len() > limit {
        return Err(format!(
            "element at byte {at}: compressed variables inflate to more than {MAX_INFLATED_BYTES} bytes"
        ));
    }
    Ok(out)
}

/// Checks a matrix element's body: array flags, then (for numeric classes) dimensions.
fn check_matrix(endian: Endian, body: &[u8], at: usize) -> Result<(), String> {
    let bad = |what: &str| format!("variable at byte {at}: {what}");
    // Array flags: a UInt32 sub-element of 8 bytes holding flags/class and nzmax.
    if body.len() < 16 || endian.u32(body, 0) != Some(UINT32) || endian.u32(body, 4) != Some(8) {
        return Err(bad("no array flags"));
    }
    let class = endian.u32(body, 8).ok_or_else(|| bad("no array flags"))? & 0xFF;
    // Cell, struct, object and char arrays: matfile skips their contents.
    if !(5..=15).contains(&class) {
        return Ok(());
    }
    // Sparse (5) and numeric arrays: matfile parses every sub-element tag and rounds its
    // size up to 8 in u32 (overflowing for sizes near u32::MAX), so every size must fit in
    // what the variable holds.
    let mut at = 16;
    while body.len().saturating_sub(at) >= 8 {
        let first = endian
            .u32(body, at)
            .ok_or_else(|| bad("truncated sub-element"))?;
        if first & 0xFFFF_0000 != 0 {
            at += 8; // small format: matfile checks its size (at most 4)
            continue;
        }
        let size = endian
            .u32(body, at + 4)
            .ok_or_else(|| bad("truncated sub-element"))?;
        let size = size as usize;
        if size > body.len() - at - 8 {
            return Err(bad(&format!(
                "sub-element at byte {} claims {size} bytes but only {} follow",
                at,
                body.len() - at - 8
            )));
        }
        at += 8 + padded(size).min(body.len() - at - 8);
    }
    if class == 5 {
        return Ok(());
    }
    let (Some(kind), Some(size)) = (endian.u32(body, 16), endian.u32(body, 20)) else {
        return Err(bad("no dimensions"));
    };
    let size = size as usize;
    if kind != INT32 || size < 8 || !size.is_multiple_of(4) || size > body.len().saturating_sub(24)
    {
        return Err(bad("malformed dimensions"));
    }
    let mut product: i64 = 1;
    let mut dims = Vec::with_capacity(size / 4);
    for k in 0..size / 4 {
        let d = endian
            .u32(body, 24 + 4 * k)
            .ok_or_else(|| bad("no dimensions"))? as i32;
        if d < 0 {
            return Err(bad(&format!("negative dimension {d}")));
        }
        dims.push(d.to_string());
        product *= i64::from(d);
        if product > i64::from(i32::MAX) {
            return Err(bad(&format!("dimensions {} overflow", dims.join("×"))));
        }
    }
    // Every element takes at least one byte of the variable.
    if product as usize > body.len() {
        return Err(bad(&format!(
            "dimensions {} claim more elements than its {} bytes hold",
            dims.join("×"),
            body.len()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn element(kind: u32, body: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        push_element(Endian::Little, kind, body, &mut out);
        out
    }

    fn matrix(dims: &[i32], values: &[f64]) -> Vec<u8> {
        let mut body = element(UINT32, &[6, 0, 0, 0, 0, 0, 0, 0]);
        let d: Vec<u8> = dims.iter().flat_map(|d| d.to_le_bytes()).collect();
        body.extend(element(INT32, &d));
        body.extend(element(1, b"x"));
        let v: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        body.extend(element(9, &v));
        element(MATRIX, &body)
    }

    fn file(elements: &[Vec<u8>]) -> Vec<u8> {
        let mut f = vec![b' '; 116];
        f.extend([0; 8]);
        f.extend([0x00, 0x01]);
        f.extend(b"IM");
        for e in elements {
            f.extend(e);
        }
        f
    }

    #[test]
    fn good_matrices_pass_and_compressed_ones_come_out_inflated() {
        let m = matrix(&[2, 1], &[1.0, 2.0]);
        let plain = file(std::slice::from_ref(&m));
        assert_eq!(normalise(&plain).unwrap(), plain);
        let mut z = Vec::new();
        let mut enc = libflate::zlib::Encoder::new(&mut z).unwrap();
        std::io::Write::write_all(&mut enc, &m).unwrap();
        enc.finish().into_result().unwrap();
        assert_eq!(normalise(&file(&[element(COMPRESSED, &z)])).unwrap(), plain);
    }

    #[test]
    fn crafted_dimensions_are_refused() {
        let overflow = file(&[matrix(&[65536, 65536], &[])]);
        let e = normalise(&overflow).unwrap_err();
        assert!(e.contains("65536×65536 overflow"), "{e}");
        let e = normalise(&file(&[matrix(&[65536, 65536, 0], &[])])).unwrap_err();
        assert!(e.contains("overflow"), "{e}");
        let e = normalise(&file(&[matrix(&[-1, 3], &[])])).unwrap_err();
        assert!(e.contains("negative dimension -1"), "{e}");
        let e = normalise(&file(&[matrix(&[1000, 1000], &[1.0])])).unwrap_err();
        assert!(e.contains("claim more elements"), "{e}");
    }

    #[test]
    fn inflation_is_limited() {
        // 4 MiB of zeros compress to a few kilobytes; inflate stops at its limit.
        let mut z = Vec::new();
        let mut enc = libflate::zlib::Encoder::new(&mut z).unwrap();
        std::io::Write::write_all(&mut enc, &vec![0u8; 4 << 20]).unwrap();
        enc.finish().into_result().unwrap();
        assert!(z.len() < 64 << 10, "{}", z.len());
        assert_eq!(inflate(&z, 4 << 20, 0).unwrap().len(), 4 << 20);
        let e = inflate(&z, 1 << 20, 0).unwrap_err();
        assert!(e.contains("inflate to more than"), "{e}");
    }

    #[test]
    fn sub_element_sizes_must_fit_the_variable() {
        // A data sub-element claiming u32::MAX bytes: matfile's round-up to 8 overflowed.
        let mut m = matrix(&[1, 1], &[1.0]);
        let data_tag = m.len() - 16;
        m[data_tag + 4..data_tag + 8].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = normalise(&file(&[m])).unwrap_err();
        assert!(e.contains("claims 4294967295 bytes"), "{e}");
    }

    #[test]
    fn truncated_elements_are_refused() {
        let mut f = file(&[matrix(&[2, 1], &[1.0, 2.0])]);
        f.truncate(f.len() - 9);
        let e = normalise(&f).unwrap_err();
        assert!(e.contains("claims"), "{e}");
        assert!(normalise(&f[..100]).is_err());
    }
}
