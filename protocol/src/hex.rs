//! Lower-case hex for keys and nonces: the monitor's key file ([`crate::auth`]) and the
//! signed operator commands' nonces in the bridge.

/// `bytes` as lower-case hex, two digits a byte.
pub fn encode(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Fills `out` from `text`, exactly two hex digits (either case) a byte; `None` when `text` is
/// of another length or holds anything but hex digits.
pub fn decode_into(text: &str, out: &mut [u8]) -> Option<()> {
    if text.len() != 2 * out.len() || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    for (i, b) in out.iter_mut().enumerate() {
        *b = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_survive_the_round_trip_and_only_exact_hex_is_read() {
        let bytes = [0x00, 0x0a, 0xff, 0x7f];
        let text = encode(&bytes);
        assert_eq!(text, "000aff7f");
        let mut back = [0u8; 4];
        assert_eq!(decode_into(&text, &mut back), Some(()));
        assert_eq!(back, bytes);
        assert_eq!(decode_into("000AFF7F", &mut back), Some(()));
        for bad in ["000aff7", "000aff7f00", "+0aff7f0", "000aff7g", "000aff7é"] {
            assert_eq!(decode_into(bad, &mut back), None, "{bad}");
        }
    }
}
