"""Reads training shards (`docs/dataset.md`, format 1) and cuts them into training windows.

    clips = load_split("train/data/train")       # list[Clip], one per mocap clip
    train, val = split_train_val(clips, 0.05, seed=1337)  # by whole groups of near-repeats
    batches = WindowSampler(train, seq_len=120, batch_size=32, seed=1)
    batch = batches.sample()                       # dict of torch tensors, (B, T, ...)
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from train.layout import (ACC, DIST, FPS, INPUT_DIM, N_PAIRS, N_SENSORS, ORI, PAIRS_OF_SENSOR,
                          REDUCED_JOINTS, ROOT_SENSOR, SENSORS)
from train.rotations import quat_wxyz_to_rotmat

# Per-frame keys and their trailing shape (docs/dataset.md).
SHAPES = {
    "model_input": (INPUT_DIM,), "leaf_pos_root": (5, 3), "pose_local_wxyz": (24, 4), "joint_pos_world": (24, 3),
    "root_trans": (3,), "root_vel_root": (3,), "contact": (2,), "distance_true_m": (N_PAIRS,),
    "occluded_fraction": (N_PAIRS,), "acc_mag": (6,), "distance_normaliser_m": (),
}
TRAIN_KEYS = ("model_input", "leaf_pos_root", "pose_local_wxyz", "contact", "root_vel_root", "distance_true_m",
              "distance_normaliser_m")
EVAL_KEYS = TRAIN_KEYS + ("root_trans", "acc_mag", "occluded_fraction")
NLOS_THRESHOLD = 0.2  # occluded fraction from which a pair counts as out of line of sight (Eq. 11, uip-sim)
LIMB_NODES = tuple(SENSORS.index(s) for s in ("lw", "rw", "lk", "rk"))  # nodes whose distances may go missing


class ShardError(ValueError):
    """A shard or its meta.json does not follow docs/dataset.md (the message says which file and why)."""


@dataclass
class Clip:
    name: str  # "<archive>/<path>" from meta.json; mirrored / sped-up variants share it
    data: dict[str, np.ndarray]  # key -> (T, ...) float32

    @property
    def frames(self) -> int:
        return len(self.data["model_input"])


def load_split(split_dir: str | Path, keys: tuple[str, ...] = EVAL_KEYS) -> list[Clip]:
    """All clips of one split directory (`meta.json` + `shard-NNNN.npz`)."""
    split_dir = Path(split_dir)
    meta_path = split_dir / "meta.json"
    if not meta_path.is_file():
        raise ShardError(f"{meta_path}: missing (build the split with `python -m train.dataset`)")
    meta = json.loads(meta_path.read_text())
    if meta.get("format") != 1 or meta.get("fps") != FPS:
        raise ShardError(f"{meta_path}: format {meta.get('format')} at {meta.get('fps')} Hz, expected format 1 at {FPS} Hz")
    names: dict[int, list[str]] = {}
    for c in meta["clips"]:
        names.setdefault(int(c["shard"]), []).append(c["name"])
    clips: list[Clip] = []
    for path in sorted(split_dir.glob("shard-*.npz")):
        shard = int(path.stem.split("-")[1])
        with np.load(path) as z:
            offsets = z["clip_offsets"]
            arrays = {}
            for k in keys:
                if k not in z:
                    raise ShardError(f"{path}: no array {k!r}")
                a = z[k]
                if a.shape[1:] != SHAPES[k] or len(a) != offsets[-1]:
                    raise ShardError(f"{path}: {k} has shape {a.shape}, expected ({offsets[-1]}, {SHAPES[k]})")
                arrays[k] = a.astype(np.float32, copy=False)
        shard_names = names.get(shard, [])
        if len(shard_names) != len(offsets) - 1:
            raise ShardError(f"{path}: {len(offsets) - 1} clips but meta.json lists {len(shard_names)} for shard {shard}")
        for c, name in enumerate(shard_names):
            lo, hi = offsets[c], offsets[c + 1]
            clips.append(Clip(name, {k: a[lo:hi] for k, a in arrays.items()}))
    if not clips:
        raise ShardError(f"{split_dir}: no shard-*.npz files")
    return clips


def source_group(name: str) -> str:
    """The group of near-repeats a clip belongs to, from its name ("<archive>/<path>"):
    Bandai Namco's content x style ("bandai-namco:dataset-2/wave-left-hand_elderly", its
    17-104 takes of one performance), a CMU subject ("cmu:05", the same person across the
    BVH archives), else the clip's folder (the salsa / Indian dance / martial-arts sets, a
    user's own folders)."""
    path = name.split("/")
    stem = path[-1].rsplit(".", 1)[0]
    if "bandai-namco" in path[0] and len(path) >= 2:
        parts = stem.split("_")  # dataset-N_<content>_<style>_<take>
        if len(parts) >= 4:
            return f"bandai-namco:{parts[0]}/{parts[1]}_{parts[2]}"
    if "subjects" in path[:-1]:
        return f"cmu:{path[path.index('subjects') + 1]}"
    return "/".join(path[1:-1]) or path[0]


def source_content(group: str) -> str:
    """What a group performs, without the style: Bandai's content ("...dataset-2/wave-left-hand"
    for all seven styles of it); any other group is its own content."""
    return group.rsplit("_", 1)[0] if group.startswith("bandai-namco:") else group


def source_family(group: str) -> str:
    """The source a group comes from ("bandai-namco", "cmu", or the folder's top)."""
    return group.split(":", 1)[0] if ":" in group else group.split("/", 1)[0]


def split_train_val(clips: list[Clip], val_fraction: float, seed: int) -> tuple[list[Clip], list[Clip]]:
    """Validation carved out of the train split by whole groups of near-repeats
    (`source_group`): within each source family, groups in a seeded order until they hold
    `val_fraction` of its clips, at least one group of every family that has two. A
    clip-level split would put takes of one performance on both sides (Bandai dataset-2:
    validation then scored like training). Mirrored and re-timed variants share a name,
    so they stay together too. With fewer than two groups in all, clips are split instead
    (the synthetic fixture)."""
    names = sorted({c.name for c in clips})
    if len(names) < 2:
        raise ShardError(f"need at least two source clips to carve out validation, got {len(names)}")
    rng = np.random.default_rng(seed)
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(source_group(n), []).append(n)
    val_names: set[str] = set()
    if len(groups) < 2:
        order = rng.permutation(len(names))
        val_names = {names[i] for i in order[:min(len(names) - 1, max(1, round(val_fraction * len(names))))]}
    else:
        families: dict[str, list[str]] = {}
        for g in sorted(groups):
            families.setdefault(source_family(g), []).append(g)
        for fam in sorted(families):
            gs = families[fam]
            if len(gs) < 2:
                continue
            want = val_fraction * sum(len(groups[g]) for g in gs)
            taken = 0
            for i in rng.permutation(len(gs)):
                if taken >= want and taken > 0:
                    break
                val_names.update(groups[gs[i]])
                taken += len(groups[gs[i]])
        if not val_names:
            g = sorted(groups)[int(rng.integers(len(groups)))]
            val_names = set(groups[g])
    return [c for c in clips if c.name not in val_names], [c for c in clips if c.name in val_names]


def to_batch(windows: list[dict[str, np.ndarray]], device="cpu") -> dict[str, torch.Tensor]:
    """Stacks equal-length windows into the tensors `model.pose_losses` reads."""
    g = {k: np.stack([w[k] for w in windows]) for k in TRAIN_KEYS}
    rot = quat_wxyz_to_rotmat(g["pose_local_wxyz"][:, :, list(REDUCED_JOINTS)])  # (B, T, 15, 3, 3)
    out = {
        "model_input": g["model_input"],  # (B, T, 87)
        "leaf_pos_root": g["leaf_pos_root"],  # (B, T, 5, 3) m
        "normaliser_m": g["distance_normaliser_m"],  # (B, T): what the input distances are divided by
        "dist_true": g["distance_true_m"] / g["distance_normaliser_m"][..., None],  # (B, T, 15), input units
        "rot_reduced": rot,  # (B, T, 15, 3, 3)
        "contact": g["contact"],  # (B, T, 2)
        "vel_root": g["root_vel_root"] * FPS,  # (B, T, 3) m/s, root frame
    }
    return {k: torch.as_tensor(np.asarray(v, dtype=np.float32), device=device) for k, v in out.items()}


def drop_node_distances(model_input: np.ndarray, node: int) -> np.ndarray:
    """Copy of (T, 87) model input with every distance of `node` missing (NaN), which is what
    the pipeline emits for pairs whose filter never got a range."""
    x = model_input.copy()
    x[:, [DIST.start + k for k in PAIRS_OF_SENSOR[node]]] = np.nan
    return x


def yaw_rotmat(deg: np.ndarray) -> np.ndarray:
    """(...) angles about the vertical (world y), degrees -> (..., 3, 3)."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    m = np.zeros(np.shape(deg) + (3, 3))
    m[..., 0, 0], m[..., 0, 2], m[..., 1, 1], m[..., 2, 0], m[..., 2, 2] = c, s, 1.0, -s, c
    return m


def heading_error(model_input: np.ndarray, yaw_deg: np.ndarray) -> np.ndarray:
    """Copy of (T, 87) model input whose node k reports its heading off by yaw_deg[t, k] (T, 6).

    What a 6-axis filter gets wrong: with no magnetometer its heading is only as good as
    the calibration and drifts after it; gravity fixes roll and pitch. The node's world
    orientation and world acceleration turn together about the vertical, then the
    features are recomposed in the (equally wrong) root frame; distances are untouched."""
    x = model_input.copy()
    acc = x[:, ACC].reshape(-1, N_SENSORS, 3).astype(np.float64)
    ori = x[:, ORI].reshape(-1, N_SENSORS, 3, 3).astype(np.float64)
    # World quantities from the root-frame features (layout.py).
    r_root = ori[:, ROOT_SENSOR]
    a_root = np.einsum("tij,tj->ti", r_root, acc[:, ROOT_SENSOR])
    r_w = np.einsum("tij,tkjl->tkil", r_root, ori)
    a_w = np.einsum("tij,tkj->tki", r_root, acc) + a_root[:, None]
    r_w[:, ROOT_SENSOR], a_w[:, ROOT_SENSOR] = r_root, a_root
    err = yaw_rotmat(np.asarray(yaw_deg, dtype=np.float64))  # (T, 6, 3, 3)
    r_w, a_w = err @ r_w, np.einsum("tkij,tkj->tki", err, a_w)
    # And back into the root frame of the turned root.
    r_root, a_root = r_w[:, ROOT_SENSOR], a_w[:, ROOT_SENSOR]
    ori = np.einsum("tji,tkjl->tkil", r_root, r_w)
    acc = np.einsum("tji,tkj->tki", r_root, a_w - a_root[:, None])
    ori[:, ROOT_SENSOR] = r_root
    acc[:, ROOT_SENSOR] = np.einsum("tji,tj->ti", r_root, a_root)
    x[:, ACC] = acc.reshape(len(x), -1)
    x[:, ORI] = ori.reshape(len(x), -1)
    return x


@dataclass
class HeadingAugment:
    """Heading errors drawn per training window (see `heading_error`): with probability
    `prob`, node k is off by o_k + r_k t, o_k uniform in ±offset_deg, r_k in ±rate_deg_s,
    t from the window's start. Off (prob 0) by default."""
    prob: float = 0.0
    offset_deg: float = 15.0
    rate_deg_s: float = 0.5

    def __call__(self, model_input: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        yaw = self.draw(len(model_input), rng)
        return model_input if yaw is None else heading_error(model_input, yaw).astype(np.float32)

    def draw(self, frames: int, rng: np.random.Generator) -> np.ndarray | None:
        """The (frames, 6) heading errors of one window, degrees, or None (no error)."""
        if self.prob <= 0 or rng.random() >= self.prob:
            return None
        t = np.arange(frames) / FPS
        o = rng.uniform(-self.offset_deg, self.offset_deg, N_SENSORS)
        r = rng.uniform(-self.rate_deg_s, self.rate_deg_s, N_SENSORS)
        return o[None] + t[:, None] * r[None]


class WindowSampler:
    """Random training windows, clips drawn in proportion to the windows they hold.

    Clips of at least `seq_len` frames give `seq_len`-frame windows. Shorter clips (≈ 6 % of
    the frames of the real split: short Bandai Namco takes) are not thrown away: they form
    their own batches of `short_len` frames, one such batch for every long one in the ratio
    of their frames, so every frame of the split is seen. Clips under `short_len` are
    skipped. With probability `drop_node_prob` a window loses one limb node's distances, so
    the model sees what a silent UWB radio gives; `heading` adds heading errors.

    Sharded by rank for DistributedDataParallel: every rank draws the whole batch of
    `batch_size` windows from the same seed (the draws are cheap) and builds only its own
    `batch_size / world` of them, so `world` ranks together train on exactly the batch
    one process would."""

    def __init__(self, clips: list[Clip], seq_len: int, batch_size: int, seed: int, drop_node_prob: float = 0.0,
                 device="cpu", short_len: int | None = None, heading: HeadingAugment | None = None,
                 rank: int = 0, world: int = 1, balance_contents: bool = False):
        if batch_size % world:
            raise ShardError(f"batch_size {batch_size} does not split into {world} equal per-rank batches")
        self.mine = range(rank * batch_size // world, (rank + 1) * batch_size // world)
        self.short_len = min(seq_len, short_len or max(1, seq_len // 2))
        self.long = [c for c in clips if c.frames >= seq_len]
        self.short = [c for c in clips if self.short_len <= c.frames < seq_len]
        self.clips = self.long + self.short
        if not self.clips:
            raise ShardError(f"no clip has {self.short_len} frames; lower seq_len")
        self.skipped = len(clips) - len(self.clips)
        long_frames = sum(c.frames for c in self.long)
        short_frames = sum(c.frames for c in self.short)
        self.frames = long_frames + short_frames
        self.p_short = short_frames / self.frames
        share = content_shares(self.clips) if balance_contents else None
        self.p_long_clip = self._weights(self.long, seq_len, share)
        self.p_short_clip = self._weights(self.short, self.short_len, share)
        if share is not None:  # the long/short choice follows the weighted frames too
            w = lambda cs: sum(c.frames * share[c.name] for c in cs)  # noqa: E731
            self.p_short = w(self.short) / (w(self.long) + w(self.short))
        self.seq_len, self.batch_size, self.drop, self.device = seq_len, batch_size, drop_node_prob, device
        self.rng = np.random.default_rng(seed)
        self.heading = heading or HeadingAugment()

    @staticmethod
    def _weights(clips: list[Clip], length: int, share: dict[str, float] | None = None) -> np.ndarray | None:
        starts = np.array([(c.frames - length + 1) * (share[c.name] if share else 1.0) for c in clips], dtype=np.float64)
        return starts / starts.sum() if len(clips) else None

    def sample(self) -> dict[str, torch.Tensor]:
        short = self.p_long_clip is None or (self.p_short_clip is not None and self.rng.random() < self.p_short)
        clips, p, length = (self.short, self.p_short_clip, self.short_len) if short else (self.long, self.p_long_clip, self.seq_len)
        windows = []
        for i, c in enumerate(self.rng.choice(len(clips), self.batch_size, p=p)):
            clip = clips[c]
            s = int(self.rng.integers(0, clip.frames - length + 1))
            drop = int(self.rng.choice(LIMB_NODES)) if self.rng.random() < self.drop else None
            yaw = self.heading.draw(length, self.rng)
            if i not in self.mine:
                continue
            w = {k: clip.data[k][s:s + length] for k in TRAIN_KEYS}
            if drop is not None:
                w["model_input"] = drop_node_distances(w["model_input"], drop)
            if yaw is not None:
                w["model_input"] = heading_error(w["model_input"], yaw).astype(np.float32)
            windows.append(w)
        return to_batch(windows, self.device)


def content_shares(clips: list[Clip]) -> dict[str, float]:
    """Per clip name, the factor on its windows' sampling weight that caps each content
    (`source_content`) at the median content's frames: Bandai dataset-2 is two thirds hand
    raises and waves in 17-104 takes each, so by frames alone those would fill most
    batches and the CMU subjects (dance, sport, walks in every direction) few."""
    frames: dict[str, float] = {}
    content = {c.name: source_content(source_group(c.name)) for c in clips}
    for c in clips:
        frames[content[c.name]] = frames.get(content[c.name], 0.0) + c.frames
    cap = float(np.median(list(frames.values())))
    return {name: min(1.0, cap / frames[k]) for name, k in content.items()}


def fixed_windows(clips: list[Clip], seq_len: int, limit: int) -> list[dict[str, np.ndarray]]:
    """Deterministic, non-overlapping windows for validation (at most `limit`, spread over clips)."""
    windows = [{k: c.data[k][s:s + seq_len] for k in TRAIN_KEYS}
               for c in clips for s in range(0, c.frames - seq_len + 1, seq_len)]
    if len(windows) > limit:
        windows = [windows[i] for i in np.linspace(0, len(windows) - 1, limit).round().astype(int)]
    return windows
