"""Ultra Inertial Poser network: leaf-sensor positions from IMU + UWB, then pose and translation.

Facts from (no code copied from any of them):
- Armani et al., "Ultra Inertial Poser", SIGGRAPH 2024, section 3.3: an LSTM branch and a
  distance-attention GCN (DA-GCN, Eq. 6-7) estimate the leaf sensor positions, fused by
  acceleration magnitude (Eq. 8); a kinematics decoder; the distance-aware loss (Eq. 9).
- Yi et al., TransPose (2021) and PIP (2022): reduced joint set, root velocity + foot
  contact translation, accumulated velocity loss.
- Zou and Tang, "Modulated Graph Convolutional Network" (2021): per-node weight modulation
  and a learnable additive adjacency. Zhou et al. (2019): the 6D rotation representation.

Frame layout in and out is named in `train/layout.py`. Every module is causal and keeps
its memory in an explicit state dict, so `forward` on (B, T, 87) equals T calls on
(B, 1, 87) that pass the state along: that is how the browser runs it (ONNX, one frame).

Differences from the authors' public release, on purpose (reference.md, "defects"):
- the GCN output layer is a plain graph convolution (no BatchNorm + ReLU), so positions
  can be negative;
- leaf i's fusion weight comes from sensor i's own acceleration;
- that acceleration is averaged over the *past* `gate_window` frames only (causal).
Simplification against PIP: no dynamics optimiser. Translation is integrated from the
predicted root velocity and the stance foot (TransPose style), closed form, per frame.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import Enum

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from train.body.skeleton import load_body, tpose_normaliser_m
from train.layout import (ACC, DIST, FOOT_JOINTS, FPS, N_JOINTS, N_LEAVES, N_PAIRS,
                          N_REDUCED, N_SENSORS, ORI, PAIRS, PARENTS, REDUCED_JOINTS, ROOT_SENSOR)


class ModelKind(str, Enum):
    """Which network: the full model and the two ablations of the paper's Table 3."""
    UIP = "uip"  # LSTM + DA-GCN, acceleration-gated fusion, decoder with distances (unless decoder_distances=False)
    IMU_ONLY = "imu_only"  # "w/o inter-sensor distances": no distances anywhere, no GCN
    NO_GCN = "no_gcn"  # "w/o DA-GCN": distances concatenated to the LSTM input, no GCN


@dataclass
class ModelConfig:
    kind: str = "uip"  # a ModelKind value
    hidden: int = 256  # LSTM width, both RNNs (reference: 256)
    layers: int = 2  # LSTM layers, unidirectional (reference: 2)
    dropout: float = 0.4  # between LSTM layers (reference: 0.4)
    gcn_hidden: int = 64  # DA-GCN node feature width
    gcn_blocks: int = 2  # DA-GCN residual blocks (two graph convolutions each)
    gcn_prior: bool = False  # DA-GCN corrects the LSTM branch's (detached) position estimate (DAGCN)
    corr_smoothing: float = 0.0  # gcn_prior: per-frame factor of the causal low-pass on that correction; 0 = none
    corr_window: int = 30  # ... frames of it kept (0.5 s; at 0.8, 0.8^30 < 0.1 % of the weight is cut off)
    decoder_distances: bool = True  # UIP's decoder also reads the distances (no_gcn's always does)
    geo_steps: int = 0  # UIP: steps of multilateration from the LSTM's estimate before the GCN; 0 = none
    geo_prior_weight: float = 0.3  # ... initial weight of that estimate against the distances (learned per leaf)
    pose_smoothing: float = 0.0  # per-frame factor of a causal low-pass on the output joint rotations; 0 = none.
    # Not trained with: chosen after training on validation clips (train/smoothing.py), any kind
    pose_window: int = 30  # ... frames of it kept (at 0.5, 0.5^30: nothing is cut off)
    acc_low: float = 2.0  # m/s^2: at or below, leaf position from the GCN only (Eq. 8)
    acc_high: float = 8.0  # m/s^2: at or above, from the LSTM only
    gate_window: int = 15  # frames (0.25 s) of past |a| averaged for the gate; causal
    acc_scale: float = 1.0 / 30.0  # accelerations are multiplied by this inside the nets only
    limb_ik: float = 0.0  # weight of the closed-form hips and shoulders (AnalyticLimbs) against the decoder's; 0 = none.
    # Not trained with: chosen after training on validation clips (train/smoothing.py), any kind
    leaf_smoothing: float = 0.0  # UIP: causal low-pass factor on the distances' correction of the leaf positions
    # (fused - LSTM) that the decoder and the closed-form limbs read; 0 = none. Chosen after training (train/smoothing.py)
    leaf_window: int = 60  # ... frames of it kept
    contact_low: float = 0.5  # stance-foot probability where foot-based translation starts
    contact_high: float = 0.9  # ... and where it takes over fully from the root velocity


def effective_args(args: dict) -> dict:
    """Model args as they shape the network: defaults filled in for fields added after a
    checkpoint was written (each new field defaults to the old behaviour), and fields the
    kind does not use dropped (a GCN setting of IMU only), as is the output low-pass, which
    is chosen after training. Two args dicts train the same network exactly when these are
    equal: what resuming a run checks."""
    a = {**asdict(ModelConfig()), **args}
    kind = ModelKind(a["kind"])
    unused = set()
    if kind != ModelKind.UIP:
        unused |= {"gcn_hidden", "gcn_blocks", "gcn_prior", "corr_smoothing", "corr_window", "decoder_distances",
                   "acc_low", "acc_high", "gate_window", "geo_steps", "geo_prior_weight"}
    else:
        if not a["gcn_prior"] or a["corr_smoothing"] == 0:
            unused |= {"corr_smoothing", "corr_window"}
        if a["geo_steps"] == 0:
            unused |= {"geo_steps", "geo_prior_weight"}
    unused |= {"pose_smoothing", "pose_window", "limb_ik", "leaf_smoothing", "leaf_window"}  # set after training: post-steps, no weights
    return {k: v for k, v in a.items() if k not in unused}


# --- rotations (torch, exportable to ONNX) -------------------------------------------------
def cross(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a x b over the last axis. ONNX has no Cross op; (a x b)_k = a_{k+1} b_{k+2} - a_{k+2} b_{k+1}
    is the cyclic shift of a b_next - a_next b, and the difference and the shift are one
    product with a constant: four graph nodes (the browser pays per node), the same values."""
    both = torch.cat([a, b], -1)  # (..., 6)
    swapped = take(both, -1, [3 + i for i in _NEXT] + _NEXT)  # (b_next, a_next)
    return (both * swapped) @ _CROSS_SHIFT.to(both)


_NEXT = [1, 2, 0]
_CROSS_SHIFT = torch.zeros(6, 3)  # (a b_next, b a_next) -> the shift of their difference
for _k in range(3):
    _CROSS_SHIFT[_NEXT[_k], _k], _CROSS_SHIFT[3 + _NEXT[_k], _k] = 1.0, -1.0


def unit(x: torch.Tensor) -> torch.Tensor:
    """x / |x| over the last axis (F.normalize's values, eps 1e-12, in three graph nodes, not four)."""
    return x / torch.linalg.vector_norm(x, dim=-1, keepdim=True).clamp_min(1e-12)


def columns(*vs: torch.Tensor) -> torch.Tensor:
    """Three (..., 3) vectors -> the (..., 3, 3) matrix with them as columns: torch.stack's
    values, as a concat, a reshape and a transpose (three graph nodes, not four)."""
    return torch.cat(vs, -1).reshape(*vs[0].shape[:-1], 3, 3).transpose(-1, -2)


def take(x: torch.Tensor, dim: int, index: list[int]) -> torch.Tensor:
    """x's entries `index` along `dim`: one ONNX Gather, where indexing with a list exports
    as GatherND between transposes."""
    return torch.index_select(x, dim, torch.tensor(index, device=x.device))


def rot6d_to_rotmat(x: torch.Tensor) -> torch.Tensor:
    """(..., 6) first two columns -> (..., 3, 3) rotation, by Gram-Schmidt.

    The projection runs twice ("twice is enough", Kahan-Parlett): when a1 and a2 are nearly
    parallel, one pass leaves b2 off orthogonal by the rounding of a small difference, which
    normalising amplifies (an untrained net gave 1e-5 errors in float32); the second pass
    brings that to float precision and is a no-op otherwise."""
    b1 = unit(x[..., 0:3])
    b2 = x[..., 3:6]
    for _ in range(2):
        b2 = unit(b2 - (b1 * b2).sum(-1, keepdim=True) * b1)
    return columns(b1, b2, cross(b1, b2))


# Shepperd's four candidate quaternions, each scaled by 4x its largest component, as a linear
# map of the matrix's nine entries (row-major) plus a constant: one MatMul in the graph, not
# four stacks of sixteen differences.
_QUAT_CANDIDATES = torch.zeros(9, 4, 4)
_QUAT_ONE = torch.eye(4)  # the "1 +" of each diagonal candidate
for _row, _terms in enumerate([
    [{0: 1, 4: 1, 8: 1}, {7: 1, 5: -1}, {2: 1, 6: -1}, {3: 1, 1: -1}],
    [{7: 1, 5: -1}, {0: 1, 4: -1, 8: -1}, {1: 1, 3: 1}, {2: 1, 6: 1}],
    [{2: 1, 6: -1}, {1: 1, 3: 1}, {4: 1, 0: -1, 8: -1}, {5: 1, 7: 1}],
    [{3: 1, 1: -1}, {2: 1, 6: 1}, {5: 1, 7: 1}, {8: 1, 0: -1, 4: -1}],
]):
    for _col, _coef in enumerate(_terms):
        for _entry, _c in _coef.items():
            _QUAT_CANDIDATES[_entry, _row, _col] = _c
_QUAT_CANDIDATES = _QUAT_CANDIDATES.reshape(9, 16)


def rotmat_to_quat_wxyz(m: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 4) unit wxyz, w >= 0 (Shepperd: from the largest component)."""
    flat = m.reshape(*m.shape[:-2], 9) @ _QUAT_CANDIDATES.to(m) + _QUAT_ONE.reshape(16).to(m)  # (..., 16)
    cands = flat.reshape(*m.shape[:-2], 4, 4)
    diag = take(flat, -1, [0, 5, 10, 15])  # 4 q_k^2: the candidate whose own component is largest
    pick = (diag.argmax(-1, keepdim=True) == torch.arange(4, device=m.device)).to(m.dtype)  # one-hot (..., 4)
    q = unit((pick[..., None] * cands).sum(-2))
    return torch.where(q[..., :1] < 0, -q, q)


def forward_kinematics(rot_local: torch.Tensor, offsets: torch.Tensor,
                       joints: tuple[int, ...] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """(..., 24, 3, 3) local rotations -> global rotations and joint positions (pelvis at 0),
    of every joint or of `joints` only, in that order (then only their chains are computed:
    the browser pays for every graph node)."""
    keys = list(range(N_JOINTS) if joints is None else joints)
    depth = {0: 0}
    for j in sorted({a for j in keys for a in ancestors(j)} - {0}):  # parents come before children in SMPL order
        depth[j] = depth[PARENTS[j]] + 1
    # One level of the tree at a time, all its joints in one product; the locals read in one
    # gather. A level below a single joint broadcasts it, and one whose joints are their
    # parents' in order reads them as they are: no gather either way.
    levels = [[j for j in depth if depth[j] == d] for d in range(max(depth.values()) + 1)]
    order = [j for level in levels for j in level]
    locals_ = take(rot_local, -3, order).split([len(level) for level in levels], -3)
    off = offsets[order][..., None].split([len(level) for level in levels], 0)  # (k, 3, 1) per level
    rots, poss = [locals_[0]], [None]  # the root: its own rotation, at 0

    def parents(x: torch.Tensor, d: int) -> torch.Tensor:
        index = [levels[d - 1].index(PARENTS[j]) for j in levels[d]]
        return x if len(levels[d - 1]) == 1 or index == list(range(len(levels[d - 1]))) else take(x, -3, index)

    for d in range(1, len(levels)):
        rot_p = parents(rots[-1], d)
        rots.append(rot_p @ locals_[d])
        step = rot_p @ off[d].to(rot_p)  # (..., k, 3, 1)
        poss.append(step if poss[-1] is None else parents(poss[-1], d) + step)
    poss[0] = torch.zeros_like(locals_[0][..., :1])
    pick = [order.index(j) for j in keys]
    cat = lambda xs: xs[0] if len(xs) == 1 else torch.cat(xs, -3)  # noqa: E731
    gather = lambda x: x if pick == list(range(x.shape[-3])) else take(x, -3, pick)  # noqa: E731
    return gather(cat(rots)), gather(cat(poss))[..., 0]


def ancestors(j: int) -> list[int]:
    """j and its parents up to the pelvis."""
    out = []
    while j >= 0:
        out.append(j)
        j = PARENTS[j]
    return out


# --- input features --------------------------------------------------------------------------
def split_input(x: torch.Tensor):
    """(B, T, 87) model input -> acc (B, T, 6, 3), ori (B, T, 6, 9), dist (B, T, 15)."""
    b, t, _ = x.shape
    return x[..., ACC].reshape(b, t, N_SENSORS, 3), x[..., ORI].reshape(b, t, N_SENSORS, 9), x[..., DIST]


def edge_inputs(dist: torch.Tensor) -> torch.Tensor:
    """Normalised distances (..., 15) -> 1 / (1 + d) (reference); missing (NaN) -> 0 (no edge)."""
    ok = torch.isfinite(dist)
    d = torch.where(ok, dist, torch.zeros_like(dist)).clamp(min=0.0)
    return torch.where(ok, 1.0 / (1.0 + d), torch.zeros_like(d))


def leaf_acc_magnitude(acc: torch.Tensor) -> torch.Tensor:
    """(B, T, 6, 3) root-frame input accelerations -> |a_i| (B, T, 5) of each leaf's OWN free
    acceleration: the input holds R_root^T (a_i - a_root) and R_root^T a_root, so their sum
    is sensor i's acceleration in root axes, and a rotation keeps the norm."""
    return (acc[..., :N_LEAVES, :] + acc[..., ROOT_SENSOR:ROOT_SENSOR + 1, :]).norm(dim=-1)


# --- building blocks ----------------------------------------------------------------------------
class RecurrentNet(nn.Module):
    """Linear -> ReLU -> unidirectional LSTM -> Linear; state (h, c), each (layers, B, hidden)."""

    def __init__(self, n_in: int, n_out: int, cfg: ModelConfig):
        super().__init__()
        self.inp = nn.Linear(n_in, cfg.hidden)
        self.rnn = nn.LSTM(cfg.hidden, cfg.hidden, cfg.layers, batch_first=True, dropout=cfg.dropout)
        self.out = nn.Linear(cfg.hidden, n_out)

    def forward(self, x, h, c):
        y, (h, c) = self.rnn(F.relu(self.inp(x)), (h, c))  # (B, T, hidden)
        return self.out(y), h, c  # (B, T, n_out)


class DistanceGraphConv(nn.Module):
    """One DA-GCN layer on the 6-sensor graph (paper Eq. 6-7).

    C = sym(A * E + B): learnable multiplicative (A) and additive (B) attention over the
    edge inputs E; then H' = diag(C) (M * H W_self) + offdiag(C) (M * H W_nb) + bias, with
    M a learnable per-node modulation of the transformed features (Zou and Tang 2021).
    """

    def __init__(self, f_in: int, f_out: int):
        super().__init__()
        self.w = nn.Parameter(torch.randn(2, f_in, f_out) * (2.0 / (f_in + f_out)) ** 0.5)  # self, neighbour
        self.m = nn.Parameter(torch.ones(N_SENSORS, f_out))  # M: per-node weight modulation
        self.a = nn.Parameter(torch.ones(N_SENSORS, N_SENSORS))  # A, Eq. 6
        self.b = nn.Parameter(torch.zeros(N_SENSORS, N_SENSORS))  # B, Eq. 6
        self.bias = nn.Parameter(torch.zeros(f_out))
        self.register_buffer("eye", torch.eye(N_SENSORS), persistent=False)

    def forward(self, h: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        """h (B, T, 6, f_in) node features; e (B, T, 6, 6) edges, symmetric with a unit diagonal
        (DAGCN builds them so). Then sym(A * E + B) = sym(A) * E + sym(B) and its diagonal is
        the constant diag(sym(A) + sym(B)): the terms that read only parameters fold to
        constants in the ONNX step, so the browser runs eight nodes per layer, not sixteen."""
        a, b = 0.5 * (self.a + self.a.T), 0.5 * (self.b + self.b.T)  # Eq. 6, symmetric: i-j is j-i
        off = 1.0 - self.eye
        own = (a + b).diagonal()[:, None]  # (6, 1): C's diagonal
        scale = torch.cat([own * self.m, self.m], -1)  # (6, 2 f_out): M, and the diagonal on the self path
        h_self, h_nb = (h @ torch.cat([self.w[0], self.w[1]], -1) * scale).chunk(2, -1)
        return h_self + ((a * off) * e + b * off) @ h_nb + self.bias  # Eq. 7


_PAIR_I = [i for i, _ in PAIRS]
_PAIR_J = [j for _, j in PAIRS]
_PULL_SIGN = torch.zeros(N_SENSORS, N_PAIRS)  # +1 at (i, k), -1 at (j, k) for pair k = (i, j)
for _k, (_i, _j) in enumerate(PAIRS):
    _PULL_SIGN[_i, _k], _PULL_SIGN[_j, _k] = 1.0, -1.0


def pair_vectors(pts: torch.Tensor) -> torch.Tensor:
    """(..., 6, 3) node positions -> (..., 15, 3): p_i - p_j for each pair k = (i, j)."""
    return pts[..., _PAIR_I, :] - pts[..., _PAIR_J, :]


def distance_pull(pts: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """(B, T, 6, 3) estimated node positions, (B, T, 15) measured distances (same units, NaN
    = missing) -> (B, T, 6, 3): per node, the sum over its pairs of (measured - estimated
    distance) times the unit vector from its partner to it: the way the measurements would
    move it (a missing distance pulls nowhere)."""
    sign = _PULL_SIGN.to(pts.dtype)
    diff = sign.T @ pts  # (B, T, 15, 3) from j to i
    length = torch.linalg.vector_norm(diff, dim=-1, keepdim=True) + 1e-9
    ok = torch.isfinite(dist)[..., None]
    measured = torch.where(ok, dist[..., None], torch.zeros_like(length))  # (B, T, 15, 1)
    # (measured - length) / length along diff, as measured / length - 1: one node fewer
    return sign @ ((measured / length - ok.to(pts.dtype)) * diff)  # (6, 15) @ (B, T, 15, 3)


class Multilateration(nn.Module):
    """Leaf positions fitted to the measured distances, starting from the LSTM's estimate:
    `steps` gradient steps on 1/2 sum_k (|p_i - p_j| - D_k)^2 + w_i/2 |p_i - P_t,i|^2 with
    the pelvis held at the origin. The 15 distances fix the six nodes' shape up to a
    rotation (12 of the leaves' 15 degrees of freedom); the estimate's weight w holds the
    rest and says how far to trust noisy distances, one learned value per leaf. No learned
    mapping stands between a distance and the position it moves, so a perfect distance
    corrects a position at once, and a missing one (NaN) pulls nowhere.

    Plain gradient steps with momentum rather than a Gauss-Newton solve: ONNX (and the
    browser's runtime) has no linear solver, and every graph node costs the browser a few
    microseconds a frame. Each leaf has five pairs, so the curvature along any direction
    is at most 5 + w and the step 1/(5 + w) is stable for any geometry; momentum 0.7 makes
    10 steps fit about as closely as 40 without it."""

    MOMENTUM = 0.7

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.steps = cfg.geo_steps
        self.log_w = nn.Parameter(torch.full((N_LEAVES,), float(np.log(cfg.geo_prior_weight))))
        self.register_buffer("incidence", _PULL_SIGN[:N_LEAVES].T.clone(), persistent=False)  # (15, 5): p_i - p_j

    def forward(self, prior: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
        """prior (B, T, 5, 3), dist (B, T, 15), both in the input's distance unit -> (B, T, 5, 3)."""
        w = self.log_w.exp().to(prior.dtype)[:, None]  # (5, 1)
        step = 1.0 / (5.0 + w)
        ok = torch.isfinite(dist)
        d = torch.where(ok, dist, torch.zeros_like(dist))[..., None]  # (B, T, 15, 1)
        mask = ok.to(prior.dtype)[..., None]
        s = self.incidence.to(prior.dtype)
        # A step is nxt = y + step (pull - w (y - prior)), y' = nxt + momentum (nxt - p), p' = nxt:
        # linear in (pull's terms, y, p) but for the prior's share, so with Y = (y', p') stacked
        # it is one product with a constant and an add (fewer graph nodes a step).
        m, eye = self.MOMENTUM, torch.eye(N_LEAVES, dtype=prior.dtype, device=prior.device)
        nxt = torch.cat([step * s.T, (1.0 - step * w) * eye, 0.0 * eye], -1)  # (5, 25) on (terms, y, p)
        y_next = (1.0 + m) * nxt - m * torch.cat([0.0 * s.T, 0.0 * eye, eye], -1)
        update = torch.cat([y_next, nxt], -2)  # (10, 25): Y' from (terms, Y)
        anchor = step * w * prior  # (B, T, 5, 3)
        anchor = torch.cat([(1.0 + m) * anchor, anchor], -2)  # (B, T, 10, 3)
        s_y = torch.cat([s, 0.0 * s], -1)  # (15, 10): reads y from Y
        state = torch.cat([prior, prior], -2)  # (B, T, 10, 3): y, p
        for _ in range(self.steps):
            diff = s_y @ state  # (B, T, 15, 3): p_i - p_j (the pelvis is the origin)
            length = torch.linalg.vector_norm(diff, dim=-1, keepdim=True) + 1e-9
            terms = (d / length - mask) * diff  # towards the measured lengths
            state = update @ torch.cat([terms, state], -2) + anchor
        return state[..., N_LEAVES:, :]


class DAGCN(nn.Module):
    """Branch 2: per frame, node features = orientations (9), edges = 1/(1+d) -> P_s (5, 3).

    With `gcn_prior` each node also holds the LSTM branch's estimate of its position (the
    pelvis: 0) and the graph outputs a correction to it, P_s = P_t + GCN(...), so it fits
    that estimate to the distances instead of placing the sensors from orientations alone:
    one frame of orientations leaves the spine bend and the elbow swivel open, which the
    LSTM narrows from the motion. (Trained from orientations alone, the GCN's leaves stayed
    twice as far off as the LSTM's, 0.16 against 0.07 head-pelvis units at step 776, and
    given the estimate as a plain input it did not even learn to pass it through.)

    Each node then also holds the pull of the distances on it (`distance_pull`): the sum
    over its pairs of (measured - estimated distance) along the unit vector between the
    two estimated positions, i.e. which way the measurements disagree with the estimate.
    Given only 1/(1+d) edges, the networks did not read the distances at all: perfect
    distances at test changed no figure of theirs (pose.md)."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        f = cfg.gcn_hidden
        self.inp = DistanceGraphConv(9 + (6 if cfg.gcn_prior else 0), f)
        self.blocks = nn.ModuleList(nn.ModuleList([DistanceGraphConv(f, f), DistanceGraphConv(f, f)])
                                    for _ in range(cfg.gcn_blocks))
        self.norms = nn.ModuleList(nn.LayerNorm(f) for _ in range(1 + 2 * cfg.gcn_blocks))
        self.out = DistanceGraphConv(f, 3)  # linear output: no norm, no ReLU (reference defect)
        if cfg.gcn_prior:  # a correction starts near zero: P_s starts at the LSTM's estimate
            with torch.no_grad():
                self.out.w.mul_(0.1)
        # Pair k = (i, j) writes e_k to [i, j] and [j, i]; the diagonal is 1/(1 + 0).
        scatter = torch.zeros(N_PAIRS, N_SENSORS * N_SENSORS)
        for k, (i, j) in enumerate(PAIRS):
            scatter[k, i * N_SENSORS + j] = scatter[k, j * N_SENSORS + i] = 1.0
        self.register_buffer("scatter", scatter, persistent=False)
        self.register_buffer("eye", torch.eye(N_SENSORS), persistent=False)

    def forward(self, ori: torch.Tensor, e_pairs: torch.Tensor, prior: torch.Tensor | None = None,
                dist: torch.Tensor | None = None) -> torch.Tensor:
        """ori (B, T, 6, 9), e_pairs (B, T, 15); with gcn_prior also prior (B, T, 5, 3), the
        LSTM's leaf positions, and dist (B, T, 15), the normalised distances (NaN: missing)."""
        b, t, _ = e_pairs.shape
        e = (e_pairs @ self.scatter).reshape(b, t, N_SENSORS, N_SENSORS) + self.eye  # (B, T, 6, 6)
        if prior is None:
            nodes = ori
        else:
            pts = torch.cat([prior, torch.zeros_like(prior[..., :1, :])], -2)  # (B, T, 6, 3), pelvis at 0
            nodes = torch.cat([ori, pts, distance_pull(pts, dist)], -1)
        h = F.relu(self.norms[0](self.inp(nodes, e)))  # (B, T, 6, f)
        for k, (g1, g2) in enumerate(self.blocks):
            y = F.relu(self.norms[1 + 2 * k](g1(h, e)))
            h = h + F.relu(self.norms[2 + 2 * k](g2(y, e)))  # residual
        p = self.out(h, e)[..., :N_LEAVES, :]  # (B, T, 5, 3); the pelvis node is the origin
        return p if prior is None else prior + p


class CausalSmoother(nn.Module):
    """Causal low-pass: the weighted mean of the last W values with weights alpha^age,
    normalised (an exponential moving average cut off after W frames, so that streaming
    needs a fixed-size state). State (B, W-1, C): the previous W-1 values, zeros at the
    start. Used three times:
    - on the DA-GCN's correction (`corr_smoothing`): what it is for changes slowly (a
      limb's length, a node's heading error), the distance noise it passes on changes
      from frame to frame;
    - for the same reason on the whole correction the distances make to the LSTM's leaf
      positions (`leaf_smoothing`, UIP, after training), multilateration included, before
      the decoder and the closed-form limbs read them: the limbs pass position noise
      straight on as jitter, and the correction's slow part is what carries the accuracy;
    - on the decoder's joint rotations (`pose_smoothing`), as orthonormal 6D columns: the
      zero history then only scales the first frames' means, which Gram-Schmidt undoes,
      so the start needs no special case."""

    def __init__(self, channels: int, alpha: float, window: int):
        super().__init__()
        assert 0.0 < alpha < 1.0 and window >= 2, f"smoothing factor in (0, 1) and window >= 2, got {alpha}, {window}"
        self.window = window
        w = alpha ** torch.arange(window - 1, -1, -1, dtype=torch.float32)  # oldest first
        self.register_buffer("kernel", (w / w.sum()).expand(channels, 1, -1).clone(), persistent=False)

    def forward(self, x: torch.Tensor, hist: torch.Tensor):
        """x (B, T, C), hist (B, W-1, C) -> smoothed (B, T, C), new hist."""
        full = torch.cat([hist, x], 1)  # (B, W-1+T, C)
        out = F.conv1d(full.transpose(1, 2), self.kernel.to(x.dtype), groups=x.shape[-1]).transpose(1, 2)
        return out, full[:, -(self.window - 1):]


class AccelerationGate(nn.Module):
    """Eq. 8 weight of P_t per leaf from the causal mean of |a_i| over the last W frames.

    State `gate_hist` (B, W-1, 5): the previous W-1 magnitudes (zeros at the start).
    """

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        assert cfg.gate_window >= 2, f"gate_window must be >= 2 frames, got {cfg.gate_window}"
        assert cfg.acc_high > cfg.acc_low, "acc_high must exceed acc_low"
        self.window, self.low, self.high = cfg.gate_window, cfg.acc_low, cfg.acc_high
        self.register_buffer("kernel", torch.full((N_LEAVES, 1, cfg.gate_window), 1.0 / cfg.gate_window),
                             persistent=False)

    def forward(self, mag: torch.Tensor, hist: torch.Tensor):
        full = torch.cat([hist, mag], 1)  # (B, W-1+T, 5)
        mean = F.conv1d(full.transpose(1, 2), self.kernel, groups=N_LEAVES).transpose(1, 2)  # (B, T, 5)
        w_lstm = ((mean - self.low) / (self.high - self.low)).clamp(0.0, 1.0)
        return w_lstm, full[:, -(self.window - 1):]


class TranslationIntegrator(nn.Module):
    """Root translation from the stance foot and the predicted root velocity, closed form.

    The stance foot (higher contact probability) is assumed fixed in the world, so the root
    moves by minus its root-relative displacement; below `contact_low` the predicted root
    velocity is used, linear blend up to `contact_high`. State: `trans` (B, 3) root position,
    `prev_feet` (B, 2, 3) last feet relative to the root in world axes, `has_prev` (B, 1).
    """

    def __init__(self, cfg: ModelConfig, offsets_m: np.ndarray):
        super().__init__()
        self.low, self.high = cfg.contact_low, cfg.contact_high
        self.register_buffer("offsets", torch.tensor(offsets_m, dtype=torch.float32))  # (24, 3) body.json

    def forward(self, rot_local, contact_prob, vel_root, trans, prev_feet, has_prev):
        b, t = contact_prob.shape[:2]
        _, feet = forward_kinematics(rot_local, self.offsets, FOOT_JOINTS)  # (B, T, 2, 3) world axes, pelvis at 0
        prev = torch.cat([prev_feet[:, None], feet], 1)[:, :t]  # (B, T, 2, 3) feet one frame earlier
        later = (torch.arange(t, device=feet.device) > 0).to(feet.dtype)[None, :, None]  # (1, T, 1)
        valid = torch.maximum(has_prev[:, None], later)  # (B, T, 1): a previous foot position exists
        left = (contact_prob[..., :1] >= contact_prob[..., 1:])  # (B, T, 1)
        v_foot = torch.where(left, prev[..., 0, :] - feet[..., 0, :], prev[..., 1, :] - feet[..., 1, :])  # (B, T, 3)
        w = ((contact_prob.max(-1, keepdim=True).values - self.low) / (self.high - self.low)).clamp(0.0, 1.0) * valid
        v_pred = (rot_local[..., 0, :, :] @ vel_root[..., None])[..., 0] / FPS  # (B, T, 3) m/frame, world
        delta = w * v_foot + (1.0 - w) * v_pred  # (B, T, 3)
        root_pos = trans[:, None] + torch.cumsum(delta, 1)  # (B, T, 3)
        return delta, root_pos, root_pos[:, -1], feet[:, -1], torch.ones_like(has_prev)


# k (..., 3) @ this (3, 9) = the matrix [k]x, row-major, with [k]x v = k x v.
_CROSS_MATRIX = torch.zeros(3, 9)
for _l, _entry, _sign in ((2, 1, -1), (1, 2, 1), (2, 3, 1), (0, 5, -1), (1, 6, -1), (0, 7, 1)):
    _CROSS_MATRIX[_l, _entry] = _sign


def hinged_segment(bone: torch.Tensor, hinge: torch.Tensor, rest_bone: np.ndarray, rest_hinge: np.ndarray) -> torch.Tensor:
    """(..., S, 3, 3) global rotations of S segments whose bones point along `bone` (..., S, 3)
    and whose hinge axes, shared with the child segment each bends against, are `hinge`
    (..., S, 3), from their rest directions (S, 3): the frame (hinge, bone, hinge x bone) at
    rest mapped onto the same frame now."""
    u0 = rest_bone / np.linalg.norm(rest_bone, axis=-1, keepdims=True)
    h0 = rest_hinge - (rest_hinge * u0).sum(-1, keepdims=True) * u0
    h0 = h0 / np.linalg.norm(h0, axis=-1, keepdims=True)
    rest = torch.as_tensor(np.stack([h0, u0, np.cross(h0, u0)], -1), dtype=bone.dtype, device=bone.device)  # (S, 3, 3)
    u = unit(bone)
    h = unit(hinge - (hinge * u).sum(-1, keepdim=True) * u)
    return columns(h, u, cross(h, u)) @ rest.transpose(-1, -2)


class AnalyticLimbs(nn.Module):
    """Thighs and upper arms in closed form from the leaf positions the decoder read, and
    knees and elbows from the nodes' own orientations; blended into the decoder's pose by
    `limb_ik` (1: these alone).

    A knee node sits on the shin, whose orientation it measures: its position less its
    mount (turned by that orientation) is the knee joint; the thigh runs from the hip joint
    to it and turns about itself so its hinge axis (x) is the shin's. Likewise a wrist node
    gives the elbow, and the upper arm runs from the shoulder joint (placed by the
    decoder's spine and collars) to it, hinged (y) with the forearm. Knee and elbow then
    follow exactly from the blended thigh or upper arm and the measured shin or forearm.
    Before the arms, the decoder's spine is swung so that its head joint points where the
    head node (less its mount) is: the shoulders hang from it.
    The decoder, an LSTM, does not learn this geometry: with it, true leaf positions take
    IMU only's test SIP error from 24.6 to 12.6 deg (`evaluate --robustness`,
    `true_leaf_positions`; docs/results/pose.md says what they did without). All lengths in
    the input's distance unit (the canonical body divided by its own head-pelvis normaliser)."""

    LEGS = ((2, 1, 4), (3, 2, 5))  # (node, hip joint, knee joint)
    SPINE, HEAD_JOINT, HEAD_NODE = (3, 6, 9), 15, 4  # spine1-3, head
    ARMS = ((0, 16, 18, 13), (1, 17, 19, 14))  # (node, shoulder joint, elbow joint, collar joint)

    def __init__(self, cfg: ModelConfig, offsets_m: np.ndarray, mounts_m: np.ndarray, normaliser_m: float):
        super().__init__()
        self.weight = cfg.limb_ik
        self.offsets_np = offsets_m / normaliser_m
        self.register_buffer("offsets", torch.tensor(self.offsets_np, dtype=torch.float32), persistent=False)
        self.register_buffer("mounts", torch.tensor(mounts_m / normaliser_m, dtype=torch.float32), persistent=False)
        replaced = [j for c in (1, 2) for j in (self.LEGS[0][c], self.LEGS[1][c])] + \
                   [j for c in (1, 2) for j in (self.ARMS[0][c], self.ARMS[1][c])]  # hips, knees, shoulders, elbows
        self.pick = [N_JOINTS + replaced.index(j) if j in replaced else j for j in range(N_JOINTS)]
        self.spine_pick = [N_JOINTS + self.SPINE.index(j) if j in self.SPINE else j for j in range(N_JOINTS)]

    def forward(self, rot_local: torch.Tensor, leaf: torch.Tensor, ori: torch.Tensor) -> torch.Tensor:
        """rot_local (B, T, 24, 3, 3) with the root global; leaf (B, T, 5, 3) node positions in
        the root frame relative to the pelvis node; ori (B, T, 6, 3, 3) as the input (leaves
        root-relative). Returns rot_local with hips, knees, shoulders and elbows replaced.
        Both sides at once, and the chains only as far as the shoulders: the browser pays for
        every graph node."""
        off, mounts = self.offsets, self.mounts
        rel = leaf + mounts[5]  # nodes relative to the pelvis joint (root frame: the pelvis mount unturned)
        mat_vec = lambda m, v: (m @ v[..., None])[..., 0]  # noqa: E731
        leg_nodes, hips, knees = (list(c) for c in zip(*self.LEGS))
        arm_nodes, shoulders, elbows, collars = (list(c) for c in zip(*self.ARMS))
        # Legs: knee joint = node less its mount on the shin; thigh from the hip to it.
        shin = take(ori, -3, leg_nodes)  # (B, T, 2, 3, 3)
        knee_pos = take(rel, -2, leg_nodes) - mat_vec(shin, take(mounts, 0, leg_nodes))
        thigh = self.blend(hinged_segment(knee_pos - take(off, 0, hips), shin[..., :, 0], self.offsets_np[knees],
                                          np.tile([1.0, 0.0, 0.0], (2, 1))), take(rot_local, -3, hips))
        # Spine: the decoder's, swung so that its head joint points where the head node is.
        eye = torch.eye(3, dtype=rot_local.dtype, device=rot_local.device).expand_as(rot_local[..., :1, :, :])
        rot_local = self.swung_spine(rot_local, torch.cat([eye, rot_local[..., 1:, :, :]], -3),
                                     rel[..., self.HEAD_NODE, :] - mat_vec(ori[..., self.HEAD_NODE, :, :], mounts[self.HEAD_NODE]))
        # Arms: the shoulders placed by that spine and the decoder's collars (root frame: root identity).
        chain_rot, chain_pos = forward_kinematics(torch.cat([eye, rot_local[..., 1:, :, :]], -3), off,
                                                  tuple(collars) + tuple(shoulders))
        collar_rot, shoulder_pos = chain_rot[..., :2, :, :], chain_pos[..., 2:, :]
        forearm = take(ori, -3, arm_nodes)
        elbow_pos = take(rel, -2, arm_nodes) - mat_vec(forearm, take(mounts, 0, arm_nodes))
        upper = self.blend(hinged_segment(elbow_pos - shoulder_pos, forearm[..., :, 1], self.offsets_np[elbows],
                                          np.tile([0.0, 1.0, 0.0], (2, 1))), chain_rot[..., 2:, :, :])
        new = torch.cat([rot_local, thigh, thigh.transpose(-1, -2) @ shin, collar_rot.transpose(-1, -2) @ upper,
                         upper.transpose(-1, -2) @ forearm], -3)  # (B, T, 24 + 8, 3, 3)
        return take(new, -3, self.pick)

    def swung_spine(self, rot_local: torch.Tensor, chain: torch.Tensor, head: torch.Tensor) -> torch.Tensor:
        """rot_local with the spine joints turned, each by a third of the swing that takes the
        decoder's spine1 -> head joint direction onto spine1 -> `head` (B, T, 3), about the
        same root-frame axis at each joint's own place (so the bend spreads over the spine,
        and the direction moves most of the way, not all: the turns higher up swing less of
        the spine); `chain` is rot_local with the root identity. The decoder bends the spine
        from the IMUs alone; the head node's position, fitted to the distances, says where the
        top of it is. Twist about that direction and the collars stay the decoder's."""
        spine = list(self.SPINE)
        rot_g, pos = forward_kinematics(chain, self.offsets, (0, *spine[:-1], self.HEAD_JOINT))
        top = pos[..., -1, :] - self.offsets[spine[0]]  # spine1 joint -> head joint (spine1 sits at its rest offset)
        a, b = unit(top), unit(head - self.offsets[spine[0]])
        normal = cross(a, b)
        # The angle between a and b as 2 atan(|a - b| / |a + b|) (Kahan: accurate at any angle,
        # and fewer graph nodes than atan2); at a = -b the ratio is inf, the angle pi.
        angle = (2.0 / len(spine)) * torch.atan(torch.linalg.vector_norm(a - b, dim=-1)
                                                / torch.linalg.vector_norm(a + b, dim=-1))  # (B, T)
        k = unit(normal)
        kx = (k @ _CROSS_MATRIX.to(k)).reshape(*angle.shape, 3, 3)  # k x . as a matrix
        angle = angle[..., None, None]
        turn = (torch.eye(3, dtype=a.dtype, device=a.device) + torch.sin(angle) * kx
                + (1.0 - torch.cos(angle)) * (kx @ kx))[..., None, :, :]  # Rodrigues, (B, T, 1, 3, 3)
        parent = rot_g[..., :-1, :, :]  # globals of each spine joint's parent, before the turn
        # Turning joint j and all above it by `turn` about its own place, joint after joint,
        # leaves each joint's new local rotation parent^T turn parent local (the parents' own turns cancel).
        turned = parent.transpose(-1, -2) @ turn @ parent @ take(rot_local, -3, spine)
        return take(torch.cat([rot_local, turned], -3), -3, self.spine_pick)

    def blend(self, ik: torch.Tensor, decoder: torch.Tensor) -> torch.Tensor:
        """The closed form's rotation and the decoder's, mixed by `limb_ik` in 6D (first two columns)."""
        if self.weight >= 1.0:
            return ik
        a = self.weight
        cols = (a * ik[..., :2] + (1.0 - a) * decoder[..., :2]).transpose(-1, -2)
        return rot6d_to_rotmat(cols.reshape(*ik.shape[:-2], 6))


# --- the network ---------------------------------------------------------------------------------
class UIPModel(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg, self.kind = cfg, ModelKind(cfg.kind)
        n_imu = 3 * N_SENSORS + 9 * N_SENSORS  # 72
        self.pos_lstm = RecurrentNet(n_imu + (N_PAIRS if self.kind == ModelKind.NO_GCN else 0), 3 * N_LEAVES, cfg)
        self.gcn = DAGCN(cfg) if self.kind == ModelKind.UIP else None
        self.geo = Multilateration(cfg) if self.kind == ModelKind.UIP and cfg.geo_steps > 0 else None
        assert self.geo is None or cfg.gcn_prior, "geo_steps fits the GCN's prior: it needs gcn_prior"
        self.gate = AccelerationGate(cfg) if self.kind == ModelKind.UIP else None
        self.corr_smoother = (CausalSmoother(3 * N_LEAVES, cfg.corr_smoothing, cfg.corr_window)
                         if self.kind == ModelKind.UIP and cfg.gcn_prior and cfg.corr_smoothing > 0 else None)
        self.pose_smoother = CausalSmoother(6 * N_REDUCED, cfg.pose_smoothing, cfg.pose_window) if cfg.pose_smoothing > 0 else None
        self.decoder_distances = self.kind == ModelKind.NO_GCN or (self.kind == ModelKind.UIP and cfg.decoder_distances)
        # Decoder outputs: 15 reduced-joint local rotations (6D), root velocity (3, m/s, root frame), 2 contact logits.
        self.n_out = 6 * N_REDUCED + 3 + 2
        self.decoder = RecurrentNet(3 * N_LEAVES + n_imu + (N_PAIRS if self.decoder_distances else 0), self.n_out, cfg)
        body = load_body()
        self.translation = TranslationIntegrator(cfg, body.offsets_m)
        self.limbs = (AnalyticLimbs(cfg, body.offsets_m, body.mount_m, tpose_normaliser_m(body)) if cfg.limb_ik > 0 else None)
        self.leaf_smoother = (CausalSmoother(3 * N_LEAVES, cfg.leaf_smoothing, cfg.leaf_window)
                              if cfg.leaf_smoothing > 0 and self.kind == ModelKind.UIP else None)

    def state_spec(self, batch: int = 1) -> dict[str, tuple[int, ...]]:
        """Name -> shape of every recurrent state tensor, in the ONNX input order."""
        lstm = (self.cfg.layers, batch, self.cfg.hidden)
        spec = {"pos_h": lstm, "pos_c": lstm, "dec_h": lstm, "dec_c": lstm}
        if self.gate is not None:
            spec["gate_hist"] = (batch, self.cfg.gate_window - 1, N_LEAVES)
        if self.corr_smoother is not None:
            spec["corr_hist"] = (batch, self.cfg.corr_window - 1, 3 * N_LEAVES)
        if self.leaf_smoother is not None:
            spec["leaf_hist"] = (batch, self.cfg.leaf_window - 1, 3 * N_LEAVES)
        if self.pose_smoother is not None:
            spec["pose_hist"] = (batch, self.cfg.pose_window - 1, 6 * N_REDUCED)
        spec.update(trans=(batch, 3), prev_feet=(batch, 2, 3), has_prev=(batch, 1))
        return spec

    def initial_state(self, batch: int = 1, device=None) -> dict[str, torch.Tensor]:
        dtype = self.decoder.out.weight.dtype
        return {k: torch.zeros(s, device=device, dtype=dtype) for k, s in self.state_spec(batch).items()}

    def forward(self, x: torch.Tensor, state: dict[str, torch.Tensor] | None = None, decoder_input=None):
        """x: (B, T, 87) model input. Returns (outputs dict, new state dict).
        `decoder_input`, training only: a function of the fused leaf estimate (B, T, 5, 3)
        giving what the decoder reads instead (`perturbed_truth`)."""
        b, t, _ = x.shape
        assert x.shape[-1] == 87, f"model input has {x.shape[-1]} values per frame, expected 87"
        s = self.initial_state(b, x.device) if state is None else state
        acc, ori, dist = split_input(x)  # (B, T, 6, 3), (B, T, 6, 9), (B, T, 15)
        acc_in = acc.reshape(b, t, -1) * self.cfg.acc_scale  # (B, T, 18)
        imu = torch.cat([acc_in, ori.reshape(b, t, -1)], -1)  # (B, T, 72)
        e_pairs = edge_inputs(dist)  # (B, T, 15), 0 where a distance is missing
        new = {}

        # Branch 1: LSTM -> P_t (root frame, head-pelvis units).
        pos_in = torch.cat([imu, e_pairs], -1) if self.kind == ModelKind.NO_GCN else imu
        p_t, new["pos_h"], new["pos_c"] = self.pos_lstm(pos_in, s["pos_h"], s["pos_c"])
        p_t = p_t.reshape(b, t, N_LEAVES, 3)  # (B, T, 5, 3)
        out = {"p_lstm": p_t, "p_geo": None, "p_gcn": None, "gate": None, "p_fused": p_t}

        # Branch 2 (UIP only): DA-GCN -> P_s, fused by each leaf's own acceleration (Eq. 8).
        if self.gcn is not None:
            # The GCN's prior: the LSTM's estimate, or that estimate fitted to the distances.
            prior = p_t.detach() if self.geo is None else self.geo(p_t.detach(), dist)
            out["p_geo"] = None if self.geo is None else prior
            p_s = self.gcn(ori, e_pairs, *((prior, dist) if self.cfg.gcn_prior else ()))  # (B, T, 5, 3)
            if self.corr_smoother is not None:
                corr, new["corr_hist"] = self.corr_smoother((p_s - prior).reshape(b, t, -1), s["corr_hist"])
                p_s = prior + corr.reshape(b, t, N_LEAVES, 3)
            w, new["gate_hist"] = self.gate(leaf_acc_magnitude(acc), s["gate_hist"])  # (B, T, 5)
            out.update(p_gcn=p_s, gate=w, p_fused=w[..., None] * p_t + (1.0 - w[..., None]) * p_s)

        # Kinematics decoder. Positions are detached: each module learns from its own loss
        # (the paper trains the modules separately) yet sees the branch's real errors.
        dec_pos = out["p_fused"] if decoder_input is None else decoder_input(out["p_fused"].detach())
        if self.leaf_smoother is not None and decoder_input is None:  # the distances' correction of P_t, low-passed
            corr, new["leaf_hist"] = self.leaf_smoother((dec_pos - p_t).detach().reshape(b, t, -1), s["leaf_hist"])
            dec_pos = p_t.detach() + corr.reshape(b, t, N_LEAVES, 3)
        elif self.leaf_smoother is not None:  # positions given from outside (evaluate's true ones) are read as they are
            new["leaf_hist"] = s["leaf_hist"]
        dec_in = [dec_pos.detach().reshape(b, t, -1), imu] + ([e_pairs] if self.decoder_distances else [])
        y, new["dec_h"], new["dec_c"] = self.decoder(torch.cat(dec_in, -1), s["dec_h"], s["dec_c"])
        rot_reduced = rot6d_to_rotmat(y[..., :6 * N_REDUCED].reshape(b, t, N_REDUCED, 6))  # (B, T, 15, 3, 3)
        vel_root = y[..., 6 * N_REDUCED:6 * N_REDUCED + 3]  # (B, T, 3) m/s, root frame
        contact_logit = y[..., 6 * N_REDUCED + 3:]  # (B, T, 2)

        # Full local pose: root = pelvis sensor's global orientation, unobserved joints identity;
        # then the closed-form limbs and the output low-pass, neither trained with (the
        # rotation loss reads the decoder's own `rot_reduced`).
        # Each joint picked from [root, the 15 reduced, identity] in one gather (the browser pays per graph node).
        eye = torch.eye(3, device=x.device, dtype=x.dtype).expand(b, t, 1, 3, 3)
        root = ori[..., ROOT_SENSOR, :].reshape(b, t, 1, 3, 3)  # row-major 3x3
        rot_local = take(torch.cat([root, rot_reduced, eye], 2), 2, _JOINT_FROM)  # (B, T, 24, 3, 3)
        if self.limbs is not None:
            rot_local = self.limbs(rot_local, dec_pos.detach(), ori.reshape(b, t, N_SENSORS, 3, 3))
        if self.pose_smoother is not None:  # low-pass the rotations' orthonormal first two columns
            red = take(rot_local, 2, list(REDUCED_JOINTS))  # (B, T, 15, 3, 3)
            cols = red[..., :2].transpose(-1, -2).reshape(b, t, -1)  # (B, T, 90): column 1, column 2 per joint
            cols, new["pose_hist"] = self.pose_smoother(cols, s["pose_hist"])
            smoothed = rot6d_to_rotmat(cols.reshape(b, t, N_REDUCED, 6))
            rot_local = take(torch.cat([rot_local, smoothed], 2), 2, _REDUCED_REPLACED)

        contact_prob = torch.sigmoid(contact_logit)
        delta, root_pos, new["trans"], new["prev_feet"], new["has_prev"] = self.translation(
            rot_local, contact_prob, vel_root, s["trans"], s["prev_feet"], s["has_prev"])
        out.update(p_read=dec_pos.detach(), rot_reduced=rot_reduced, rot_local=rot_local, vel_root=vel_root, contact_logit=contact_logit,
                   contact_prob=contact_prob, root_delta=delta, root_pos=root_pos)
        return out, {k: new[k] for k in self.state_spec(b)}


_JOINT_FROM = [0 if j == 0 else 1 + REDUCED_JOINTS.index(j) if j in REDUCED_JOINTS else 1 + N_REDUCED
               for j in range(N_JOINTS)]  # index into [root, reduced..., identity]
_REDUCED_REPLACED = [N_JOINTS + REDUCED_JOINTS.index(j) if j in REDUCED_JOINTS else j for j in range(N_JOINTS)]


def perturbed_truth(target: torch.Tensor, estimate: torch.Tensor, prob: float, noise: float) -> torch.Tensor:
    """Leaf positions for the decoder in training: in a fraction `prob` of the windows the
    true positions plus noise (a per-window offset and per-frame jitter, together of a
    standard deviation drawn per window up to `noise`, per axis), else the branch's own
    estimate. Trained on its upstream's estimates alone, which are a function of the same
    IMU input it reads, the decoder learns to ignore them (true positions at validation
    moved its SIP error by 0.2 %); positions that carry what the IMU does not, as
    TransPose/PIP train their later stages, teach it that positions count."""
    b = target.shape[0]
    use = (torch.rand(b, 1, 1, 1, device=target.device) < prob).to(target.dtype)
    sigma = noise * torch.rand(b, 1, 1, 1, device=target.device, dtype=target.dtype)
    jitter = (torch.randn_like(target[:, :1]) + torch.randn_like(target)) * (0.5 ** 0.5)
    return use * (target + sigma * jitter) + (1.0 - use) * estimate


def warm_start(model: UIPModel, source: dict[str, torch.Tensor]) -> dict[str, list[str]]:
    """Loads a trained model's weights (IMU only, usually) into `model`, so that it starts out
    computing exactly what the source computed, and returns which tensors were copied,
    widened or left new.

    A first layer that reads more inputs than the source's (the distances appended to an
    LSTM's input) gets the source's columns and zeros for the new ones. With `gcn_prior`
    the DA-GCN's output layer is zeroed, so P_s = P_t and the gate's blend is P_t: the
    distances then enter through what training learns from them, starting from the
    IMU-only optimum instead of from a random network (a seed's worth of noise apart)."""
    done = {"copied": [], "widened": [], "new": []}
    own = model.state_dict()
    with torch.no_grad():
        for name, t in own.items():
            src = source.get(name)
            if src is not None and src.shape == t.shape:
                t.copy_(src)
                done["copied"].append(name)
            elif (src is not None and name.endswith("inp.weight") and src.dim() == 2
                  and src.shape[0] == t.shape[0] and src.shape[1] < t.shape[1]):
                t.zero_()
                t[:, :src.shape[1]] = src  # new inputs are appended after the source's
                done["widened"].append(name)
            elif src is not None:
                raise ValueError(f"warm start: {name} is {tuple(src.shape)} in the source, {tuple(t.shape)} here")
            else:
                done["new"].append(name)
        if model.gcn is not None and model.cfg.gcn_prior:
            model.gcn.out.w.zero_()
            model.gcn.out.bias.zero_()
    return done


# --- losses --------------------------------------------------------------------------------------


def pairwise_distances(p: torch.Tensor) -> torch.Tensor:
    """(..., 5, 3) leaf positions relative to the root -> (..., 15) distances among the six nodes."""
    pts = torch.cat([p, torch.zeros_like(p[..., :1, :])], -2)  # (..., 6, 3), pelvis at the origin
    return (pair_vectors(pts).pow(2).sum(-1) + 1e-9).sqrt()  # eps: finite gradient at 0


def distance_aware_loss(p_hat, p_target, dist_measured, lam: float):
    """Paper Eq. 9, written as a loss to minimise: (1 - cos(P_hat, P~)) + lam * |d(P_hat) - D|_1.

    All in the input's distance unit (the wearer's T-pose head-pelvis, `features.rs`):
    p_target = leaf_pos_root / that normaliser and D = the true distances in the same
    unit (NaN entries skipped). The paper's D is the measured distances; the truth is at
    hand in training, and a target that carries the UWB noise teaches that noise.
    """
    cos = F.cosine_similarity(p_hat, p_target, dim=-1, eps=1e-6)  # (B, T, 5)
    ok = torch.isfinite(dist_measured)
    err = (pairwise_distances(p_hat) - torch.where(ok, dist_measured, torch.zeros_like(dist_measured))).abs()
    return (1.0 - cos).mean() + lam * (err * ok).sum() / ok.sum().clamp(min=1)


def accumulated_velocity_loss(v_hat, v, windows=(1, 3, 9, 27)):
    """TransPose-style: squared error of the velocity error summed over windows of n frames,
    divided by n (white noise then weighs the same at every n, a bias grows with n)."""
    terms = []
    for n in windows:
        t = (v.shape[1] // n) * n
        if t == 0:
            continue
        e = (v_hat[:, :t] - v[:, :t]).reshape(v.shape[0], t // n, n, 3).sum(2)  # (B, T/n, 3)
        terms.append(e.pow(2).sum(-1).mean() / n)
    return torch.stack(terms).mean()


def pose_losses(out: dict, batch: dict, dist_lambda: float, pos_l2: float = 0.0) -> dict[str, torch.Tensor]:
    """Loss terms (and the `leaf_err` diagnostic, not a loss). batch: model_input (B, T, 87), leaf_pos_root (B, T, 5, 3) m,
    normaliser_m (B, T), dist_true (B, T, 15) input units, rot_reduced (B, T, 15, 3, 3), contact (B, T, 2),
    vel_root (B, T, 3) m/s."""
    target = batch["leaf_pos_root"] / batch["normaliser_m"][..., None, None]  # the input's distance unit
    dist = batch["dist_true"]
    branches = [out["p_lstm"]] + [out[k] for k in ("p_geo", "p_gcn") if out.get(k) is not None]
    pos = sum(distance_aware_loss(p, target, dist, dist_lambda) for p in branches)
    if pos_l2 > 0:  # optional, not in the paper: Eq. 9 fixes the scale only through lambda * L1
        pos = pos + pos_l2 * sum((p - target).pow(2).sum(-1).mean() for p in branches)
    with torch.no_grad():  # diagnostic only: fused leaf position error, head-pelvis units
        leaf_err = (out["p_fused"] - target).norm(dim=-1).mean()
    return {
        "leaf_err": leaf_err,
        "pos": pos,
        "rot": (out["rot_reduced"] - batch["rot_reduced"]).pow(2).sum((-1, -2)).mean(),  # L2
        "contact": F.binary_cross_entropy_with_logits(out["contact_logit"], batch["contact"]),
        "vel": accumulated_velocity_loss(out["vel_root"], batch["vel_root"]),
    }
