"""The model-check cache (assets/check_cache.py): a file checked before is not parsed again,
and anything its check depends on (its bytes, its MTL, its textures, the frame) makes it
checked again."""
import logging

import numpy as np
import pytest
import trimesh
from PIL import Image

from bindelta.assets import check_cache, lookup


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("BINDELTA_CACHE", str(folder))
    return folder / "checked-models"


@pytest.fixture
def loads(monkeypatch):
    """The files resolve_models loads (parses), in order."""
    seen = []
    real = lookup.load_model

    def counting(path, *args, **kwargs):
        seen.append(str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(lookup, "load_model", counting)
    return seen


def models_folder(tmp_path):
    """A textured OBJ (MTL + PNG) and a PLY box."""
    folder = tmp_path / "models"
    folder.mkdir()
    box = trimesh.creation.box(extents=(2.0, 1.0, 0.5))
    box.export(folder / "b.ply")
    lines = ["mtllib a.mtl", "usemtl paint"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices + [0.3, 0, 0]]
    lines += [f"vt {u:.3f} {v:.3f}" for u, v in np.random.default_rng(0).uniform(size=(len(box.vertices), 2))]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}" for i in f) for f in box.faces]
    (folder / "a.obj").write_text("\n".join(lines) + "\n")
    (folder / "a.mtl").write_text("newmtl paint\nKd 0.8 0.1 0.1\nmap_Kd wood.png\n")
    Image.fromarray(np.full((4, 4, 3), 120, np.uint8)).save(folder / "wood.png")
    return folder


def refs(folder, **kwargs):
    return lookup.resolve_models("car", str(folder), **kwargs)


def test_a_second_check_parses_nothing_and_gives_the_same_refs(tmp_path, cache, loads):
    folder = models_folder(tmp_path)
    first = refs(folder)
    assert sorted(loads) == sorted(str(folder / n) for n in ("a.obj", "b.ply"))
    assert len(list(cache.glob("*.json"))) == 2
    loads.clear()
    second = refs(folder)
    assert loads == [] and second == first  # to_object exactly (float64 through JSON), faces, frame
    assert [r.faces for r in second] == [12, 12]


def test_what_the_check_depends_on_makes_it_check_again(tmp_path, cache, loads, caplog):
    folder = models_folder(tmp_path)
    refs(folder)
    cases = [lambda: (folder / "a.mtl").write_text("newmtl paint\nKd 0.2 0.2 0.9\nmap_Kd wood.png\n"),
             lambda: Image.fromarray(np.full((4, 4, 3), 7, np.uint8)).save(folder / "wood.png"),
             lambda: (folder / "a.obj").write_text((folder / "a.obj").read_text() + "# edited\n")]
    for change in cases:
        change()
        loads.clear()
        refs(folder)
        assert loads == [str(folder / "a.obj")]  # the PLY beside it is still recalled
    loads.clear()
    refs(folder, frame="+y,+x")  # another frame: another check, another to_object
    assert sorted(loads) == sorted(str(folder / n) for n in ("a.obj", "b.ply"))
    # a texture gone: checked again, and its warning is said on every later (recalled) check too
    (folder / "wood.png").unlink()
    for expect_load in (True, False):
        loads.clear()
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="bindelta"):
            refs(folder)
        assert (loads == [str(folder / "a.obj")]) == expect_load
        assert any("texture wood.png not found" in r.getMessage() for r in caplog.records)


def test_a_bad_file_is_never_remembered(tmp_path, cache, loads, caplog):
    folder = models_folder(tmp_path)
    (folder / "c.off").write_text("OFF\n3 1 0\n0 0 0\n0 0 0\n0 0 0\n3 0 1 2\n")  # a point: degenerate
    for _ in range(2):
        loads.clear()
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="bindelta"):
            assert len(refs(folder)) == 2
        assert str(folder / "c.off") in loads
        assert any("skipped model" in r.getMessage() and "degenerate" in r.getMessage() for r in caplog.records)
    assert len(list(cache.glob("*.json"))) == 2


def test_off_corrupt_or_unwritable_cache_still_checks(tmp_path, monkeypatch, loads):
    folder = models_folder(tmp_path)
    monkeypatch.setenv("BINDELTA_CACHE", "off")
    assert check_cache.cache_dir() is None
    expected = refs(folder)
    refs(folder)
    assert len(loads) == 4
    # an entry that is not what the cache writes is ignored and written again
    monkeypatch.setenv("BINDELTA_CACHE", str(tmp_path / "c"))
    refs(folder)
    for entry in (tmp_path / "c" / "checked-models").glob("*.json"):
        entry.write_text("{not json")
    loads.clear()
    assert refs(folder) == expected and len(loads) == 2
    loads.clear()
    assert refs(folder) == expected and loads == []
    # a cache folder that cannot be made: every check loads, nothing fails
    (tmp_path / "blocked").write_text("a file where the cache folder would go")
    monkeypatch.setenv("BINDELTA_CACHE", str(tmp_path / "blocked"))
    loads.clear()
    assert refs(folder) == expected and len(loads) == 2


def test_a_gltf_is_checked_again_when_its_buffer_file_changes(tmp_path, cache, loads):
    """A .gltf keeps its vertices in a .bin beside it: the .bin's bytes are part of the key."""
    from trimesh.exchange.gltf import export_gltf

    folder = tmp_path / "g"
    folder.mkdir()
    small, large = (trimesh.Scene(trimesh.creation.box(extents=e)) for e in ((1.0, 2.0, 0.5), (3.0, 1.0, 0.5)))
    files = export_gltf(small)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    assert [n for n in files if n.endswith(".bin")], "the buffer is a file of its own"
    first = refs(folder)
    loads.clear()
    assert refs(folder) == first and loads == []
    for name, data in export_gltf(large).items():  # the same layout, other vertices: only the .bin changes
        if name.endswith(".bin"):
            (folder / name).write_bytes(data)
    again = refs(folder)
    assert len(loads) == 1 and again[0].to_object != first[0].to_object
