"""The builder's cache key for the shared archives: a build is reused only while the
split reads the same archives (splits.json entries and archive sizes)."""
import json

from train import dataset as D


def test_an_archive_added_to_a_split_or_replaced_rebuilds_it(tmp_path, monkeypatch):
    mocap = tmp_path / "data" / "mocap"
    mocap.mkdir(parents=True)
    monkeypatch.setenv("UIP_SHARED", str(tmp_path))
    (mocap / "a.tar.xz").write_bytes(b"x" * 10)
    (mocap / "extra.tar.xz").write_bytes(b"y" * 20)
    splits = {"train": [{"archive": "a.tar.xz", "prefix": "a/"}], "test": [{"archive": "a.tar.xz", "prefix": "t/"}]}
    (mocap / "splits.json").write_text(json.dumps(splits))
    cfg, source = D.BuildConfig(), D.Source()
    key = lambda split: D.split_key(split, cfg, None, source)  # noqa: E731

    train0, test0 = key("train"), key("test")
    assert key("train") == train0, "the same archives: the build is reused"
    splits["train"].append({"archive": "extra.tar.xz", "prefix": "extra/"})
    (mocap / "splits.json").write_text(json.dumps(splits))
    train1 = key("train")
    assert train1 != train0, "an archive added to the split"
    assert key("test") == test0, "another split's entries do not touch this one's build"
    (mocap / "extra.tar.xz").write_bytes(b"y" * 21)
    assert key("train") != train1, "an archive replaced by one of another size"
