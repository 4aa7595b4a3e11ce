"""A folder is a dataset: `python -m train.dataset --source DIR` on a mixed folder (BVH of
several rig conventions, a JSON-mapped BVH, CMU ASF/AMC, an AMASS-style .npz), the
proposed split, and `--part` builds that merge into the full build's shards.

The folder is written here from real clips of ../shared/data/mocap, cut to a few seconds
so each build takes seconds: ReActIdle (Blender names, MIT) as is and renamed the Mixamo
way in centimetres and anonymously with a joint map, CMU 02_01 (ASF/AMC), and that CMU
walk again as SMPL parameters, z up, the way AMASS stores them."""

import json
import re
import tarfile

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from train import dataset

MIXAMO = {"pelvis": "mixamorig:Hips", "spine": "mixamorig:Spine", "spine.001": "mixamorig:Spine1",
          "neck": "mixamorig:Neck", "face": "mixamorig:Head", "thigh.L": "mixamorig:LeftUpLeg",
          "shin.L": "mixamorig:LeftLeg", "foot.L": "mixamorig:LeftFoot", "thigh.R": "mixamorig:RightUpLeg",
          "shin.R": "mixamorig:RightLeg", "foot.R": "mixamorig:RightFoot",
          **{f"{a}.{s}": f"mixamorig:{side}{b}" for s, side in (("L", "Left"), ("R", "Right"))
             for a, b in (("shoulder", "Shoulder"), ("upper_arm", "Arm"), ("forearm", "ForeArm"))}}


def bvh_rewritten(text: str, names: dict[str, str], scale: float, frames: int) -> str:
    """The BVH with joints renamed, lengths (OFFSETs, position channels) scaled and only `frames` frames."""
    head, motion = text.split("MOTION", 1)
    is_pos = [c.endswith("position") for line in head.splitlines() if line.split()[:1] == ["CHANNELS"]
              for c in line.split()[2:]]
    head = re.sub(r"^(\s*(?:ROOT|JOINT)\s+)(\S+)", lambda m: m[1] + names.get(m[2], m[2]), head, flags=re.M)
    head = re.sub(r"^(\s*OFFSET)((?:\s+\S+){3})", lambda m: m[1] + "".join(f" {float(v) * scale:.9f}" for v in m[2].split()),
                  head, flags=re.M)
    lines = [line for line in motion.strip().splitlines()]
    body = [" ".join(f"{float(v) * scale:.9f}" if p else v for v, p in zip(line.split(), is_pos))
            for line in lines[2:2 + frames]]
    return head + f"MOTION\nFrames: {len(body)}\n{lines[1]}\n" + "\n".join(body) + "\n"


def amc_cut(text: str, frames: int) -> str:
    """The AMC up to (not including) frame `frames + 1`."""
    out = []
    for line in text.splitlines():
        if line.strip() == str(frames + 1):
            break
        out.append(line)
    return "\n".join(out) + "\n"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    import uip_core

    root = tmp_path_factory.mktemp("mocap") / "my-captures"
    mocap = dataset.shared_dir() / "data" / "mocap"
    with tarfile.open(mocap / "reactidle.tar.xz", mode="r:xz") as tar:
        idle = tar.extractfile("reactidle/acted/001_acted.bvh").read().decode()
        idle2 = tar.extractfile("reactidle/genuine/000_genuine.bvh").read().decode()
    with tarfile.open(mocap / "cmu-asfamc.tar.xz", mode="r:xz") as tar:
        asf = tar.extractfile("cmu-asfamc/subjects/02/02.asf").read().decode()
        amc = tar.extractfile("cmu-asfamc/subjects/02/02_01.amc").read().decode()
    frames = 96  # 4 s at 24 fps
    for rel, text in [("blender/001_acted.bvh", bvh_rewritten(idle, {}, 1.0, frames)),
                      ("blender/000_genuine.bvh", bvh_rewritten(idle2, {}, 1.0, frames)),
                      ("mixamo/005_idle.bvh", bvh_rewritten(idle, MIXAMO, 100.0, frames)),
                      ("custom/rig/006_idle.bvh", bvh_rewritten(idle2, {k: f"b{i}" for i, k in enumerate(MIXAMO)}, 1.0, frames)),
                      ("cmu/02/02.asf", asf), ("cmu/02/02_01.amc", amc_cut(amc, 480))]:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    # The joint map sits a folder above the clip it maps.
    joints = {"pelvis": "pelvis", "spine1": "spine", "spine3": "spine.001", "neck": "neck", "head": "face",
              "l_collar": "shoulder.L", "l_shoulder": "upper_arm.L", "l_elbow": "forearm.L", "r_collar": "shoulder.R",
              "r_shoulder": "upper_arm.R", "r_elbow": "forearm.R", "l_hip": "thigh.L", "l_knee": "shin.L",
              "l_ankle": "foot.L", "r_hip": "thigh.R", "r_knee": "shin.R", "r_ankle": "foot.R"}
    names = {k: f"b{i}" for i, k in enumerate(MIXAMO)}
    (root / "custom" / "joint_map.json").write_text(json.dumps({"joints": {c: names[s] for c, s in joints.items()}}))
    # AMASS-style: SMPL axis-angle (SMPL-H width), root turned from y up to z up.
    walk = uip_core.import_asf_amc(asf, "02.asf", amc_cut(amc, 480), "02_01.amc")
    q = walk.local_rotations_wxyz  # (N, 24, 4) w x y z
    rot = Rotation.from_quat(q.reshape(-1, 4)[:, [1, 2, 3, 0]])
    y_to_z = Rotation.from_euler("x", 90, degrees=True)
    aa = rot.as_rotvec().reshape(len(q), 24, 3)
    aa[:, 0] = (y_to_z * Rotation.from_quat(q[:, 0, [1, 2, 3, 0]])).as_rotvec()
    poses = np.concatenate([aa.reshape(len(q), 72), np.zeros((len(q), 84))], axis=1)
    trans = y_to_z.apply(walk.root_translation_m)
    (root / "amass" / "07").mkdir(parents=True)
    np.savez(root / "amass" / "07" / "07_walk_poses.npz", poses=poses, trans=trans, mocap_framerate=60.0,
             betas=np.zeros(16), gender="neutral")
    np.savez(root / "amass" / "07" / "shape.npz", betas=np.zeros(16))  # AMASS ships these beside the motions: no clip
    np.savez(root / "amass" / "07" / "07_broken_poses.npz", poses=poses)  # no trans, no rate: refused, saying why
    return root


def build(folder, out, *extra):
    return dataset.main(["--source", str(folder), "--out", str(out), "--workers", "1", "--shard-frames", "250", *extra])


def metas(out):
    return {s: json.loads((out / s / "meta.json").read_text()) for s in ("train", "test")}


def test_a_mixed_folder_builds_and_parts_merge_into_the_full_build(folder, tmp_path):
    build(folder, tmp_path / "full")
    split = json.loads((tmp_path / "full" / "split.json").read_text())
    full = metas(tmp_path / "full")
    clips = {c["name"]: c for m in full.values() for c in m["clips"]}
    skipped = {c["name"]: c["reason"] for m in full.values() for c in m["skipped"]}
    print("split", split["groups"], "\nclips", {n: c["skeleton"] for n, c in clips.items()}, "\nskipped", skipped)
    # Every motion imported, whatever its format or rig; the broken .npz refused with its reason.
    assert set(clips) == {f"my-captures/{p}" for p in ("blender/001_acted.bvh", "blender/000_genuine.bvh",
                                                       "mixamo/005_idle.bvh", "custom/rig/006_idle.bvh",
                                                       "cmu/02/02_01.amc", "amass/07/07_walk_poses.npz")}
    assert {c["skeleton"] for c in clips.values()} == {"Blender/Rigify rig", "Mixamo rig", "user joint map",
                                                        "CMU ASF/AMC (31 bones)", "SMPL parameters"}
    assert list(skipped) == ["my-captures/amass/07/07_broken_poses.npz"]
    assert "no trans" in skipped["my-captures/amass/07/07_broken_poses.npz"]
    # The proposed split is by subject (file name up to its first "_"), whole subjects on one side.
    assert split["by"] == "subject" and split["groups"]["test"] and split["groups"]["train"]
    assert full["test"]["clips"] and full["train"]["clips"]
    assert not set(split["groups"]["test"]) & set(split["groups"]["train"])
    for m in full.values():
        for c in m["clips"]:
            subject = c["name"].rsplit("/", 1)[1].split("_")[0]
            assert (subject in split["groups"][m["split"]]), (c["name"], split)
    assert sum(len(m["shards"]) for m in full.values()) >= 3  # several shards, so the merge has boundaries to get right
    # Two parts, as two machines would build them, merged.
    for k in ("1/2", "2/2"):
        build(folder, tmp_path / "parts", "--part", k, "--split", str(tmp_path / "full" / "split.json"))
    part_clips = [len(json.loads((tmp_path / "parts" / f"train-part-{k}-of-2" / "meta.json").read_text())["clips"])
                  for k in (1, 2)]
    assert min(part_clips) >= 1, part_clips
    build(folder, tmp_path / "parts", "--merge", "--split", str(tmp_path / "full" / "split.json"))
    merged = metas(tmp_path / "parts")
    for s in ("train", "test"):
        print(s, [x["sha256"][:12] for x in full[s]["shards"]])
        assert [x["sha256"] for x in merged[s]["shards"]] == [x["sha256"] for x in full[s]["shards"]]
        assert merged[s]["clips"] == full[s]["clips"] and merged[s]["skipped"] == full[s]["skipped"]
        assert merged[s]["builder"]["config_key"] == full[s]["builder"]["config_key"]
    # The merged split counts as built: the same full command finds it cached.
    build(folder, tmp_path / "parts", "--split", str(tmp_path / "full" / "split.json"))
    assert metas(tmp_path / "parts")["train"]["builder"]["wall_s"] == merged["train"]["builder"]["wall_s"]


def test_split_files_and_parts_are_checked(folder, tmp_path):
    f = tmp_path / "split.json"
    f.write_text(json.dumps({"train": ["**"], "test": ["cmu/**"]}))
    with pytest.raises(SystemExit, match="matches both train and test"):
        build(folder, tmp_path / "o", "--split", str(f))
    with pytest.raises(SystemExit, match="K/N"):
        build(folder, tmp_path / "o", "--part", "3/2")
    with pytest.raises(SystemExit, match="no .*part-K-of-N"):
        build(folder, tmp_path / "o", "--merge", "--split", str(f))
    assert dataset.pattern_regex("cmu/*").match("cmu/02_01.amc") and not dataset.pattern_regex("cmu/*").match("cmu/02/02_01.amc")
    assert dataset.pattern_regex("**/02_*").match("cmu/02/02_01.amc") and dataset.pattern_regex("**/02_*").match("02_01.amc")
