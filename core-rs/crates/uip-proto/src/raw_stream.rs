//! The raw packet stream container (`docs/recording-format.md`, "raw stream"): BLE
//! notifications exactly as received, with host arrival times. Written by tools that
//! The one implementation of the container: the browser calls it through `uip-wasm`
//! (`encodeRawStream` / `parseRawStream`, in the pipeline worker), Python through
//! `uip-py` (`uip_core.encode_raw_stream` / `parse_raw_stream`), tools directly.

extern crate std;
use std::string::String;
use std::vec::Vec;

/// File magic.
pub const MAGIC: &[u8; 6] = b"UIPRAW";
/// Format version written and read.
pub const VERSION: u8 = 1;
/// `link` of a gateway link or an unknown link.
pub const LINK_GATEWAY: u8 = 255;

/// One notification of a raw stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawRecord {
    /// Host arrival time, µs after the start of the recording.
    pub time_us: u64,
    /// Node id of the BLE link it came through, or [`LINK_GATEWAY`].
    pub link: u8,
    /// The notification value.
    pub bytes: Vec<u8>,
}

/// Why a raw stream could not be written or read; says where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawStreamError(pub String);

impl core::fmt::Display for RawStreamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "raw stream: {}", self.0)
    }
}

impl std::error::Error for RawStreamError {}

/// Encodes records (times non-decreasing, 1–512 bytes each) into a raw stream file.
pub fn encode(records: &[RawRecord]) -> Result<Vec<u8>, RawStreamError> {
    let mut out = Vec::with_capacity(8 + records.iter().map(|r| 7 + r.bytes.len()).sum::<usize>());
    out.extend_from_slice(MAGIC);
    out.push(VERSION);
    out.push(0);
    let mut last = 0u64;
    for (i, r) in records.iter().enumerate() {
        let dt = r.time_us.checked_sub(last).ok_or_else(|| RawStreamError(std::format!("record {i} goes back in time")))?;
        let dt = u32::try_from(dt).map_err(|_| RawStreamError(std::format!("record {i}: gap over 71 minutes")))?;
        if r.bytes.is_empty() || r.bytes.len() > crate::MAX_PACKET_LEN {
            return Err(RawStreamError(std::format!("record {i}: {} bytes (1-512 allowed)", r.bytes.len())));
        }
        out.extend_from_slice(&dt.to_le_bytes());
        out.push(r.link);
        out.extend_from_slice(&(r.bytes.len() as u16).to_le_bytes());
        out.extend_from_slice(&r.bytes);
        last = r.time_us;
    }
    Ok(out)
}

/// Reads every record. A record cut short is an error unless `allow_truncated`, which
/// stops at the last whole record (a recording cut by a crash). Length-0 records are
/// reserved and skipped.
pub fn parse(bytes: &[u8], allow_truncated: bool) -> Result<Vec<RawRecord>, RawStreamError> {
    if bytes.len() < 8 || &bytes[..6] != MAGIC {
        return Err(RawStreamError("not a raw stream (bad magic) at byte 0".into()));
    }
    if bytes[6] != VERSION {
        return Err(RawStreamError(std::format!("unsupported version {} at byte 6", bytes[6])));
    }
    let mut out = Vec::new();
    let mut at = 8usize;
    let mut time_us = 0u64;
    while at < bytes.len() {
        let Some(head) = bytes.get(at..at + 7) else {
            if allow_truncated {
                break;
            }
            return Err(RawStreamError(std::format!("record header cut short at byte {at}")));
        };
        let dt = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as u64;
        let link = head[4];
        let n = u16::from_le_bytes([head[5], head[6]]) as usize;
        // Checked before the cut-short test: a corrupt length near the end of a file is
        // corruption, not a crash-truncated tail to drop silently.
        if n > crate::MAX_PACKET_LEN {
            return Err(RawStreamError(std::format!("record at byte {at}: {n} bytes exceeds 512")));
        }
        let Some(value) = bytes.get(at + 7..at + 7 + n) else {
            if allow_truncated {
                break;
            }
            return Err(RawStreamError(std::format!("record at byte {at} cut short ({n} bytes declared)")));
        };
        time_us += dt;
        if n > 0 {
            out.push(RawRecord { time_us, link, bytes: value.to_vec() });
        }
        at += 7 + n;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_truncation() {
        let recs = std::vec![
            RawRecord { time_us: 10, link: 255, bytes: std::vec![1, 2, 3] },
            RawRecord { time_us: 40_010, link: 5, bytes: std::vec![9; 512] },
        ];
        let file = encode(&recs).unwrap();
        assert_eq!(parse(&file, false).unwrap(), recs);
        let cut = &file[..file.len() - 4];
        assert!(parse(cut, false).is_err());
        assert_eq!(parse(cut, true).unwrap(), recs[..1]);
        assert!(encode(&[RawRecord { time_us: 0, link: 0, bytes: std::vec![] }]).is_err());
        assert!(parse(b"UIPRAW\x02\x00", false).is_err());
        // A corrupt length at the end is an error even when a cut tail is allowed.
        let mut bad = file.clone();
        bad[8 + 6] = 0xff;
        let e = parse(&bad, true).unwrap_err();
        assert!(e.0.contains("exceeds 512"), "{e}");
    }
}
