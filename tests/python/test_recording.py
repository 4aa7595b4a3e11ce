"""Browser-made recordings read from Python.

tests/fixtures/browser-made.uiprec and browser-made.npz were exported by the app in
headless Chromium (tests/browser/recordings.test.mjs, "exports re-import"; refresh them
with `UIP_WRITE_FIXTURES=1 node --test tests/browser/recordings.test.mjs`): the demo raw
stream with the pose of the retargeted CMU 02_01 clip (public/viewer/cmu-02_01.json).
When the browser suite has run, the freshly made files in .cache/browser-made/ are read
too (including a 30 s demo capture recovered after a reload).
"""
import json
from pathlib import Path

import numpy as np
import pytest

from train.recording import RecordingFileError, load_recording

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "tests" / "fixtures"
FRESH = REPO / ".cache" / "browser-made"
CLIP = json.loads((REPO / "public" / "viewer" / "cmu-02_01.json").read_text())


def _quat_from_axis_angle(v):
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = angle / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        axis = np.where(angle > 1e-12, v / angle, 0.0)
    return np.concatenate([np.cos(half), axis * np.sin(half)], axis=-1)


def _angle_deg(a, b):
    dot = np.abs(np.sum(a * b, axis=-1)).clip(0, 1)
    return np.degrees(2 * np.arccos(dot))


def _quat_mul(a, b):
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def _files(name):
    out = [FIXTURES / name]
    if (FRESH / name).exists():
        out.append(FRESH / name)
    return out


@pytest.mark.parametrize("path", _files("browser-made.uiprec"), ids=str)
def test_browser_made_recording_loads(path):
    rec = load_recording(path)
    m = rec.manifest
    assert m["format"] == "uip-recording" and m["version"] == 1
    assert m["name"] == "cmu walk with pose"
    assert rec.frames.shape == (len(CLIP["frames"]), m["frames"]["stride"])
    pose = rec.quantity("pose_local_wxyz").reshape(-1, 24, 4).astype(np.float64)
    truth = np.array([f["rot_wxyz"] for f in CLIP["frames"]])
    truth /= np.linalg.norm(truth, axis=-1, keepdims=True)
    pose /= np.linalg.norm(pose, axis=-1, keepdims=True)
    assert _angle_deg(pose, truth).max() < 0.01
    # The raw packets are the demo stream's, decoded by the Rust core.
    assert len(rec.packets) == m["raw"]["notifications"] > 300
    t, link, data = rec.packets[0]
    assert data[:1] == b"\x55"
    assert rec.packets[-1][0] == pytest.approx(m["duration_s"], abs=1e-6)


@pytest.mark.parametrize("path", _files("browser-made.npz"), ids=str)
def test_browser_made_npz_matches_the_pose_within_0_1_degree(path):
    npz = np.load(path)
    assert set(npz.files) >= {"poses", "trans", "betas", "gender", "mocap_framerate"}
    n = len(CLIP["frames"])
    assert npz["poses"].shape == (n, 72) and npz["trans"].shape == (n, 3)
    assert float(npz["mocap_framerate"]) == CLIP["fps"]
    assert str(npz["gender"]) == "neutral"
    q = _quat_from_axis_angle(npz["poses"].reshape(n, 24, 3))
    # AMASS is z up: undo the +90° turn about x on the root.
    zup_to_yup = np.array([np.sqrt(0.5), -np.sqrt(0.5), 0, 0])
    q[:, 0] = _quat_mul(np.broadcast_to(zup_to_yup, (n, 4)), q[:, 0])
    truth = np.array([f["rot_wxyz"] for f in CLIP["frames"]])
    truth /= np.linalg.norm(truth, axis=-1, keepdims=True)
    assert _angle_deg(q, truth).max() < 0.1
    x, y, z = np.array([f["root_m"] for f in CLIP["frames"]]).T
    np.testing.assert_allclose(npz["trans"], np.stack([x, -z, y], axis=-1), atol=1e-5)


def test_recovered_capture_if_the_browser_suite_made_one():
    path = FRESH / "recovered-demo.uiprec"
    if not path.exists():
        pytest.skip("run tests/browser/recordings.test.mjs first")
    rec = load_recording(path)
    assert rec.manifest["recovered"] is True
    assert rec.manifest["duration_s"] >= 29
    assert rec.packets[-1][0] >= 29
    t = rec.times_s
    assert np.all(np.diff(t[: 60]) > 0)


def test_damaged_files_say_what_is_wrong(tmp_path):
    good = (FIXTURES / "browser-made.uiprec").read_bytes()
    with pytest.raises(RecordingFileError, match="damaged or cut short"):
        load_recording(good[: len(good) // 2])
    with pytest.raises(RecordingFileError, match="not a recording"):
        load_recording(b"hello")
    flipped = bytearray(good)
    flipped[len(good) // 3] ^= 0x04
    with pytest.raises(RecordingFileError):
        load_recording(bytes(flipped))
