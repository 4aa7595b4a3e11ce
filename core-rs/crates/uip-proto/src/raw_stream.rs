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
/// Largest raw stream the reader takes, bytes (256 MiB: about five hours of six nodes
/// over direct links). A bigger file is refused before anything is allocated for it: in
/// wasm32 the records of a bigger one would not fit beside the file itself.
pub const MAX_FILE_BYTES: usize = 256 << 20;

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

/// Records as four parallel arrays (what the wasm core hands the browser): every
/// notification's bytes concatenated, and each one's length, time and link.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct PackedRecords {
    /// Every notification's bytes, concatenated.
    pub bytes: Vec<u8>,
    /// Byte length of each notification.
    pub lengths: Vec<u32>,
    /// Host arrival time of each, µs after the start of the recording.
    pub times_us: Vec<u64>,
    /// Link of each (node id, or [`LINK_GATEWAY`]).
    pub links: Vec<u8>,
}

/// Walks the records of a file, checking the header, the size limit and every record,
/// and calls `each(time_us, link, value)` for each notification; returns how many. Stops
/// with an error after `max_records` (the reader's caller knows how many to expect).
fn scan(bytes: &[u8], allow_truncated: bool, max_records: usize, mut each: impl FnMut(u64, u8, &[u8])) -> Result<usize, RawStreamError> {
    if bytes.len() > MAX_FILE_BYTES {
        return Err(RawStreamError(std::format!("{} bytes exceeds the limit of {} MiB", bytes.len(), MAX_FILE_BYTES >> 20)));
    }
    if bytes.len() < 8 || &bytes[..6] != MAGIC {
        return Err(RawStreamError("not a raw stream (bad magic) at byte 0".into()));
    }
    if bytes[6] != VERSION {
        return Err(RawStreamError(std::format!("unsupported version {} at byte 6", bytes[6])));
    }
    if bytes[7] != 0 {
        return Err(RawStreamError(std::format!("reserved flags byte is 0x{:02x}, not 0, at byte 7 (written by a newer format?)", bytes[7])));
    }
    let mut count = 0usize;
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
            if count == max_records {
                return Err(RawStreamError(std::format!("more than the {max_records} notifications expected, at byte {at}")));
            }
            count += 1;
            each(time_us, link, value);
        }
        at += 7 + n;
    }
    Ok(count)
}

/// Reads every record. A record cut short is an error unless `allow_truncated`, which
/// stops at the last whole record (a recording cut by a crash). Length-0 records are
/// reserved and skipped.
pub fn parse(bytes: &[u8], allow_truncated: bool) -> Result<Vec<RawRecord>, RawStreamError> {
    let mut out = Vec::new();
    scan(bytes, allow_truncated, usize::MAX, |time_us, link, value| out.push(RawRecord { time_us, link, bytes: value.to_vec() }))?;
    Ok(out)
}

/// Reads every record into [`PackedRecords`], at most `max_records` of them (more is an
/// error). Two passes over the file: the first checks it and counts, the second fills
/// arrays allocated once at their exact size, so the reader holds the file plus its
/// records and nothing more (no per-record allocation, no growth by doubling).
pub fn parse_packed(bytes: &[u8], allow_truncated: bool, max_records: usize) -> Result<PackedRecords, RawStreamError> {
    let mut payload = 0usize;
    let count = scan(bytes, allow_truncated, max_records, |_, _, value| payload += value.len())?;
    let mut out = PackedRecords {
        bytes: Vec::with_capacity(payload),
        lengths: Vec::with_capacity(count),
        times_us: Vec::with_capacity(count),
        links: Vec::with_capacity(count),
    };
    scan(bytes, allow_truncated, max_records, |time_us, link, value| {
        out.bytes.extend_from_slice(value);
        out.lengths.push(value.len() as u32);
        out.times_us.push(time_us);
        out.links.push(link);
    })?;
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

    #[test]
    fn packed_matches_records_and_limits_are_named() {
        let recs = std::vec![
            RawRecord { time_us: 10, link: 255, bytes: std::vec![1, 2, 3] },
            RawRecord { time_us: 40_010, link: 5, bytes: std::vec![9; 512] },
            RawRecord { time_us: 40_011, link: 2, bytes: std::vec![7] },
        ];
        let file = encode(&recs).unwrap();
        let packed = parse_packed(&file, false, 3).unwrap();
        assert_eq!(packed.lengths, [3, 512, 1]);
        assert_eq!(packed.times_us, [10, 40_010, 40_011]);
        assert_eq!(packed.links, [255, 5, 2]);
        assert_eq!(packed.bytes.len(), 516);
        assert_eq!(packed.bytes.capacity(), 516, "allocated once at its exact size");
        let e = parse_packed(&file, false, 2).unwrap_err();
        assert!(e.0.contains("more than the 2 notifications expected"), "{e}");
        // The reserved flags byte must be zero.
        let mut flagged = file.clone();
        flagged[7] = 1;
        let e = parse(&flagged, false).unwrap_err();
        assert!(e.0.contains("reserved flags byte is 0x01"), "{e}");
        // A file over the size limit is refused before its records are read.
        let mut huge = std::vec![0u8; MAX_FILE_BYTES + 1];
        huge[..8].copy_from_slice(&file[..8]);
        let e = parse_packed(&huge, false, usize::MAX).unwrap_err();
        assert!(e.0.contains("exceeds the limit of 256 MiB"), "{e}");
    }
}
