// The statistics the pipeline core reports (`Pipeline.statsJson(nowMs)`, the shape of
// uip_fusion::report::stats_json), as the status UI reads them. Fields the UI does not
// need may be absent.

export interface NodeStats {
  name: string;
  /** IMU batches received (duplicates not counted). */
  packets: number;
  /** IMU batches missing from the sequence numbers. */
  lost: number;
  /** Duplicates dropped, all kinds. */
  duplicates: number;
  /** Late packets, all kinds. */
  reordered?: number;
  /** UWB ranging reports received (timestamps or distances). */
  uwb_packets?: number;
  /** UWB ranging reports missing. */
  uwb_lost?: number;
  /** IMU samples per second (null until measurable). */
  imu_rate_hz: number | null;
  battery_percent: number | null;
  battery_mv: number | null;
  temperature_c: number | null;
  firmware?: string | null;
  /** Status flags of the last status packet (docs/protocol.md, kind 4); null before one. */
  flags: number | null;
  /** Time since anything was heard from the node, ms (null: never). An age, not a time. */
  last_seen_ms: number | null;
  reboots?: number;
  resting?: boolean | null;
  /** Latest gyro sample, rad/s, sensor axes. */
  gyr_rad_s?: [number, number, number] | null;
  /** Latest accelerometer sample, m/s², sensor axes. */
  acc_mps2?: [number, number, number] | null;
  /** Node clock steps undone (the node's uptime jumped while its batches kept coming). */
  clock_steps?: number;
  /** Whether the core trusts the node's heading (absent from older cores). */
  heading?: HeadingStats;
}

/** A node's heading state: trusted as calibrated, lost after a gap or a reboot (off by an
 *  unknown angle until a T-pose), or re-estimated from the body without one. */
export interface HeadingStats {
  state: 'trusted' | 'lost' | 'reestimated';
  cause: 'gap' | 'reboot' | null;
  /** Length of the gap that lost it, s (cause `gap`). */
  gap_s?: number | null;
  /** Time since the state last changed, ms. */
  age_ms?: number | null;
  /** Yaw correction applied by the re-estimation, degrees (0: none was significant). */
  correction_deg?: number | null;
  /** Node re-estimated against; null where every reference was lost too and this node
   *  (the pelvis) became the body's heading as it was. */
  against?: string | null;
}

export interface PairStats {
  a: string;
  b: string;
  /** Filtered distance, m (null until the pair filter runs). */
  distance_m: number | null;
  /** Latest (calibrated) raw range, m. */
  raw_distance_m: number | null;
  /** Latest link quality byte: 1 (blocked) to 255 (clean line of sight), 0 = not measured. */
  quality: number | null;
  /** Time since the last accepted range, ms. */
  age_ms: number | null;
  /** Ranges received so far. */
  ranges?: number;
  accepted?: number;
  implausible?: number;
  outliers?: number;
}

export interface PipelineStats {
  nodes: NodeStats[];
  pairs: PairStats[];
  /** Decode errors by stable code (docs/protocol.md, "Errors"). */
  decode_errors: Record<string, number>;
}

/** A node counts as connected while heard from within this long, ms. */
export const CONNECTED_WITHIN_MS = 1000;

export function isConnected(n: NodeStats): boolean {
  return n.last_seen_ms != null && n.last_seen_ms <= CONNECTED_WITHIN_MS;
}

/** Packets of every counted kind (IMU and UWB) received, and missing. */
export function packetTotals(n: NodeStats): { received: number; lost: number } {
  return { received: n.packets + (n.uwb_packets ?? 0), lost: n.lost + (n.uwb_lost ?? 0) };
}

/** Status flag bits (docs/protocol.md, kind 4), for display. */
export const STATUS_FLAGS = [
  'imu-fault',
  'uwb-fault',
  'imu-fifo-overflow',
  'low-battery',
  'round-unsynchronised',
  'calibration-missing',
  'charging',
] as const;
export type StatusFlag = (typeof STATUS_FLAGS)[number];

export function statusFlags(flags: number | null): StatusFlag[] {
  return flags == null ? [] : STATUS_FLAGS.filter((_, bit) => (flags >> bit) & 1);
}

/** Line-of-sight quality as 0..1 from the wire byte; null when not measured. */
export function qualityFraction(q: number | null | undefined): number | null {
  if (q == null || !Number.isFinite(q) || q <= 0) return null;
  return Math.min(1, q / 255);
}
