"""Build the project's licence-clean canonical body from the CC0 MakeHuman base mesh.

Run from the repository root:  python -m train.body.build_body

Reads  ../shared/data/makehuman/{base.obj, rig.cmu_mb.json, weights.cmu_mb.json}
Writes public/avatar/body.glb                    skinned mesh, 24 SMPL-named joints
       core-rs/crates/uip-body/data/body.json     what the Rust crate `uip-body` needs

What it does, in order (each step is one function below):
1. Parse the OBJ (decimetres, Y up, faces +Z, A-pose). Only the `body` group is skin;
   the `joint-*` helper cubes give the rig's joint centres (the rig JSON names, per bone,
   which cube (strategy CUBE) or which vertices (strategy MEAN) its head sits on).
2. Map the 31 CMU-named MakeHuman bones onto the 24 SMPL joints (`BONE_TO_JOINT`) and
   sum their skin weights per joint.
3. Pose the A-pose mesh into the SMPL rest convention: a T-pose, arms horizontal, so
   that zero local rotations mean the same pose as SMPL's zero pose and SMPL-style
   joint rotations (rest global frames = world axes) carry over unchanged. The arm
   chain (shoulder, elbow, wrist) is rotated by linear blend skinning with the merged
   weights, each bone by the smallest rotation that makes it point along +-X.
4. Metres, feet on y = 0, pelvis above the origin, scaled to the reference height
   (REFERENCE_HEIGHT_M, top of head to sole).
5. Sensor mounts on the skin, a capsule per segment fitted to the skin vertices
   of that segment, sole contact points, and the glTF file.

Everything written is derived from CC0 data by this script; see public/avatar/LICENSE.md.
"""

from __future__ import annotations

import json
import os
import struct
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# --- configuration -------------------------------------------------------------------
REPO = Path(__file__).resolve().parents[2]
# $UIP_SHARED (set by the test scripts) or <repo>/../shared
SHARED = Path(os.environ.get("UIP_SHARED", REPO.parent / "shared"))
MAKEHUMAN = SHARED / "data" / "makehuman"
OUT_GLB = REPO / "public" / "avatar" / "body.glb"
OUT_JSON = REPO / "core-rs" / "crates" / "uip-body" / "data" / "body.json"

REFERENCE_HEIGHT_M = 1.75  # standing height (sole to top of head) of the canonical body
DECIMETRE_M = 0.1  # base.obj units
CAPSULE_COVERAGE = 0.80  # fraction of a segment's skin vertices inside its capsule
# ---------------------------------------------------------------------------------------

# SMPL-24 topology (reference.md): names in SMPL order and parent indices.
JOINTS = [
    "pelvis", "l_hip", "r_hip", "spine1", "l_knee", "r_knee", "spine2", "l_ankle",
    "r_ankle", "spine3", "l_foot", "r_foot", "neck", "l_collar", "r_collar", "head",
    "l_shoulder", "r_shoulder", "l_elbow", "r_elbow", "l_wrist", "r_wrist", "l_hand",
    "r_hand",
]
PARENTS = [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 20, 21]
J = {n: i for i, n in enumerate(JOINTS)}

# Where each SMPL joint sits on the MakeHuman rig: the head of this bone, or for the
# hand (a leaf in SMPL, about at the knuckles) the middle-finger base cube.
JOINT_SOURCE = {
    "pelvis": ("bone", "Hips"), "spine1": ("bone", "LowerBack"), "spine2": ("bone", "Spine"),
    "spine3": ("bone", "Spine1"), "neck": ("bone", "Neck"), "head": ("bone", "Head"),
}
for side, s in (("l", "Left"), ("r", "Right")):
    JOINT_SOURCE.update({
        f"{side}_hip": ("bone", f"{s}UpLeg"), f"{side}_knee": ("bone", f"{s}Leg"),
        f"{side}_ankle": ("bone", f"{s}Foot"), f"{side}_foot": ("bone", f"{s}ToeBase"),
        f"{side}_collar": ("bone", f"{s}Shoulder"), f"{side}_shoulder": ("bone", f"{s}Arm"),
        f"{side}_elbow": ("bone", f"{s}ForeArm"), f"{side}_wrist": ("bone", f"{s}Hand"),
        f"{side}_hand": ("cube", f"joint-{side}-finger-3-1"),
    })

# Which SMPL joint takes the skin weights of each of the 31 MakeHuman bones: a bone
# deforms the skin between its head and tail, which is the segment SMPL drives with the
# joint at that head. Palm bones go to the wrist, finger bones to the SMPL hand joint.
BONE_TO_JOINT = {
    "Hips": "pelvis", "LHipJoint": "pelvis", "RHipJoint": "pelvis",
    "LowerBack": "spine1", "Spine": "spine2", "Spine1": "spine3",
    "Neck": "neck", "Neck1": "neck", "Head": "head",
}
for side, s, short in (("l", "Left", "L"), ("r", "Right", "R")):
    BONE_TO_JOINT.update({
        f"{s}UpLeg": f"{side}_hip", f"{s}Leg": f"{side}_knee", f"{s}Foot": f"{side}_ankle",
        f"{s}ToeBase": f"{side}_foot", f"{s}Shoulder": f"{side}_collar",
        f"{s}Arm": f"{side}_shoulder", f"{s}ForeArm": f"{side}_elbow",
        f"{s}Hand": f"{side}_wrist", f"{s}FingerBase": f"{side}_wrist",
        f"{s}HandFinger1": f"{side}_hand", f"{short}Thumb": f"{side}_hand",
    })

# Sensor order used everywhere in the project (reference.md): [lw, rw, lk, rk, head, root].
SENSORS = ["left_wrist", "right_wrist", "left_knee", "right_knee", "head", "pelvis"]


class BuildError(Exception):
    """A source file does not have what the builder expects; names file and line."""


# --- 1. parsing -------------------------------------------------------------------------
@dataclass
class Obj:
    verts: np.ndarray  # (V, 3) decimetres, all groups
    groups: dict[str, list[list[int]]]  # group -> faces (0-based vertex ids)


def load_obj(path: Path) -> Obj:
    verts: list[list[float]] = []
    groups: dict[str, list[list[int]]] = {}
    cur = None
    with path.open() as f:
        for lineno, line in enumerate(f, 1):
            try:
                if line.startswith("v "):
                    xyz = [float(x) for x in line.split()[1:4]]
                    if len(xyz) != 3 or not np.all(np.isfinite(xyz)):
                        raise ValueError("vertex needs 3 finite numbers")
                    verts.append(xyz)
                elif line.startswith("g "):
                    cur = line.split()[1]
                    groups.setdefault(cur, [])
                elif line.startswith("f "):
                    if cur is None:
                        raise ValueError("face before any group")
                    groups[cur].append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
            except ValueError as e:
                raise BuildError(f"{path}:{lineno}: {e}") from e
    return Obj(np.asarray(verts, dtype=np.float64), groups)


def group_centre(obj: Obj, name: str, src: Path) -> np.ndarray:
    if name not in obj.groups:
        raise BuildError(f"{src}: no helper group {name!r}")
    ids = np.unique(np.concatenate([np.asarray(f) for f in obj.groups[name]]))
    return obj.verts[ids].mean(axis=0)


def bone_heads(obj: Obj, rig: dict, obj_path: Path) -> dict[str, np.ndarray]:
    """Head position of each rig bone, from the cube or vertex mean the rig names."""
    heads = {}
    for bone, spec in rig.items():
        h = spec["head"]
        if h["strategy"] == "CUBE":
            heads[bone] = group_centre(obj, h["cube_name"], obj_path)
        elif h["strategy"] == "MEAN":
            heads[bone] = obj.verts[np.asarray(h["vertex_indices"])].mean(axis=0)
        else:
            raise BuildError(f"rig bone {bone}: unknown head strategy {h['strategy']!r}")
    return heads


# --- 2. joints and weights --------------------------------------------------------------
def smpl_joints(obj: Obj, heads: dict[str, np.ndarray], obj_path: Path) -> np.ndarray:
    p = np.zeros((24, 3))
    for name, (kind, ref) in JOINT_SOURCE.items():
        p[J[name]] = heads[ref] if kind == "bone" else group_centre(obj, ref, obj_path)
    return p


def merged_weights(weights: dict, n_verts: int, wpath: Path) -> np.ndarray:
    missing = set(weights) ^ set(BONE_TO_JOINT)
    if missing:
        raise BuildError(f"{wpath}: bones not matching the CMU 31-bone map: {sorted(missing)}")
    w = np.zeros((n_verts, 24))
    for bone, pairs in weights.items():
        j = J[BONE_TO_JOINT[bone]]
        for vid, wt in pairs:
            w[vid, j] += wt
    return w


# --- 3. A-pose -> T-pose ----------------------------------------------------------------
def arc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation matrix turning direction a onto direction b."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if c < -0.999999:
        raise BuildError("arc: opposite directions, rotation undefined")
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def to_t_pose(verts: np.ndarray, joints: np.ndarray, w: np.ndarray):
    """Rotate each arm chain so upper arm, forearm and hand point along +-X (LBS)."""
    G = np.tile(np.eye(3), (24, 1, 1))  # global rotation of each joint, rest -> T
    for side, sx in (("l", 1.0), ("r", -1.0)):
        chain = [J[f"{side}_shoulder"], J[f"{side}_elbow"], J[f"{side}_wrist"], J[f"{side}_hand"]]
        for a, b in zip(chain[:-1], chain[1:]):
            G[a] = arc(G[PARENTS[a]] @ (joints[b] - joints[a]), np.array([sx, 0.0, 0.0])) @ G[PARENTS[a]]
        G[chain[-1]] = G[chain[-2]]
    # New joint positions by FK from the old offsets.
    newj = joints.copy()
    for j in range(1, 24):
        p = PARENTS[j]
        newj[j] = newj[p] + G[p] @ (joints[j] - joints[p])
    # LBS: v' = sum_j w_j (G_j (v - p_j) + p'_j)
    wn = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-12)
    out = np.zeros_like(verts)
    for j in range(24):
        if np.any(wn[:, j] > 0):
            out += wn[:, j:j + 1] * ((verts - joints[j]) @ G[j].T + newj[j])
    return out, newj


# --- 4./5. surface, mounts, capsules ----------------------------------------------------
def vertex_normals(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    n = np.zeros_like(verts)
    fn = np.cross(verts[tris[:, 1]] - verts[tris[:, 0]], verts[tris[:, 2]] - verts[tris[:, 0]])
    for k in range(3):
        np.add.at(n, tris[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def frame_quat(x_axis: np.ndarray, z_axis: np.ndarray) -> list[float]:
    """Quaternion [x, y, z, w] of the frame whose z is z_axis and x is x_axis made orthogonal."""
    z = z_axis / np.linalg.norm(z_axis)
    x = x_axis - (x_axis @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.column_stack([x, y, z])
    return mat_to_quat(m)


def mat_to_quat(m: np.ndarray) -> list[float]:
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return [float(v) for v in (q if q[3] >= 0 else -q)]


def pick_mounts(verts, normals, joints, dom):
    """Choose one skin vertex per sensor; return body.json mount entries."""
    mounts = []
    for sensor in SENSORS:
        if sensor.endswith("wrist"):
            side = sensor[0]
            seg, nxt = J[f"{side}_elbow"], J[f"{side}_wrist"]
            axis = joints[nxt] - joints[seg]
            t = (verts - joints[seg]) @ axis / (axis @ axis)
            # Back of the wrist, on the forearm just before the wrist joint: a watch
            # position. The T-pose hand is palm down, so the back of the wrist faces +Y.
            cand = (t > 0.86) & (t < 0.94) & np.isin(dom, [seg, nxt])
            score = verts[:, 1]
            outward_hint = np.array([0.0, 1.0, 0.0])
            x_hint = axis
        elif sensor.endswith("knee"):
            side = sensor[0]
            seg, nxt = J[f"{side}_knee"], J[f"{side}_ankle"]
            axis = joints[nxt] - joints[seg]
            t = (verts - joints[seg]) @ axis / (axis @ axis)
            # Front of the shank, a hand-width below the knee joint centre.
            cand = (t > 0.14) & (t < 0.20) & (dom == seg)
            score = verts[:, 2]
            outward_hint = np.array([0.0, 0.0, 1.0])
            x_hint = axis
        elif sensor == "head":
            seg = J["head"]
            top = verts[dom == seg, 1].max()
            y0 = joints[seg][1]
            # Back of the head, a bit above the head joint (occiput), on the midline.
            cand = (dom == seg) & (np.abs(verts[:, 0]) < 0.012) & (verts[:, 1] > y0 + 0.35 * (top - y0)) & (verts[:, 1] < y0 + 0.55 * (top - y0))
            score = -verts[:, 2]
            outward_hint = np.array([0.0, 0.0, -1.0])
            x_hint = np.array([0.0, 1.0, 0.0])
        else:  # pelvis: lower back, on the midline between pelvis and spine1 heights
            seg = J["pelvis"]
            y0, y1 = joints[seg][1], joints[J["spine1"]][1]
            cand = np.isin(dom, [seg, J["spine1"]]) & (np.abs(verts[:, 0]) < 0.012) & (verts[:, 1] > y0) & (verts[:, 1] < y1)
            score = -verts[:, 2]
            outward_hint = np.array([0.0, 0.0, -1.0])
            x_hint = np.array([0.0, 1.0, 0.0])
        if not np.any(cand):
            raise BuildError(f"no skin vertex found for sensor {sensor}")
        ids = np.flatnonzero(cand)
        v = int(ids[np.argmax(score[ids])])
        n = normals[v]
        if n @ outward_hint < 0.5:
            raise BuildError(f"sensor {sensor}: vertex {v} normal {n} does not face {outward_hint}")
        mounts.append({
            "sensor": sensor,
            "joint": JOINTS[seg],
            "vertex": v,
            "position_m": [float(c) for c in verts[v] - joints[seg]],
            "rotation_xyzw": frame_quat(x_hint, n),
        })
    return mounts


def wquantile(x: np.ndarray, wt: np.ndarray, q):
    """Quantile of x where each sample counts with weight wt (here: skin area)."""
    # Stable: tied values keep the vertex order, so the quantile (and the committed
    # capsules) do not depend on which sort the CPU's numpy build dispatches to.
    o = np.argsort(x, kind="stable")
    cw = np.cumsum(wt[o])
    return np.interp(np.asarray(q) * cw[-1], cw, x[o])


def fit_capsule(pts: np.ndarray, area: np.ndarray, axes: list[np.ndarray]):
    """Smallest-volume capsule among candidate axes holding CAPSULE_COVERAGE of the skin.

    Quantiles are weighted by the skin area each vertex stands for: the face and hands
    are meshed far more densely than the trunk, and plain vertex counts would pull the
    head capsule into the face.
    """
    best = None
    c = (pts * area[:, None]).sum(axis=0) / area.sum()
    for a in axes:
        a = a / np.linalg.norm(a)
        u = (pts - c) @ a
        r_ax = np.linalg.norm((pts - c) - np.outer(u, a), axis=1)
        r = float(wquantile(r_ax, area, CAPSULE_COVERAGE))
        lo, hi = wquantile(u, area, [0.02, 0.98])
        lo, hi = lo + 0.5 * r, hi - 0.5 * r
        if hi < lo:
            lo = hi = 0.5 * (lo + hi)
        p0, p1 = c + lo * a, c + hi * a
        # radius so that the coverage holds for the distance to the segment
        s = np.clip((pts - p0) @ (p1 - p0) / max((p1 - p0) @ (p1 - p0), 1e-12), 0, 1)
        d = np.linalg.norm(pts - (p0 + np.outer(s, p1 - p0)), axis=1)
        r = float(wquantile(d, area, CAPSULE_COVERAGE))
        vol = np.pi * r * r * (hi - lo) + 4.0 / 3.0 * np.pi * r ** 3
        if best is None or vol < best[0]:
            best = (vol, p0, p1, r)
    return best[1], best[2], best[3]


def vertex_areas(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    fa = 0.5 * np.linalg.norm(np.cross(verts[tris[:, 1]] - verts[tris[:, 0]], verts[tris[:, 2]] - verts[tris[:, 0]]), axis=1)
    a = np.zeros(len(verts))
    for k in range(3):
        np.add.at(a, tris[:, k], fa / 3.0)
    return a


def capsules(verts, area, joints, dom):
    children = {j: [k for k in range(24) if PARENTS[k] == j] for j in range(24)}
    out = []
    for j in range(24):
        sel = dom == j
        pts = verts[sel]
        if len(pts) < 8:
            continue
        axes = [np.eye(3)[k] for k in range(3)]
        if children[j]:
            axes.append(joints[children[j][0]] - joints[j])
        elif PARENTS[j] >= 0:
            axes.append(joints[j] - joints[PARENTS[j]])
        p0, p1, r = fit_capsule(pts, area[sel], axes)
        out.append({
            "joint": JOINTS[j],
            "a_m": [float(x) for x in p0 - joints[j]],
            "b_m": [float(x) for x in p1 - joints[j]],
            "radius_m": r,
        })
    return out


def sole_contacts(verts, joints, dom):
    """Heel, ball and toe-tip points of each sole, from the skin vertices within 1 cm of
    the floor: the rearmost (heel), the one closest under the SMPL foot joint (ball of
    the foot, the pivot at toe-off) and the foremost (toe tip). Heel and ball belong to
    the rigid foot (ankle segment), the tip to the toes (foot segment). Motion import
    puts the floor under heels and balls: a source without a toe joint keeps the toes
    rigid, and their tip would dip through the floor at every toe-off."""
    out = []
    for side in ("l", "r"):
        ankle, foot = J[f"{side}_ankle"], J[f"{side}_foot"]
        ids = np.flatnonzero(np.isin(dom, [ankle, foot]))
        sole = ids[verts[ids, 1] < verts[ids, 1].min() + 0.01]
        under = np.linalg.norm((verts[sole] - joints[foot])[:, [0, 2]], axis=1)
        for name, j, v in (("heel", ankle, sole[np.argmin(verts[sole, 2])]),
                           ("ball", ankle, sole[np.argmin(under)]),
                           ("toe", foot, sole[np.argmax(verts[sole, 2])])):
            out.append({"name": f"{side}_{name}", "joint": JOINTS[j],
                        "position_m": [float(x) for x in verts[v] - joints[j]]})
    return out


# --- glTF ----------------------------------------------------------------------------
def write_glb(path: Path, verts, normals, tris, joints, w4_idx, w4_val):
    """Minimal glTF 2.0 binary: one skinned mesh, 24 joint nodes named as SMPL."""
    blobs: list[bytes] = []
    views, accessors = [], []
    offset = 0

    def add(arr: np.ndarray, comp: int, typ: str, target=None, minmax=False):
        nonlocal offset
        data = arr.tobytes()
        pad = (-len(data)) % 4
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target:
            view["target"] = target
        views.append(view)
        blobs.append(data + b"\0" * pad)
        offset += len(data) + pad
        acc = {"bufferView": len(views) - 1, "componentType": comp, "count": int(arr.shape[0]), "type": typ}
        if minmax:
            acc["min"] = [float(x) for x in arr.min(axis=0)]
            acc["max"] = [float(x) for x in arr.max(axis=0)]
        accessors.append(acc)
        return len(accessors) - 1

    F32, U16, U8 = 5126, 5123, 5121
    pos = add(verts.astype(np.float32), F32, "VEC3", 34962, minmax=True)
    nor = add(normals.astype(np.float32), F32, "VEC3", 34962)
    jnt = add(w4_idx.astype(np.uint8), U8, "VEC4", 34962)
    wgt = add(w4_val.astype(np.float32), F32, "VEC4", 34962)
    idx = add(tris.astype(np.uint16).reshape(-1), U16, "SCALAR", 34963)
    ibm = np.tile(np.eye(4, dtype=np.float32), (24, 1, 1))
    ibm[:, 3, :3] = -joints  # column-major: translation in the 4th column
    ibm_acc = add(ibm.reshape(24, 16), F32, "MAT4")

    nodes = []
    for j in range(24):
        p = PARENTS[j]
        t = joints[j] - (joints[p] if p >= 0 else 0.0)
        node = {"name": JOINTS[j], "translation": [float(x) for x in t]}
        kids = [k for k in range(24) if PARENTS[k] == j]
        if kids:
            node["children"] = kids
        nodes.append(node)
    nodes.append({"name": "body", "mesh": 0, "skin": 0})
    gltf = {
        "asset": {"version": "2.0", "generator": "uip train/body/build_body.py",
                  "copyright": "CC0 1.0, derived from the MakeHuman base mesh (see LICENSE.md)"},
        "scene": 0,
        "scenes": [{"nodes": [0, 24]}],
        "nodes": nodes,
        "skins": [{"joints": list(range(24)), "skeleton": 0, "inverseBindMatrices": ibm_acc}],
        "meshes": [{"name": "body", "primitives": [{
            "attributes": {"POSITION": pos, "NORMAL": nor, "JOINTS_0": jnt, "WEIGHTS_0": wgt},
            "indices": idx, "material": 0}]}],
        "materials": [{"name": "skin", "pbrMetallicRoughness": {
            "baseColorFactor": [0.80, 0.62, 0.52, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.8}}],
        "buffers": [{"byteLength": offset}],
        "bufferViews": views,
        "accessors": accessors,
    }
    js = json.dumps(gltf, separators=(",", ":")).encode()
    js += b" " * ((-len(js)) % 4)
    binary = b"".join(blobs)
    total = 12 + 8 + len(js) + 8 + len(binary)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        f.write(struct.pack("<III", 0x46546C67, 2, total))
        f.write(struct.pack("<II", len(js), 0x4E4F534A) + js)
        f.write(struct.pack("<II", len(binary), 0x004E4942) + binary)


def top4(w: np.ndarray):
    idx = np.argsort(-w, axis=1, kind="stable")[:, :4]  # stable: ties as in wquantile
    val = np.take_along_axis(w, idx, axis=1)
    val = val / val.sum(axis=1, keepdims=True)
    val = val.astype(np.float32)
    val[:, 0] += 1.0 - val.sum(axis=1)  # exact unit sum in float32 for the validator
    idx[val == 0] = 0
    return idx, val


# --- main -------------------------------------------------------------------------------
def build(out_glb: Path = OUT_GLB, out_json: Path = OUT_JSON, makehuman: Path = MAKEHUMAN) -> dict:
    obj_path = makehuman / "base.obj"
    rig_path = makehuman / "rig.cmu_mb.json"
    w_path = makehuman / "weights.cmu_mb.json"
    obj = load_obj(obj_path)
    rig = json.loads(rig_path.read_text())
    weights = json.loads(w_path.read_text())["weights"]

    heads = bone_heads(obj, rig, obj_path)
    joints = smpl_joints(obj, heads, obj_path)
    w_all = merged_weights(weights, len(obj.verts), w_path)

    quads = np.asarray(obj.groups["body"])  # (F, 4), the skin only
    if quads.shape[1] != 4:
        raise BuildError(f"{obj_path}: body group is expected to be all quads")
    used = np.unique(quads)
    remap = -np.ones(len(obj.verts), dtype=np.int64)
    remap[used] = np.arange(len(used))
    tris = remap[np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])]
    verts = obj.verts[used]
    w = w_all[used]
    if np.any(w.sum(axis=1) <= 0):
        raise BuildError(f"{w_path}: some body vertices carry no weight")

    verts, joints = to_t_pose(verts, joints, w)

    # Metres, reference height, feet on the floor, pelvis above the origin.
    verts = verts * DECIMETRE_M
    joints = joints * DECIMETRE_M
    scale = REFERENCE_HEIGHT_M / (verts[:, 1].max() - verts[:, 1].min())
    verts *= scale
    joints *= scale
    shift = np.array([-joints[0, 0], -verts[:, 1].min(), -joints[0, 2]])
    verts += shift
    joints += shift

    normals = vertex_normals(verts, tris)
    dom = np.argmax(w, axis=1)
    mounts = pick_mounts(verts, normals, joints, dom)
    caps = capsules(verts, vertex_areas(verts, tris), joints, dom)
    contacts = sole_contacts(verts, joints, dom)

    offsets = [joints[j] - (joints[PARENTS[j]] if PARENTS[j] >= 0 else 0.0) for j in range(24)]
    body = {
        "format": "uip-body/1",
        "generated_by": "python -m train.body.build_body (do not edit by hand)",
        "licence": "CC0-1.0; derived from the MakeHuman base mesh (public/avatar/LICENSE.md)",
        "frame": "metres; y up, body faces +z, its left is +x; rest = T-pose, all rest global joint rotations identity (SMPL zero-pose convention); floor y = 0",
        "reference_height_m": REFERENCE_HEIGHT_M,
        "joints": [
            {"name": JOINTS[j], "parent": JOINTS[PARENTS[j]] if PARENTS[j] >= 0 else None,
             "offset_m": [float(x) for x in offsets[j]]}
            for j in range(24)
        ],
        "sensors": mounts,
        "capsules": caps,
        "contacts": contacts,
    }
    out_json.parent.mkdir(parents=True, exist_ok=True)
    out_json.write_text(json.dumps(body, indent=1) + "\n")

    w_idx, w_val = top4(w)
    write_glb(out_glb, verts, normals, tris, joints, w_idx, w_val)
    return {"verts": len(verts), "tris": len(tris), "height": verts[:, 1].max(),
            "glb_bytes": out_glb.stat().st_size, "pelvis_y": joints[0, 1]}


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out-glb", type=Path, default=OUT_GLB)
    ap.add_argument("--out-json", type=Path, default=OUT_JSON)
    ap.add_argument("--makehuman", type=Path, default=MAKEHUMAN, help="folder with base.obj, rig and weights")
    args = ap.parse_args(argv)
    try:
        info = build(args.out_glb, args.out_json, args.makehuman)
    except BuildError as e:
        print(f"build_body: {e}", file=sys.stderr)
        return 1
    print(f"build_body: wrote {args.out_glb} ({info['glb_bytes']} bytes, "
          f"{info['verts']} vertices, {info['tris']} triangles) and {args.out_json}; "
          f"height {info['height']:.3f} m, pelvis at y = {info['pelvis_y']:.3f} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
