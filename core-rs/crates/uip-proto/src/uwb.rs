use crate::bounded::BoundedList;
use crate::packet::{Reader, Writer};
use crate::twr::DwTimestamp;
use crate::{DecodeError, EncodeError, SensorId, SENSOR_COUNT};

/// Most peers one node reports on: every other node of the body.
pub const MAX_PEERS: usize = SENSOR_COUNT - 1;

/// Receive quality of one UWB frame: the DW1000's first-path power relative to the
/// total received power, mapped to `1..=255` (255: first path carries all the energy,
/// clear line of sight; low: the direct path is attenuated, likely body occlusion).
/// `0` means the node did not measure it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LinkQuality(pub u8);

impl LinkQuality {
    /// Not measured.
    pub const UNKNOWN: LinkQuality = LinkQuality(0);

    /// Quality as a fraction in `0..=1`, `None` if unknown.
    #[must_use]
    pub fn fraction(self) -> Option<f32> {
        (self.0 != 0).then(|| self.0 as f32 / 255.0)
    }
}

/// One frame that a node heard from a peer in broadcast ranging.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RxEntry {
    /// Sender of the frame.
    pub peer: SensorId,
    /// Round number the peer stamped on that frame.
    pub peer_round: u16,
    /// DW1000 receive timestamp of that frame, receiver's clock.
    pub rx: DwTimestamp,
    /// How clean the reception was.
    pub quality: LinkQuality,
}

/// A broadcast ranging report (paper Fig. 8, DS-TWR over consecutive rounds): the TX
/// timestamp of the frame this node just sent and the RX timestamps of the latest frame
/// it heard from each peer. The host pairs reports of all nodes to solve the time of
/// flight of every pair ([`crate::twr`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UwbTimestamps {
    /// Round number of this node's frame.
    pub round: u16,
    /// DW1000 transmit timestamp of that frame (antenna delay applied by the node).
    pub tx: DwTimestamp,
    entries: PeerList<RxEntry>,
}

/// Round and TX timestamp, before the peer list.
const TS_FIELDS_LEN: usize = 7;

impl UwbTimestamps {
    /// A report with no receptions yet.
    #[must_use]
    pub const fn new(round: u16, tx: DwTimestamp) -> Self {
        UwbTimestamps { round, tx, entries: PeerList::new(RxEntry::FILLER) }
    }

    /// Adds a reception; gives it back when full.
    pub fn push(&mut self, entry: RxEntry) -> Result<(), RxEntry> {
        self.entries.push(entry)
    }

    /// Receptions in the report.
    #[must_use]
    pub fn entries(&self) -> &[RxEntry] {
        self.entries.as_slice()
    }

    pub(crate) fn payload_len(&self) -> usize {
        TS_FIELDS_LEN + peers_wire_len(&self.entries)
    }

    pub(crate) fn write(&self, sender: SensorId, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        check_peers(sender, self.entries()).map_err(|_| EncodeError::Invalid)?;
        w.u16(self.round);
        w.bytes(&self.tx.to_le_bytes());
        write_peers(&self.entries, w);
        Ok(())
    }

    pub(crate) fn read(sender: SensorId, r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let declared = r.remaining();
        let round = r.u16()?;
        let tx = DwTimestamp::from_le_bytes(r.array::<5>()?);
        Ok(UwbTimestamps { round, tx, entries: read_peers(sender, declared, r)? })
    }
}

/// A distance a node measured itself (for firmware that solves ranging on the node).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RangeEntry {
    /// Other end of the pair.
    pub peer: SensorId,
    /// Raw range in millimetres (before the host's range calibration).
    pub distance_mm: u16,
    /// How clean the reception was.
    pub quality: LinkQuality,
}

/// Ranges measured by a node in one round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct UwbDistances {
    /// Round number the ranges belong to.
    pub round: u16,
    entries: PeerList<RangeEntry>,
}

/// Round, before the peer list.
const DIST_FIELDS_LEN: usize = 2;

impl UwbDistances {
    /// An empty set of ranges.
    #[must_use]
    pub const fn new(round: u16) -> Self {
        UwbDistances { round, entries: PeerList::new(RangeEntry::FILLER) }
    }

    /// Adds a range; gives it back when full.
    pub fn push(&mut self, entry: RangeEntry) -> Result<(), RangeEntry> {
        self.entries.push(entry)
    }

    /// Ranges in the report.
    #[must_use]
    pub fn entries(&self) -> &[RangeEntry] {
        self.entries.as_slice()
    }

    pub(crate) fn payload_len(&self) -> usize {
        DIST_FIELDS_LEN + peers_wire_len(&self.entries)
    }

    pub(crate) fn write(&self, sender: SensorId, w: &mut Writer<'_>) -> Result<(), EncodeError> {
        check_peers(sender, self.entries()).map_err(|_| EncodeError::Invalid)?;
        w.u16(self.round);
        write_peers(&self.entries, w);
        Ok(())
    }

    pub(crate) fn read(sender: SensorId, r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let declared = r.remaining();
        let round = r.u16()?;
        Ok(UwbDistances { round, entries: read_peers(sender, declared, r)? })
    }
}

/// The per-peer entries of a report, one per peer at most.
type PeerList<E> = BoundedList<E, MAX_PEERS>;

/// One per-peer entry of a UWB report and its wire form: the peer's id byte, then
/// `WIRE_LEN - 1` bytes of the entry's own fields.
trait PeerEntry: Copy {
    /// Bytes of one entry on the wire, peer id included.
    const WIRE_LEN: usize;
    /// Fills the unused slots of a [`PeerList`].
    const FILLER: Self;
    fn peer(&self) -> SensorId;
    /// Writes the fields after the peer id.
    fn write_fields(&self, w: &mut Writer<'_>);
    /// Reads the fields after the peer id.
    fn read_fields(peer: SensorId, r: &mut Reader<'_>) -> Result<Self, DecodeError>;
}

impl PeerEntry for RxEntry {
    const WIRE_LEN: usize = 9;
    const FILLER: Self = RxEntry {
        peer: SensorId::LeftWrist,
        peer_round: 0,
        rx: DwTimestamp::ZERO,
        quality: LinkQuality::UNKNOWN,
    };

    fn peer(&self) -> SensorId {
        self.peer
    }

    fn write_fields(&self, w: &mut Writer<'_>) {
        w.u16(self.peer_round);
        w.bytes(&self.rx.to_le_bytes());
        w.u8(self.quality.0);
    }

    fn read_fields(peer: SensorId, r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let peer_round = r.u16()?;
        let rx = DwTimestamp::from_le_bytes(r.array::<5>()?);
        let quality = LinkQuality(r.u8()?);
        Ok(RxEntry { peer, peer_round, rx, quality })
    }
}

impl PeerEntry for RangeEntry {
    const WIRE_LEN: usize = 4;
    const FILLER: Self = RangeEntry { peer: SensorId::LeftWrist, distance_mm: 0, quality: LinkQuality::UNKNOWN };

    fn peer(&self) -> SensorId {
        self.peer
    }

    fn write_fields(&self, w: &mut Writer<'_>) {
        w.u16(self.distance_mm);
        w.u8(self.quality.0);
    }

    fn read_fields(peer: SensorId, r: &mut Reader<'_>) -> Result<Self, DecodeError> {
        let distance_mm = r.u16()?;
        let quality = LinkQuality(r.u8()?);
        Ok(RangeEntry { peer, distance_mm, quality })
    }
}

/// Bytes of the count and the entries.
fn peers_wire_len<E: PeerEntry>(list: &PeerList<E>) -> usize {
    1 + E::WIRE_LEN * list.len()
}

/// The count byte, then each entry.
fn write_peers<E: PeerEntry>(list: &PeerList<E>, w: &mut Writer<'_>) {
    w.u8(list.len() as u8);
    for e in list.as_slice() {
        w.u8(e.peer() as u8);
        e.write_fields(w);
    }
}

/// Reads the count byte and the entries that end a report whose payload is
/// `declared` bytes long (the report's own fields already read from `r`).
fn read_peers<E: PeerEntry>(sender: SensorId, declared: usize, r: &mut Reader<'_>) -> Result<PeerList<E>, DecodeError> {
    let fields_len = declared - r.remaining();
    let count = r.u8()?;
    if count as usize > MAX_PEERS {
        return Err(DecodeError::BadPeer(count));
    }
    let expected = fields_len + 1 + E::WIRE_LEN * count as usize;
    if expected != declared {
        return Err(DecodeError::PayloadLength { expected, declared });
    }
    let mut list = PeerList::new(E::FILLER);
    for _ in 0..count {
        let raw_peer = r.u8()?;
        let peer = SensorId::from_u8(raw_peer).map_err(|_| DecodeError::BadPeer(raw_peer))?;
        // Cannot overflow: count <= MAX_PEERS was checked above.
        let _ = list.push(E::read_fields(peer, r)?);
    }
    check_peers(sender, list.as_slice())?;
    Ok(list)
}

/// Every peer differs from the sender and appears once.
fn check_peers<E: PeerEntry>(sender: SensorId, entries: &[E]) -> Result<(), DecodeError> {
    let mut seen = 0u8;
    for p in entries.iter().map(PeerEntry::peer) {
        let bit = 1u8 << (p as u8);
        if p == sender || seen & bit != 0 {
            return Err(DecodeError::BadPeer(p as u8));
        }
        seen |= bit;
    }
    Ok(())
}
