// The limits a recording file is read within (docs/recording-format.md, "Limits"). A file
// comes from anyone (a shared link, an e-mail): every size, count and rate it declares is
// checked against these before anything is allocated for it, and a file over one is
// refused with a `RecordingLimitError` naming the limit. Each is generous for a real
// capture (six nodes over direct links make about 1,000 notifications and 1 MiB of data
// a second at most; the core frames at 60 Hz).

const MiB = 2 ** 20;

export const RECORDING_LIMITS = {
  /** The `.uiprec` file itself (after a `.gz` is inflated, if it was one). */
  fileBytes: 512 * MiB,
  /** `manifest.json`, inflated. */
  manifestBytes: 1 * MiB,
  /** `raw.uipraw`, inflated: the core's raw-stream reader takes no more
   * (`uip_proto::raw_stream::MAX_FILE_BYTES`, checked equal by the tests). */
  rawStreamBytes: 256 * MiB,
  /** `frames.f32`, inflated. */
  framesBytes: 512 * MiB,
  /** All entries together, inflated. */
  inflatedBytes: 768 * MiB,
  /** How many times its compressed size an entry of 1 MiB or more may inflate to. Real
   * frames and packets compress 1.3-3-fold; a zip bomb, up to 1,032-fold. */
  deflateRatio: 100,
  /** Zip entries: exactly `manifest.json`, `raw.uipraw`, `frames.f32`. */
  entries: 3,
  /** `duration_s`, s (4 h). */
  durationS: 4 * 3600,
  /** Notifications in all. */
  notifications: 16_000_000,
  /** Notifications per second of `duration_s` (plus one second's worth). */
  notificationRateHz: 2000,
  /** Frames, recorded (`frames.count`) or made by re-processing (`duration_s` ×
   * `model_rate_hz`): 4 h at 60 Hz. */
  frames: 4 * 3600 * 60,
  /** `pipeline_config.model_rate_hz`, Hz. */
  modelRateHz: [10, 240] as const,
  /** A frame's floats (`frames.stride`). */
  stride: 4096,
  /** Calibration steps in `calibration`. */
  calibrations: 10_000,
  /** A calibration step's window (`end_ms - start_ms`), ms. */
  calibrationMs: 60_000,
  /** Times in `restarts_us`. */
  restarts: 100_000,
  /** Characters of a text field (`id`, `name`, `created_utc`, `source`). */
  textChars: 1000,
  /** Longest stretch without a notification that re-processing runs the core through, s:
   * after a longer gap it opens the core afresh (as at a restart), so a gap makes no
   * frames. */
  gapS: 60,
} as const;

export type RecordingLimit = keyof typeof RECORDING_LIMITS;
