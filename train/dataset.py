"""Build training and test shards from real mocap: import, simulate six nodes, fuse.

    python -m train.dataset                      # every clip of train and test
    python -m train.dataset --splits test --limit 20
    python -m train.dataset --perturb noise=2.0  # robustness test shards (see below)
    python -m train.dataset --source DIR         # your own clips: a folder is a dataset (below)
    python -m train.dataset --part 1/4           # a quarter of the clips (another machine builds the rest) ...
    python -m train.dataset --merge              # ... and the parts, copied together, merged

For every clip of `../shared/data/mocap/splits.json` (archives read in place with
`tarfile`), or of the folder `--source DIR`: import onto the canonical body
(`uip_core.import_bvh` / `import_asf_amc` / `import_smpl`),
augment (train only: left/right mirror, speed 0.8-1.2x, body height 1.5-2.0 m, and half
the clips played backwards, `--reverse-fraction F`; mount jitter is part of
every simulation), simulate what six nodes would emit in the live wire
format with a still T-pose prefix (`uip_core.simulate`), run the real host pipeline on
it with the same calibration steps a user performs (`uip_core.Pipeline`, with the
distance filter the app then runs: the body EKF, or `--distance-filter pairs`), and store the
model inputs with ground truth in the shard format of `docs/dataset.md`.

Deterministic: every random choice derives from `--seed` and the clip's name. Cached: a
split whose `meta.json` records the same configuration is not rebuilt. Each shard's
`sha256` in `meta.json` hashes its arrays (names, dtypes, shapes, bytes), not the zip file,
so two builds can be compared.

A folder (`--source DIR`): every `.bvh`, `.amc` (with the `.asf` beside it) and
AMASS-style `.npz` (`poses`, `trans`, `mocap_framerate`; z up; an `.npz` without `poses`,
like AMASS's `shape.npz`, is no clip) below DIR, in sorted path order. BVH rigs are recognised by their joint names (uip-motion); a `joint_map.json` in a
clip's folder or any folder above it (up to DIR) maps other rigs. The split: `--split FILE`
(`{"train": [patterns], "test": [patterns]}`, shell patterns on the path relative to DIR,
`*` within one folder, `**` across folders; a clip matching both is an error, one matching
neither is skipped), else the builder proposes one by subject (the file name up to its
first `_`) or by folder (`--propose-split folder`), whole groups to test until it holds
10 % of the clips, and writes it to `<out>/split.json` to edit and pass back.

Parts (`--part K/N`): only the clips whose name hashes to part K, into
`<out>/<split>-part-K-of-N/`. `--merge` (with the same other arguments) puts the N parts'
clips back in the full build's order and writes `<out>/<split>/`: the same shards, byte
for byte in their arrays, as one full build.

Robustness shards (`--perturb`, test split, written to `<out>/test-<name>/`):
`noise=K` scales the UWB noise by K (paper Fig. 9); `nlos_bias=B` adds the harsher
variant's NLOS range bias, B m per unit occluded fraction (the default is Eq. 11's
zero-mean noise; `uip_sim::NLOS_BIAS_VARIANT_M` is 0.10); `drop=F` removes the ranging
reports of a random fraction F of rounds; `missing=NODE` removes every ranging report
of one node (e.g. `missing=left_wrist`).
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import re
import subprocess
import sys
import tarfile
import time
import zlib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from train.rotations import quat_wxyz_to_rotmat

REPO = Path(__file__).resolve().parents[1]
FORMAT = 1
SENSORS = ["left_wrist", "right_wrist", "left_knee", "right_knee", "head", "pelvis"]
PAIRS = [(a, b) for i, a in enumerate(SENSORS) for b in SENSORS[i + 1:]]
# Segment whose orientation each node follows (SMPL joint index): forearms, shanks, head, pelvis.
SEGMENT_JOINT = [18, 19, 4, 5, 15, 0]
FOOT_JOINTS = [10, 11]  # l_foot, r_foot
FPS = 60
# A joint centre accelerating faster than this (100 g) is a capture glitch (a marker swap,
# a joint flipped for a frame), not motion: a punch or a sprint's foot strike stays far
# below it. Clips over it are reported by the build (`suspect_clips`), not changed.
NONPHYSICAL_JOINT_ACC_MPS2 = 1000.0


@dataclass
class BuildConfig:
    seed: int = 0
    shard_frames: int = 60_000          # ~75 MB per shard of float32
    height_range_m: tuple = (1.5, 2.0)  # train: uniform; test: fixed
    test_height_m: float = 1.75
    speed_range: tuple = (0.8, 1.2)     # train only
    mirror_probability: float = 0.5     # train only
    reverse_fraction: float = 0.5       # train only: this share of the clips (by name hash) played backwards
    min_clip_s: float = 1.0             # shorter clips are skipped (reported)
    contact_speed_mps: float = 0.1      # foot contact: slower than this ...
    contact_height_m: float = 0.05      # ... and this close to its lowest height in the clip
    uwb_noise_scale: float = 1.0        # perturbations (test robustness shards)
    uwb_nlos_bias_per_fraction_m: float = 0.0  # 0: Eq. 11 (zero-mean); > 0: the NLOS-bias variant
    drop_round_fraction: float = 0.0
    missing_node: str = ""
    distance_filter: str = "body"       # the pipeline's distance filter: "body" (one body EKF) or "pairs" (15 pair EKFs)


def shared_dir() -> Path:
    return Path(os.environ.get("UIP_SHARED", REPO.parent / "shared"))


def clip_seed(seed: int, name: str) -> int:
    return zlib.crc32(f"{seed}:{name}".encode()) & 0x7FFF_FFFF


def is_reversed(cfg: BuildConfig, name: str) -> bool:
    """Whether a train clip is played backwards: by a hash of its name, apart from the clip's
    random stream, so the other augmentations of every clip stay what they are without it.
    The archives hold almost no backward walking (one CMU clip); a model trained on forward
    motion alone walks the wrong way when the wearer steps back (docs/results/pose.md)."""
    return clip_seed(cfg.seed, f"reverse:{name}") < cfg.reverse_fraction * 0x8000_0000


# --- reading the archives -------------------------------------------------------------

def iter_clips(split: str, limit: int | None):
    """Yields (name, kind, payload) for the split's clips in archive order; payload is
    the BVH text or (asf_text, asf_name, amc_text, amc_name)."""
    splits = json.loads((shared_dir() / "data" / "mocap" / "splits.json").read_text())
    count = 0
    for entry in splits[split]:
        path = shared_dir() / "data" / "mocap" / entry["archive"]
        with tarfile.open(path, mode="r:xz") as tar:
            asf: dict[str, tuple[str, str]] = {}
            pending_amc = []
            for member in tar:
                if not member.isfile() or not member.name.startswith(entry["prefix"]):
                    continue
                name = f"{entry['archive']}/{member.name}"
                if member.name.endswith(".bvh"):
                    yield name, "bvh", tar.extractfile(member).read().decode("latin-1")
                    count += 1
                elif member.name.endswith(".asf"):
                    asf[str(Path(member.name).parent)] = (tar.extractfile(member).read().decode("latin-1"), member.name)
                elif member.name.endswith(".amc"):
                    pending_amc.append((name, member.name, tar.extractfile(member).read().decode("latin-1")))
                else:
                    continue
                if limit is not None and count >= limit:
                    return
            for name, member_name, amc in pending_amc:
                subject = asf.get(str(Path(member_name).parent))
                if subject is None:
                    yield name, "error", f"no .asf skeleton beside {member_name}"
                else:
                    yield name, "amc", (subject[0], subject[1], amc, member_name)
                count += 1
                if limit is not None and count >= limit:
                    return


CLIP_SUFFIXES = (".bvh", ".amc", ".npz")
JOINT_MAP_FILE = "joint_map.json"
PROPOSED_TEST_FRACTION = 0.1


def iter_folder_clips(root: Path, split_def: dict, split: str, limit: int | None):
    """Yields (name, kind, payload) for the clips below `root` that `split_def` puts in
    `split`, sorted by path; payload is a path (read by the worker, so a `--part` build
    reads only its own files), with the joint map or skeleton it needs."""
    count = 0
    for rel, path in folder_clip_paths(root):
        if split_of(rel, split_def) != split:
            continue
        name = f"{root.name}/{rel}"
        suffix = path.suffix.lower()
        if suffix == ".bvh":
            joint_map = next((d / JOINT_MAP_FILE for d in [path.parent, *path.parent.parents]
                              if (d / JOINT_MAP_FILE).is_file() and (d == root or root in d.parents)), None)
            yield name, "bvh_file", (str(path), joint_map.read_text() if joint_map else None)
        elif suffix == ".npz":
            yield name, "npz_file", str(path)
        else:
            asf = asf_for(path)
            if asf is None:
                yield name, "error", f"no .asf skeleton beside {rel}"
            else:
                yield name, "amc_file", (str(asf), str(path))
        count += 1
        if limit is not None and count >= limit:
            return


def folder_clip_paths(root: Path) -> list[tuple[str, Path]]:
    if not root.is_dir():
        raise SystemExit(f"--source {root}: not a folder")
    return sorted((p.relative_to(root).as_posix(), p) for p in root.rglob("*")
                  if p.suffix.lower() in CLIP_SUFFIXES and p.is_file() and not shape_only(p))


def shape_only(path: Path) -> bool:
    """An `.npz` without `poses`: AMASS's per-subject `shape.npz` (betas), not a clip."""
    if path.suffix.lower() != ".npz":
        return False
    try:
        with np.load(path) as z:  # reads the zip's directory only
            return "poses" not in z.files
    except (OSError, ValueError):
        return False  # unreadable: let the import report it


def asf_for(amc: Path) -> Path | None:
    """The .asf beside an .amc: the only one, else the one its name starts with (CMU: 02.asf, 02_01.amc)."""
    asfs = sorted(amc.parent.glob("*.asf"))
    if len(asfs) == 1:
        return asfs[0]
    return next((a for a in asfs if amc.stem.startswith(a.stem)), None)


def pattern_regex(pattern: str) -> re.Pattern:
    """A split pattern as a regex: `**` any path, `*` and `?` within one folder. By hand:
    `fnmatch` lets `*` cross folders and `glob.translate` is Python >= 3.13."""
    out, i = "", 0
    while i < len(pattern):
        if pattern.startswith("**/", i):
            out, i = out + "(?:.*/)?", i + 3
        elif pattern.startswith("**", i):
            out, i = out + ".*", i + 2
        elif pattern[i] in "*?":
            out, i = out + ("[^/]*" if pattern[i] == "*" else "[^/]"), i + 1
        else:
            out, i = out + re.escape(pattern[i]), i + 1
    return re.compile(out + r"\Z")


def split_of(rel: str, split_def: dict) -> str | None:
    hits = [s for s in ("train", "test") if any(pattern_regex(p).match(rel) for p in split_def.get(s, []))]
    if len(hits) > 1:
        raise SystemExit(f"split: {rel} matches both train and test patterns")
    return hits[0] if hits else None


def read_split(path: Path) -> dict:
    split_def = json.loads(path.read_text())
    if not isinstance(split_def, dict) or not all(isinstance(split_def.get(s, []), list) for s in ("train", "test")):
        raise SystemExit(f"{path}: expected {{\"train\": [patterns], \"test\": [patterns]}}")
    return {s: [str(p) for p in split_def.get(s, [])] for s in ("train", "test")}


def propose_split(root: Path, by: str, seed: int) -> dict:
    """Whole groups (subjects or folders, never single clips) to test, in an order drawn
    from `seed`, until test holds PROPOSED_TEST_FRACTION of the clips; the rest train."""
    groups: dict[str, list[str]] = {}
    for rel, path in folder_clip_paths(root):
        parent = path.parent.relative_to(root).as_posix()
        prefix = "" if parent == "." else glob_escape(parent) + "/"
        if by == "folder":
            groups.setdefault(parent, []).append(prefix + "*")
        else:
            subject = path.stem.split("_")[0]
            groups.setdefault(subject, []).append(prefix + glob_escape(subject) + ("_*" if "_" in path.stem else ".*"))
    if len(groups) < 2:
        raise SystemExit(f"{root}: {len(groups)} {by} group(s): cannot propose a split by {by}; "
                         "try --propose-split folder/subject or write one (--split FILE)")
    total = sum(len(v) for v in groups.values())
    order = sorted(groups, key=lambda g: clip_seed(seed, g))
    test: list[str] = []
    for g in order[:-1]:
        if sum(len(groups[t]) for t in test) >= PROPOSED_TEST_FRACTION * total:
            break
        test.append(g)
    patterns = {s: sorted({p for g in gs for p in groups[g]}) for s, gs in
                (("test", test), ("train", [g for g in order if g not in test]))}
    return {"by": by, "groups": {"test": sorted(test), "train": sorted(g for g in order if g not in test)}, **patterns}


def glob_escape(text: str) -> str:
    return re.sub(r"([*?\[\]])", r"[\1]", text)


def parse_part(spec: str | None) -> tuple[int, int] | None:
    if spec is None:
        return None
    k, _, n = spec.partition("/")
    if not (k.isdigit() and n.isdigit() and 1 <= int(k) <= int(n)):
        raise SystemExit(f"--part {spec!r}: expected K/N with 1 <= K <= N")
    return int(k), int(n)


def in_part(name: str, part: tuple[int, int] | None) -> bool:
    """Clips go to parts by a hash of their name: stable whatever else is in the folder."""
    return part is None or zlib.crc32(name.encode()) % part[1] == part[0] - 1


# --- one clip ---------------------------------------------------------------------------

def perturb(notifications, cfg: BuildConfig, rng: np.random.Generator):
    """Removes ranging reports as the robustness settings ask, re-encoding through the
    Rust encoder (the only one)."""
    import uip_core

    if cfg.drop_round_fraction <= 0 and not cfg.missing_node:
        return notifications
    dropped_rounds: dict[int, bool] = {}

    def keep(p):
        if p["body"]["kind"] not in ("uwb_timestamps", "uwb_distances"):
            return True
        if p["node"] == cfg.missing_node:
            return False
        r = p["body"]["round"]
        if r not in dropped_rounds:
            dropped_rounds[r] = rng.random() < cfg.drop_round_fraction
        return not dropped_rounds[r]

    out = []
    for t, data in notifications:
        packets = uip_core.decode_packets(data)
        kept = []
        for p in packets:
            if p["body"]["kind"] == "gateway":
                inner = [q for q in p["body"]["packets"] if keep(q)]
                if inner:
                    kept.append({**p, "body": {**p["body"], "packets": inner}})
            elif keep(p):
                kept.append(p)
        if kept:
            out.append((t, uip_core.encode_packets(kept)))
    return out


def process_clip(job):
    """Import, augment, simulate and fuse one clip; returns (clip meta, arrays) or
    (skip record, None)."""
    import uip_core

    name, kind, payload, split, cfg_dict = job
    cfg = BuildConfig(**cfg_dict)
    seed = clip_seed(cfg.seed, name)
    rng = np.random.default_rng(seed)
    try:
        if kind == "error":
            raise ValueError(payload)
        if kind == "bvh":
            motion = uip_core.import_bvh(payload, name)
        elif kind == "bvh_file":
            path, joint_map = payload
            motion = uip_core.import_bvh(Path(path).read_text(encoding="latin-1"), name, joint_map)
        elif kind == "amc_file":
            asf, amc = (Path(p) for p in payload)
            motion = uip_core.import_asf_amc(asf.read_text(encoding="latin-1"), asf.name,
                                             amc.read_text(encoding="latin-1"), name)
        elif kind == "npz_file":
            motion = import_amass_npz(Path(payload), name)
        else:
            asf_text, asf_name, amc_text, amc_name = payload
            motion = uip_core.import_asf_amc(asf_text, asf_name, amc_text, amc_name)
        mirrored, speed, height, backwards = False, 1.0, cfg.test_height_m, False
        if split == "train":
            backwards = is_reversed(cfg, name)
            if backwards:
                motion = motion.time_reversed()
            mirrored = bool(rng.random() < cfg.mirror_probability)
            speed = float(rng.uniform(*cfg.speed_range))
            height = float(rng.uniform(*cfg.height_range_m))
            if mirrored:
                motion = motion.mirrored()
            if abs(speed - 1.0) > 1e-9:
                motion = motion.time_scaled(speed)
        if motion.frames < cfg.min_clip_s * FPS:
            raise ValueError(f"{motion.frames} frames: shorter than {cfg.min_clip_s} s")
        sim = uip_core.simulate(motion, height, seed, uwb_noise_scale=cfg.uwb_noise_scale,
                                uwb_nlos_bias_per_fraction_m=cfg.uwb_nlos_bias_per_fraction_m)
        notes = perturb(sim["notifications"], cfg, rng)
        frames, normaliser_m = fuse(notes, sim, height, cfg.distance_filter)
        arrays = targets(motion, sim, frames, normaliser_m, height, cfg)
    except (ValueError, RuntimeError, OSError, KeyError) as e:
        return {"name": name, "reason": str(e)}, None
    peak, peak_frame = peak_joint_acceleration(arrays["joint_pos_world"])
    meta = {"name": name, "frames": int(arrays["model_input"].shape[0]), "mirrored": mirrored, "reversed": backwards,
            "speed": round(speed, 4), "height_m": round(height, 4), "seed": seed, "skeleton": motion.skeleton,
            "tpose_heading_rad": round(float(sim["tpose_heading_rad"]), 6),
            "peak_joint_acc_mps2": round(peak, 1), "peak_joint_acc_frame": peak_frame}
    return meta, arrays


def peak_joint_acceleration(joint_pos: np.ndarray) -> tuple[float, int]:
    """The largest acceleration of any joint (second difference at FPS, m/s^2) of a clip's
    joint positions (T, J, 3), and the frame it is at (0, 0 for under three frames)."""
    if len(joint_pos) < 3:
        return 0.0, 0
    p = joint_pos.astype(np.float64)
    acc = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1).max(axis=-1) * FPS * FPS  # (T - 2,)
    frame = int(acc.argmax())
    return float(acc[frame]), frame + 1


def import_amass_npz(path: Path, name: str):
    """An AMASS-style `.npz`: `poses` (N, >= 72) axis-angle, `trans` (N, 3) m, z up, and
    `mocap_framerate` (AMASS SMPL-H) or `mocap_frame_rate` (SMPL-X). Without an SMPL model
    the subject's leg length is unknown, so its translation is kept unscaled."""
    import uip_core

    with np.load(path) as z:
        missing = [k for k in ("poses", "trans") if k not in z]
        rate = next((k for k in ("mocap_framerate", "mocap_frame_rate") if k in z), None)
        if missing or rate is None:
            raise ValueError(f"not an AMASS-style motion file: no {', '.join(missing or ['mocap_framerate'])} "
                             f"(has {', '.join(z.files)})")
        poses, trans, fps = z["poses"].astype(np.float64), z["trans"].astype(np.float64), float(z[rate])
    return uip_core.import_smpl(poses, trans, fps, name, z_up=True)


def fuse(notifications, sim, height_m, distance_filter="pairs"):
    """The live pipeline on the simulated stream, calibrated on the still T-pose prefix
    exactly as a user's still and T-pose steps would be. Returns its frames and the
    distance normaliser it divided the distances by (m)."""
    import uip_core

    pipeline = uip_core.Pipeline(body_height_m=height_m, distance_filter=distance_filter)
    still_end = sim["still_s"]
    window = (0.5, still_end - 0.25)
    calibrated = False
    for t, data in notifications:
        if not calibrated and t > still_end:
            pipeline.poll(t)
            pipeline.calibrate("still", *window)
            pipeline.calibrate("tpose", *window)
            calibrated = True
        pipeline.push(data, t)
        pipeline.poll(t)
    if not calibrated:
        raise ValueError("stream ended inside the calibration prefix")
    pipeline.poll(notifications[-1][0] + 1.0)
    return pipeline.take_frames(), pipeline.distance_normaliser_m


def capture_yaw(heading_rad: float) -> np.ndarray:
    """(3, 3) rotation about +y by -heading: the motion's world -> the capture world, the
    pipeline's (the T-pose calibration turns the wearer's facing then to +z). The app
    draws the body and its path in this world, so translation is scored in it."""
    from train.shards import yaw_rotmat

    return yaw_rotmat(-np.degrees(heading_rad))


def targets(motion, sim, frames, normaliser_m, height_m, cfg: BuildConfig):
    """Aligns pipeline frames with ground truth and computes every target of the shard."""
    import uip_core

    # Pipeline frame times are host times: the node clock mapped with the link's
    # minimum latency folded in, a few ms after the true time; take the nearest truth
    # frame (60 Hz grid) to the frame time minus the simulated minimum latency.
    latency_s = 0.002
    t_truth = sim["time_s"]
    idx = np.clip(np.searchsorted(t_truth, frames["time_s"] - latency_s - 0.5 / FPS), 0, len(t_truth) - 1)
    clip_frame = sim["clip_frame"][idx]
    keep = clip_frame >= 0
    if keep.sum() < cfg.min_clip_s * FPS:
        raise ValueError("too few frames after the calibration prefix")
    idx, c = idx[keep], clip_frame[keep]
    fk = uip_core.forward_kinematics(motion, height_m)
    joint_pos = fk["joint_pos_world"][c]                      # (T, 24, 3)
    pelvis_rot = quat_wxyz_to_rotmat(fk["joint_rot_world_wxyz"][c, 0])  # (T, 3, 3)
    mounts = sim["sensor_pos_world"][idx]                     # (T, 6, 3), as worn
    leaf = mounts[:, :5] - mounts[:, 5:6]
    leaf_pos_root = np.einsum("tji,tkj->tki", pelvis_rot, leaf)  # R^T (p_i - p_root)
    root = joint_pos[:, 0]
    root_vel = np.diff(root, axis=0, prepend=root[:1])         # m/frame
    root_vel_root = np.einsum("tji,tj->ti", pelvis_rot, root_vel)
    foot = joint_pos[:, FOOT_JOINTS]                            # (T, 2, 3)
    speed = np.linalg.norm(np.diff(foot, axis=0, prepend=foot[:1]), axis=-1) * FPS
    low = np.percentile(foot[..., 1], 5, axis=0)
    contact = (speed < cfg.contact_speed_mps) & (foot[..., 1] < low + cfg.contact_height_m)
    f32 = np.float32
    to_capture = capture_yaw(float(sim["tpose_heading_rad"]))
    return {
        "model_input": frames["model_input"][keep].astype(f32),
        "leaf_pos_root": leaf_pos_root.astype(f32),
        "pose_local_wxyz": motion.local_rotations_wxyz[c].astype(f32),
        "joint_pos_world": (joint_pos @ to_capture.T).astype(f32),  # capture world
        "root_trans": (root @ to_capture.T).astype(f32),  # capture world
        "distance_normaliser_m": np.full(len(root), normaliser_m, f32),
        "root_vel_root": root_vel_root.astype(f32),
        "contact": contact.astype(f32),
        "distance_true_m": sim["distance_m"][idx].astype(f32),
        "occluded_fraction": sim["occluded_fraction"][idx].astype(f32),
        "acc_mag": np.linalg.norm(frames["acc_world_mps2"][keep], axis=-1).astype(f32),
    }


# --- shards -----------------------------------------------------------------------------

class ShardWriter:
    def __init__(self, out: Path, shard_frames: int):
        self.out, self.shard_frames = out, shard_frames
        self.parts: list[dict] = []
        self.heights: list[float] = []
        self.frames = 0
        self.index = 0
        self.sizes: list[int] = []
        self.digests: list[str] = []

    def add(self, meta: dict, arrays: dict) -> int:
        self.parts.append(arrays)
        self.heights.append(meta["height_m"])
        self.frames += meta["frames"]
        shard = self.index
        if self.frames >= self.shard_frames:
            self.flush()
        return shard

    def flush(self):
        if not self.parts:
            return
        lengths = [p["model_input"].shape[0] for p in self.parts]
        data = {k: np.concatenate([p[k] for p in self.parts]) for k in self.parts[0]}
        data["clip_offsets"] = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
        data["body_height_m"] = np.asarray(self.heights, np.float32)
        path = self.out / f"shard-{self.index:04d}.npz"
        np.savez(path, **data)
        self.sizes.append(path.stat().st_size)
        self.digests.append(arrays_digest(data))
        self.parts, self.heights, self.frames = [], [], 0
        self.index += 1


def arrays_digest(arrays: dict[str, np.ndarray]) -> str:
    """sha256 of a shard's arrays (names, dtypes, shapes, bytes): the zip file itself
    carries write times."""
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def git_sha() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True).stdout.strip()
    except OSError:
        return "unknown"


@dataclass
class Source:
    """Where the clips come from: the shared archives (`splits.json`), or a folder with its split."""
    folder: Path | None = None
    split_def: dict | None = None

    def clips(self, split: str, limit: int | None):
        if self.folder is None:
            return iter_clips(split, limit)
        return iter_folder_clips(self.folder, self.split_def, split, limit)

    def key(self, split: str) -> dict:
        if self.folder is not None:
            return {"source": {"folder": self.folder.name, "split": self.split_def}}
        return {"archives": archives_key(split)}


def archives_key(split: str) -> list:
    """What a build of `split` from the shared archives reads: each entry of splits.json
    with its archive's size, so an archive added to the split (or replaced) rebuilds it
    instead of reusing a build that never saw it."""
    mocap = shared_dir() / "data" / "mocap"
    entries = json.loads((mocap / "splits.json").read_text())[split]

    def size(archive: str) -> int | None:
        path = mocap / archive
        return path.stat().st_size if path.exists() else None

    return [{**e, "bytes": size(e["archive"])} for e in entries]


def split_key(split: str, cfg: BuildConfig, limit: int | None, source: Source) -> str:
    return hashlib.sha256(json.dumps({"format": FORMAT, "split": split, "limit": limit,
                                      "config": dataclasses.asdict(cfg), **source.key(split)}, sort_keys=True).encode()).hexdigest()


def part_label(split: str, part: tuple[int, int]) -> str:
    return f"{split}-part-{part[0]}-of-{part[1]}"


def build_split(split: str, out: Path, cfg: BuildConfig, workers: int, limit: int | None, label: str | None = None,
                source: Source | None = None, part: tuple[int, int] | None = None):
    from tqdm import tqdm

    source = source or Source()
    label = label or (part_label(split, part) if part else split)
    dest = out / label
    full_key = split_key(split, cfg, limit, source)
    config_key = full_key if part is None else hashlib.sha256(f"{full_key}:part {part}".encode()).hexdigest()
    meta_path = dest / "meta.json"
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        if old.get("builder", {}).get("config_key") == config_key:
            print(f"{label}: cached ({old['total_frames']} frames in {len(old['shards'])} shards) at {dest}")
            return old
    dest.mkdir(parents=True, exist_ok=True)
    for stale in dest.glob("shard-*.npz"):
        stale.unlink()
    t0 = time.time()
    writer = ShardWriter(dest, cfg.shard_frames)
    clips, skipped = [], []
    jobs = ((order, (name, kind, payload, split, dataclasses.asdict(cfg)))
            for order, (name, kind, payload) in enumerate(source.clips(split, limit)) if in_part(name, part))
    with ProcessPoolExecutor(max_workers=workers) as pool, tqdm(desc=label, unit="clip") as bar:
        orders: list[int] = []

        def numbered():
            for order, job in jobs:
                orders.append(order)
                yield job

        # map keeps order, so shards are deterministic whatever the scheduling.
        for i, (meta, arrays) in enumerate(pool.map(process_clip, numbered(), chunksize=4)):
            bar.update(1)
            meta["order"] = orders[i]  # in the full build's clip order, for merging parts
            if arrays is None:
                skipped.append(meta)
                continue
            meta["shard"] = writer.add(meta, arrays)
            clips.append(meta)
    writer.flush()
    meta = write_meta(dest, split, label, clips, skipped, writer, cfg, config_key, limit, t0,
                      {"part": list(part), "full_config_key": full_key} if part else {})
    for s in skipped[:10]:
        print(f"  skipped {s['name']}: {s['reason']}")
    return meta


def write_meta(dest: Path, split: str, label: str, clips: list, skipped: list, writer: ShardWriter, cfg: BuildConfig,
               config_key: str, limit: int | None, t0: float, extra: dict) -> dict:
    total = sum(c["frames"] for c in clips)
    suspect = [c["name"] for c in clips if c.get("peak_joint_acc_mps2", 0.0) > NONPHYSICAL_JOINT_ACC_MPS2]
    meta = {
        "format": FORMAT, "split": split, "label": label, "fps": FPS, "sensors": SENSORS, "pairs": PAIRS,
        "clips": clips, "skipped": skipped, "suspect_clips": suspect, "total_frames": total,
        "shards": [{"file": f"shard-{i:04d}.npz", "bytes": b, "sha256": d}
                   for i, (b, d) in enumerate(zip(writer.sizes, writer.digests))],
        "builder": {"git": git_sha(), "config": dataclasses.asdict(cfg), "config_key": config_key,
                    "limit": limit, "wall_s": round(time.time() - t0, 1), **extra},
    }
    (dest / "meta.json").write_text(json.dumps(meta, indent=1))
    mb = sum(writer.sizes) / 2**20
    print(f"{label}: {len(clips)} clips, {total} frames ({total / FPS / 60:.1f} min), "
          f"{len(writer.sizes)} shards, {mb:.0f} MiB, {len(skipped)} skipped, {time.time() - t0:.0f} s")
    if suspect:
        peaks = {c["name"]: c for c in clips}
        print(f"  {len(suspect)} clips with a joint accelerating over {NONPHYSICAL_JOINT_ACC_MPS2:.0f} m/s^2 "
              f"(capture glitches; kept, listed in meta.json suspect_clips):")
        for name in suspect[:10]:
            c = peaks[name]
            print(f"    {name}: {c['peak_joint_acc_mps2']:.0f} m/s^2 at frame {c['peak_joint_acc_frame']}")
    return meta


def merge_parts(split: str, out: Path, cfg: BuildConfig, limit: int | None, source: Source) -> dict:
    """`<out>/<split>-part-K-of-N/` (all N, built with this configuration) into `<out>/<split>/`,
    clips in the full build's order: the shards a full build writes."""
    full_key = split_key(split, cfg, limit, source)
    parts = sorted(out.glob(f"{split}-part-*-of-*"))
    if not parts:
        raise SystemExit(f"--merge: no {out}/{split}-part-K-of-N folders")
    metas = [json.loads((p / "meta.json").read_text()) for p in parts]
    n = metas[0]["builder"]["part"][1]
    found = sorted(m["builder"]["part"][0] for m in metas if m["builder"]["part"][1] == n)
    if found != list(range(1, n + 1)) or len(metas) != n:
        raise SystemExit(f"--merge: {split} needs parts 1..{n} of {n}, found {[p.name for p in parts]}")
    for p, m in zip(parts, metas):
        if m["builder"].get("full_config_key") != full_key:
            raise SystemExit(f"--merge: {p} was built with another configuration or source than this command's")
    t0 = time.time()
    dest = out / split
    dest.mkdir(parents=True, exist_ok=True)
    for stale in dest.glob("shard-*.npz"):
        stale.unlink()
    writer = ShardWriter(dest, cfg.shard_frames)
    entries = sorted(((c["order"], i, c) for i, m in enumerate(metas) for c in m["clips"]), key=lambda e: e[0])
    position: list[dict] = []  # part -> (shard, name) -> index of the clip in its shard
    for m in metas:
        counts: dict[int, int] = {}
        position.append({})
        for c in m["clips"]:
            position[-1][c["shard"], c["name"]] = counts.get(c["shard"], 0)
            counts[c["shard"]] = counts.get(c["shard"], 0) + 1
    loaded: dict[int, tuple[int, dict]] = {}  # part -> (shard index, arrays), one shard per part at a time
    clips = []
    for _, i, c in entries:
        if loaded.get(i, (None,))[0] != c["shard"]:
            with np.load(parts[i] / f"shard-{c['shard']:04d}.npz") as z:
                loaded[i] = (c["shard"], {k: z[k] for k in z.files})
        data = loaded[i][1]
        k = position[i][c["shard"], c["name"]]
        lo, hi = data["clip_offsets"][k], data["clip_offsets"][k + 1]
        arrays = {key: a[lo:hi] for key, a in data.items() if key not in ("clip_offsets", "body_height_m")}
        c = {**c}
        c["shard"] = writer.add(c, arrays)
        clips.append(c)
    writer.flush()
    skipped = sorted((s for m in metas for s in m["skipped"]), key=lambda s: s["order"])
    return write_meta(dest, split, split, clips, skipped, writer, cfg, full_key, limit, t0,
                      {"merged_from": [p.name for p in parts]})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--splits", default="train,test")
    ap.add_argument("--out", type=Path, default=REPO / "train" / "data")
    ap.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1))
    ap.add_argument("--limit", type=int, default=None, help="at most this many clips per split (before --part)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--shard-frames", type=int, default=BuildConfig.shard_frames, help="frames per shard")
    ap.add_argument("--reverse-fraction", type=float, default=BuildConfig.reverse_fraction,
                    help="train split: this share of the clips played backwards (0..1)")
    ap.add_argument("--distance-filter", choices=("pairs", "body"), default=BuildConfig.distance_filter,
                    help="the pipeline's distance filter (both splits)")
    ap.add_argument("--perturb", action="append", default=[],
                    help="robustness test shards: noise=K, nlos_bias=B, drop=F or missing=NODE (repeatable)")
    ap.add_argument("--source", type=Path, default=None, help="a folder of BVH, ASF/AMC and AMASS .npz clips")
    ap.add_argument("--split", type=Path, default=None, help="the folder's split file (default: proposed)")
    ap.add_argument("--propose-split", choices=("subject", "folder"), default="subject",
                    help="how the builder groups a folder's clips when it proposes the split")
    ap.add_argument("--part", default=None, help="K/N: build only part K of N (clips by name hash)")
    ap.add_argument("--merge", action="store_true", help="merge <out>/<split>-part-K-of-N into <out>/<split>")
    args = ap.parse_args(argv)
    if not 0.0 <= args.reverse_fraction <= 1.0:
        ap.error(f"--reverse-fraction {args.reverse_fraction}: must be within 0..1")
    cfg = BuildConfig(seed=args.seed, shard_frames=args.shard_frames, distance_filter=args.distance_filter)
    # Train-only augmentations are no-ops on the test split; reverse_fraction is zeroed there
    # as well so the test build's key does not change with the train split's setting.
    split_cfg = {"train": dataclasses.replace(cfg, reverse_fraction=args.reverse_fraction),
                 "test": dataclasses.replace(cfg, reverse_fraction=0.0)}
    part = parse_part(args.part)
    if args.merge and part:
        ap.error("--merge and --part exclude each other")
    source = Source()
    if args.source is not None:
        folder = args.source.resolve()
        if args.split is not None:
            split_def = read_split(args.split)
        else:
            split_def = propose_split(folder, args.propose_split, args.seed)
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "split.json").write_text(json.dumps(split_def, indent=1) + "\n")
            print(f"split proposed by {args.propose_split}: test {split_def['groups']['test']}, "
                  f"train {len(split_def['groups']['train'])} groups; written to {args.out / 'split.json'} "
                  f"(edit it and pass --split to change it)")
        source = Source(folder, {"train": split_def["train"], "test": split_def["test"]})
    elif args.split is not None:
        ap.error("--split needs --source (the shared archives' split is splits.json)")
    if args.perturb:
        for spec in args.perturb:
            key, _, value = spec.partition("=")
            variant = {"noise": {"uwb_noise_scale": float(value or 1)},
                       "nlos_bias": {"uwb_nlos_bias_per_fraction_m": float(value or 0.1)},
                       "drop": {"drop_round_fraction": float(value or 0.1)},
                       "missing": {"missing_node": value}}.get(key)
            if variant is None or (key == "missing" and value not in SENSORS):
                ap.error(f"bad --perturb {spec!r}")
            build_split("test", args.out, dataclasses.replace(split_cfg["test"], **variant), args.workers, args.limit,
                        label=f"test-{key}-{value}", source=source)
        return
    for split in args.splits.split(","):
        if split not in ("train", "test"):
            ap.error(f"unknown split {split!r}")
        if args.merge:
            merge_parts(split, args.out, split_cfg[split], args.limit, source)
        else:
            build_split(split, args.out, split_cfg[split], args.workers, args.limit, source=source, part=part)


if __name__ == "__main__":
    sys.exit(main())
