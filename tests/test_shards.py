"""shards.py: the format render/ writes and data/ reads: members by offset, checksums, the writer."""
import io
import json
import subprocess
import sys
import tarfile

import pytest

from bindelta import shards as sh


def samples(n, start=0):
    return [(sh.sample_key("car", i), {"jpg": bytes([i % 256]) * (100 + i), "json": json.dumps({"i": i}).encode()})
            for i in range(start, start + n)]


def test_pack_is_a_plain_tar_with_offsets_and_checksums():
    data, members = sh.pack_shard(samples(3))
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        names = [m.name for m in tar.getmembers()]
        assert names == [m[0] for m in members] == ["car_00000000.jpg", "car_00000000.json", "car_00000001.jpg",
                                                    "car_00000001.json", "car_00000002.jpg", "car_00000002.json"]
        for name, offset, size, check in members:
            payload = tar.extractfile(name).read()
            assert data[offset:offset + size] == payload and sh.digest16(payload) == check
    assert sh.pack_shard(samples(3)) == (data, members)  # the same samples give the same bytes


def test_writer_packs_shards_records_checksums_and_reads_back(tmp_path):
    folder = tmp_path / "car"
    folder.mkdir()
    (folder / "shard-000009.tar.tmp").write_bytes(b"half a shard of a killed run")
    manifest = sh.Manifest(generation={"shard_size": 4})
    with sh.ShardWriter(folder, manifest) as w:
        assert not list(folder.glob("*.tmp"))  # stale temporary files go when the writer takes the folder
        for key, files in samples(10):
            w.write(key, files)
    m = sh.read_manifest(folder)
    assert m.n == 10 and [s.count for s in m.shards] == [4, 4, 2]
    assert [s.first for s in m.shards] == [0, 4, 8]
    assert all(sh.shard_is_intact(folder, s) for s in m.shards)
    assert sh.read_member(folder, m.shards[2], "car_00000009.json") == b'{"i": 9}'
    assert sh.verify_folder(folder) == [] and sh.categories_present(tmp_path) == ["car"]


def test_verify_names_the_damaged_member(tmp_path):
    folder = tmp_path / "car"
    folder.mkdir()
    with sh.ShardWriter(folder, sh.Manifest(generation={"shard_size": 10})) as w:
        for key, files in samples(3):
            w.write(key, files)
    entry = sh.read_manifest(folder).shards[0]
    name, offset, size, _ = entry.members[2]
    path = folder / entry.file
    b = bytearray(path.read_bytes())
    b[offset + 5] ^= 1  # one bit, same size
    path.write_bytes(bytes(b))
    assert not sh.shard_is_intact(folder, entry)
    assert sh.bad_members(folder, entry) == [name] == ["car_00000001.jpg"]
    (problem,) = sh.verify_folder(folder)
    assert "shard-000000.tar" in problem and name in problem


def test_writer_holds_the_folder_lock_and_lists_what_reached_the_disk_on_an_error(tmp_path):
    folder = tmp_path / "car"
    manifest = sh.Manifest(generation={"shard_size": 2})
    probe = ("import sys\nfrom bindelta.errors import FolderLock, LockError\ntry:\n"
             f"    FolderLock({str(folder)!r}).__enter__()\nexcept LockError:\n    sys.exit(3)\n")
    with pytest.raises(RuntimeError, match="boom"):
        with sh.ShardWriter(folder, manifest):
            assert subprocess.run([sys.executable, "-c", probe]).returncode == 3  # a second writer is refused
            raise RuntimeError("boom")
    assert subprocess.run([sys.executable, "-c", probe]).returncode == 0  # and let in once the writer is gone
    assert sh.read_manifest(folder).shards == []  # the manifest is written even then


@pytest.mark.parametrize("text,match", [("{]", "unreadable manifest"), ("{}", "not a bindelta manifest"),
                                        ('{"shards": 3, "generation": {}}', "not a bindelta manifest")])
def test_bad_manifests_are_one_line(tmp_path, text, match):
    (tmp_path / "manifest.json").write_text(text)
    with pytest.raises(sh.ShardError, match=match) as info:
        sh.read_manifest(tmp_path)
    assert "\n" not in str(info.value)


LABEL = {"key": "car_00000000", "category": "car", "model_id": "car_000", "azimuth": 30.0, "elevation": 10.0,
         "theta": 0.0, "distance": 2.5, "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "axis_angle": [0, 0, 0],
         "size": [64, 64], "crop": [0, 0, 64, 64], "background": None}


def test_label_round_trips_to_the_same_bytes_and_keeps_null_apart_from_absent():
    label = sh.Label.from_json(LABEL)
    assert label.background is None and label.index is sh.ABSENT and label.materials is sh.ABSENT
    assert label.to_json() == LABEL  # null kept as null; fields it never had stay out
    assert label.encode() == (json.dumps(LABEL, sort_keys=True) + "\n").encode()
    assert sh.Label.decode(label.encode()) == label


@pytest.mark.parametrize("edit,words", [
    (lambda d: d.update(colour="red"), "unknown field(s) colour"),
    (lambda d: d.pop("rotation"), "missing field(s) rotation"),
    (lambda d: (d.pop("crop"), d.update(hue=1, tint=2)), "unknown field(s) hue, tint; missing field(s) crop"),
])
def test_label_and_manifest_refuse_unknown_or_missing_fields_in_one_line(edit, words):
    d = json.loads(json.dumps(LABEL))
    edit(d)
    with pytest.raises(sh.ShardError, match=words.replace("(", r"\(").replace(")", r"\)")) as info:
        sh.Label.from_json(d, "car_00000000.json")
    assert "\n" not in str(info.value) and str(info.value).startswith("car_00000000.json: ")
    with pytest.raises(sh.ShardError, match=r"unknown field\(s\) extra"):
        sh.Manifest.from_json({"generation": {}, "shards": [], "extra": 1})
    with pytest.raises(sh.ShardError, match=r"missing field\(s\) generation"):
        sh.Manifest.from_json({"shards": []})


def test_the_manifest_file_is_a_manifest_of_typed_entries_and_reads_back_equal(tmp_path):
    folder = tmp_path / "car"
    manifest = sh.Manifest(generation={"shard_size": 2, "format_version": sh.FORMAT_VERSION, "image_format": "jpg"},
                           category="car", models={"m": sh.ModelEntry(split="test", path=None, to_object=None)})
    label = sh.Label.from_json(LABEL)
    with sh.ShardWriter(folder, manifest) as w:
        for i in range(3):
            lab = sh.Label.from_json({**LABEL, "key": sh.sample_key("car", i)})
            w.write(lab.key, {"jpg": b"x" * i, "json": lab.encode()})
    back = sh.read_manifest(folder)
    assert back == manifest and back.version == sh.FORMAT_VERSION and back.count == back.n == 3
    assert isinstance(back.shards[0], sh.ShardEntry) and back.splits() == {"m": "test"}
    raw = json.loads((folder / sh.MANIFEST).read_text())
    assert raw["models"] == {"m": {"split": "test", "path": None, "to_object": None}}  # no frame or faces written
    samples = list(sh.iter_samples(folder, back))
    assert [lab.key for _, _, lab in samples] == ["car_00000000", "car_00000001", "car_00000002"]
    assert samples[0][2] == label and {"car_00000001.jpg", "car_00000001.json"} <= set(samples[1][1])
    assert samples[2][0] == back.shards[1]  # (shard, its members, label): shard 1 holds sample 2
