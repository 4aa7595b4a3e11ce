"""Reads a recording file (`.uiprec`, docs/recording-format.md "Recording") made by the app.

    from train.recording import load_recording
    rec = load_recording("walk.uiprec")
    rec.manifest["duration_s"], rec.frames.shape          # (N, stride) float32
    rec.quantity("pose_local_wxyz").reshape(-1, 24, 4)    # any quantity of the layout, by name
    rec.packets[0]                                       # (host_time_s, link, bytes)

The raw packets are read by the Rust core's reader (`uip_core.parse_raw_stream`, the one
implementation of the raw-stream container). Damaged files raise `RecordingFileError`
naming the entry and what is wrong (the zip CRCs and the manifest's checksums are checked).
"""
from __future__ import annotations

import io
import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "uip-recording"
VERSION = 1


#: Today's frame field names -> what recordings made before the rename call them.
LEGACY_NAMES = {"pose_local_wxyz": "pose_wxyz", "root_pos_m": "root_m", "ori_world_wxyz": "quat_world_xyzw"}


class RecordingFileError(ValueError):
    """A recording file that cannot be read; the message says which part and why."""


@dataclass
class Recording:
    manifest: dict
    #: (N, stride) float32, the computed frames as the app stored them.
    frames: np.ndarray
    #: The raw stream file bytes (`raw.uipraw`).
    raw_stream: bytes
    #: (host_time_s since the recording started, link, notification bytes), arrival order.
    packets: list

    @property
    def layout(self) -> dict:
        return self.manifest["frames"]["layout"]

    def quantity(self, name: str) -> np.ndarray:
        """(N, length) columns of one quantity of the frame layout (KeyError if absent).

        Recordings made before the frame fields took the core's names read under the new
        ones: `pose_wxyz` as `pose_local_wxyz`, `root_m` (the world pelvis; such files have
        no `model.pelvis_rest_m`) as `root_pos_m`, `quat_world_xyzw` as `ori_world_wxyz`
        reordered to w x y z."""
        old = LEGACY_NAMES.get(name)
        if name not in self.layout and old in self.layout:
            cols = self.quantity(old)
            if old == "quat_world_xyzw":
                cols = cols.reshape(len(cols), -1, 4)[..., [3, 0, 1, 2]].reshape(len(cols), -1)
            return cols
        r = self.layout[name]
        offset, length = (r, 1) if isinstance(r, (int, float)) else r
        return self.frames[:, int(offset) : int(offset) + int(length)]

    @property
    def times_s(self) -> np.ndarray:
        """Frame times on the recording clock, s."""
        return self.quantity("time_s")[:, 0].astype(np.float64) - self.manifest["session_offset_ms"] / 1000.0


def load_recording(path_or_bytes) -> Recording:
    data = path_or_bytes if isinstance(path_or_bytes, (bytes, bytearray)) else Path(path_or_bytes).read_bytes()
    if data[:2] != b"PK":
        raise RecordingFileError("not a recording (a .uiprec file is a zip)")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
        entries = {name: zf.read(name) for name in zf.namelist()}  # checks each CRC
    except (zipfile.BadZipFile, zlib.error, EOFError) as e:
        raise RecordingFileError(f"the zip container is damaged or cut short ({e})") from e
    for name in ("manifest.json", "raw.uipraw", "frames.f32"):
        if name not in entries:
            raise RecordingFileError(f"{name} is missing")
    try:
        manifest = json.loads(entries["manifest.json"].decode("utf-8"))
    except ValueError as e:
        raise RecordingFileError(f"manifest.json is not valid JSON ({e})") from e
    if manifest.get("format") != FORMAT:
        raise RecordingFileError(f"manifest format is {manifest.get('format')!r}, not {FORMAT!r}")
    if manifest.get("version") != VERSION:
        raise RecordingFileError(f"manifest version {manifest.get('version')!r}; this reader reads version {VERSION}")
    raw = entries["raw.uipraw"]
    frame_bytes = entries["frames.f32"]
    if zlib.crc32(raw) != manifest["raw"]["crc32"]:
        raise RecordingFileError("raw.uipraw does not match its checksum")
    if zlib.crc32(frame_bytes) != manifest["frames"]["crc32"]:
        raise RecordingFileError("frames.f32 does not match its checksum")
    stride = int(manifest["frames"]["stride"])
    count = int(manifest["frames"]["count"])
    if len(frame_bytes) != stride * count * 4:
        raise RecordingFileError(f"frames.f32 holds {len(frame_bytes)} bytes, the manifest says {count} frames of {stride} floats")
    frames = np.frombuffer(frame_bytes, dtype="<f4").reshape(count, stride)

    import uip_core  # the Rust core's raw-stream reader

    try:
        packets = uip_core.parse_raw_stream(raw, False)
    except ValueError as e:
        raise RecordingFileError(f"raw.uipraw: {e}") from e
    if len(packets) != manifest["raw"]["notifications"]:
        raise RecordingFileError(f"raw.uipraw holds {len(packets)} notifications, the manifest says {manifest['raw']['notifications']}")
    return Recording(manifest=manifest, frames=frames, raw_stream=raw, packets=packets)
