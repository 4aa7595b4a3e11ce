"""A capture glitch is reported by the build, not trained on unseen: a clip whose joints
jump (here ReActIdle's standing clip with its root moved 2 m for one frame) is listed in
the split's `suspect_clips` with its peak joint acceleration and the frame; the same clip
without the jump is not."""
import json
import tarfile

from train import dataset
from train.tests.test_dataset_folder import bvh_rewritten


def test_a_clip_whose_joints_jump_is_listed_as_suspect_and_the_clean_one_is_not(tmp_path, capsys):
    with tarfile.open(dataset.shared_dir() / "data" / "mocap" / "reactidle.tar.xz", mode="r:xz") as tar:
        idle = tar.extractfile("reactidle/acted/001_acted.bvh").read().decode()
    clean = bvh_rewritten(idle, {}, 1.0, 96)  # 4 s at 24 fps
    head, motion = clean.split("MOTION\n", 1)
    lines = motion.splitlines()
    jump = 2 + 60  # the 61st frame (after "Frames:" and "Frame Time:"), 2.5 s in
    values = lines[jump].split()
    values[0] = f"{float(values[0]) + 2.0:.9f}"  # the root's x position, m
    lines[jump] = " ".join(values)
    root = tmp_path / "captures"
    for rel, text in (("clean/001_idle.bvh", clean), ("glitch/002_idle.bvh", head + "MOTION\n" + "\n".join(lines) + "\n")):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"train": ["glitch/*"], "test": ["clean/*"]}))
    dataset.main(["--source", str(root), "--split", str(split), "--out", str(tmp_path / "out"), "--workers", "1"])
    meta = {s: json.loads((tmp_path / "out" / s / "meta.json").read_text()) for s in ("train", "test")}
    clip = {s: m["clips"][0] for s, m in meta.items()}
    print({s: (c["peak_joint_acc_mps2"], c["peak_joint_acc_frame"]) for s, c in clip.items()})
    assert meta["train"]["suspect_clips"] == ["captures/glitch/002_idle.bvh"]
    assert meta["test"]["suspect_clips"] == []
    assert clip["train"]["peak_joint_acc_mps2"] > dataset.NONPHYSICAL_JOINT_ACC_MPS2
    assert clip["test"]["peak_joint_acc_mps2"] < 0.1 * dataset.NONPHYSICAL_JOINT_ACC_MPS2  # standing still
    # The jump is where it was put, 2.5 s into the motion at the speed the train clip was
    # played at (the frames start where the motion does, after the calibration prefix).
    seconds = clip["train"]["peak_joint_acc_frame"] / dataset.FPS
    assert abs(seconds * clip["train"]["speed"] - 2.5) < 0.1, (seconds, clip["train"]["speed"])
    assert "002_idle.bvh: " in capsys.readouterr().out
