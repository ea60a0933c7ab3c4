//! Consistent Overhead Byte Stuffing: removes every `0x00` from a payload so that `0x00` can
//! delimit frames on the wire. At most one byte of overhead per 254 bytes, plus one.

/// Largest encoded length of a `len`-byte payload (without the frame delimiters).
pub const fn max_encoded_len(len: usize) -> usize {
    len + len / 254 + 1
}

/// Encodes `src` into `dst`; returns the number of bytes written, or `None` when `dst` is
/// shorter than [`max_encoded_len`]`(src.len())`. The output contains no `0x00`.
pub fn encode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    if dst.len() < max_encoded_len(src.len()) {
        return None;
    }
    let mut code_idx = 0;
    let mut code: u8 = 1;
    let mut out = 1;
    for &byte in src {
        if byte == 0 {
            dst[code_idx] = code;
            code_idx = out;
            out += 1;
            code = 1;
        } else {
            dst[out] = byte;
            out += 1;
            code += 1;
            if code == 0xFF {
                dst[code_idx] = code;
                code_idx = out;
                out += 1;
                code = 1;
            }
        }
    }
    dst[code_idx] = code;
    Some(out)
}

/// Decodes one COBS block sequence (no delimiters) into `dst`; returns the decoded length, or
/// `None` for malformed input (a zero byte, a block running past the end) or a short `dst`.
pub fn decode(src: &[u8], dst: &mut [u8]) -> Option<usize> {
    let mut i = 0;
    let mut out = 0;
    while i < src.len() {
        let code = src[i];
        if code == 0 {
            return None;
        }
        i += 1;
        let run = usize::from(code) - 1;
        let block = src.get(i..i + run)?;
        if block.contains(&0) {
            return None;
        }
        dst.get_mut(out..out + run)?.copy_from_slice(block);
        i += run;
        out += run;
        if code != 0xFF && i < src.len() {
            *dst.get_mut(out)? = 0;
            out += 1;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(data: &[u8]) {
        let mut enc = [0u8; 1024];
        let n = encode(data, &mut enc).expect("room");
        assert!(!enc[..n].contains(&0), "encoded output must not contain 0");
        let mut dec = [0u8; 1024];
        let m = decode(&enc[..n], &mut dec).expect("valid");
        assert_eq!(&dec[..m], data);
    }

    #[test]
    fn known_vectors() {
        let mut enc = [0u8; 16];
        let n = encode(&[0x11, 0x22, 0x00, 0x33], &mut enc).expect("room");
        assert_eq!(&enc[..n], &[0x03, 0x11, 0x22, 0x02, 0x33]);
        let n = encode(&[0x00], &mut enc).expect("room");
        assert_eq!(&enc[..n], &[0x01, 0x01]);
        let n = encode(&[], &mut enc).expect("room");
        assert_eq!(&enc[..n], &[0x01]);
    }

    #[test]
    fn long_runs_round_trip() {
        let ones = [1u8; 600];
        round_trip(&ones);
        round_trip(&ones[..254]);
        round_trip(&ones[..253]);
        let mut mixed = [7u8; 520];
        mixed[254] = 0;
        mixed[300] = 0;
        round_trip(&mixed);
    }

    #[test]
    fn malformed_is_rejected() {
        let mut dec = [0u8; 16];
        assert_eq!(decode(&[0x05, 1, 2], &mut dec), None);
        assert_eq!(decode(&[0x02, 0], &mut dec), None);
        assert_eq!(decode(&[0x00], &mut dec), None);
        assert_eq!(decode(&[0x03, 1, 2], &mut [0u8; 1]), None);
    }
}
