"""The canonical body (`core-rs/crates/uip-body/data/body.json`) for Python, and its FK.

Only the skeleton is read: joint rest offsets, parents and the sensor mounts. No SMPL
file is used anywhere. Frame: metres, y up, the body faces +z, rest = T-pose with all
rest global joint rotations identity (so local rotations compose directly).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from train.layout import JOINTS, PARENTS, SENSOR_JOINTS, SENSORS

BODY_JSON = Path(__file__).resolve().parents[2] / "core-rs" / "crates" / "uip-body" / "data" / "body.json"


@dataclass(frozen=True)
class Body:
    offsets_m: np.ndarray  # (24, 3) joint position relative to its parent at rest; root: rest pelvis position
    parents: tuple[int, ...]  # (24,) SMPL parents, -1 for the root
    mount_m: np.ndarray  # (6, 3) sensor mount relative to its joint (SENSOR_JOINTS), rest axes
    height_m: float  # standing height of this body


def load_body(path: Path = BODY_JSON) -> Body:
    """Reads the canonical body; raises ValueError if it does not have SMPL-24 topology."""
    data = json.loads(Path(path).read_text())
    names = [j["name"] for j in data["joints"]]
    if tuple(names) != JOINTS:
        raise ValueError(f"{path}: joints {names} are not the SMPL-24 order of train/layout.py")
    parents = tuple(-1 if j["parent"] is None else names.index(j["parent"]) for j in data["joints"])
    if parents != PARENTS:
        raise ValueError(f"{path}: parents {parents} differ from SMPL-24")
    offsets = np.array([j["offset_m"] for j in data["joints"]], dtype=np.float64)
    mounts = np.array([s["position_m"] for s in data["sensors"]], dtype=np.float64)
    joints_of_mounts = tuple(names.index(s["joint"]) for s in data["sensors"])
    if joints_of_mounts != SENSOR_JOINTS:
        raise ValueError(f"{path}: sensor joints {joints_of_mounts} differ from {SENSOR_JOINTS}")
    return Body(offsets, parents, mounts, float(data["reference_height_m"]))


def forward_kinematics(rot_local: np.ndarray, body: Body, root_pos: np.ndarray | None = None):
    """Global joint rotations and positions from local rotations.

    rot_local: (..., 24, 3, 3) local rotations (root entry: global root orientation).
    root_pos: (..., 3) pelvis position; None puts the pelvis at the origin.
    Returns (rot_global (..., 24, 3, 3), pos (..., 24, 3)), metres.
    """
    rot_g = [rot_local[..., 0, :, :]]
    pos = [np.zeros(rot_local.shape[:-3] + (3,)) if root_pos is None else np.asarray(root_pos, np.float64)]
    for j in range(1, len(body.parents)):
        p = body.parents[j]
        rot_g.append(rot_g[p] @ rot_local[..., j, :, :])
        pos.append(pos[p] + rot_g[p] @ body.offsets_m[j])
    return np.stack(rot_g, -3), np.stack(pos, -2)


def sensor_mounts(rot_global: np.ndarray, pos: np.ndarray, body: Body) -> np.ndarray:
    """(..., 6, 3) world positions of the six sensor mounts from an FK result."""
    j = list(SENSOR_JOINTS)
    return pos[..., j, :] + np.einsum("...sij,sj->...si", rot_global[..., j, :, :], body.mount_m)


def tpose_normaliser_m(body: Body) -> float:
    """The head-pelvis mount distance of `body` in its rest T-pose: the distance unit of the
    model input for this body (`features::normalising_pair`; every body scales with it)."""
    eye = np.broadcast_to(np.eye(3), (len(body.parents), 3, 3))
    mounts = sensor_mounts(*forward_kinematics(eye, body), body)
    return float(np.linalg.norm(mounts[SENSORS.index("head")] - mounts[SENSORS.index("pelvis")]))
