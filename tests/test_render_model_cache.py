"""Render-ready models kept between jobs (render/model_cache.py): rebuilt, they are the same
pyrender primitives as made from the file, and a job that takes them renders the same bytes
without parsing a model file."""
import numpy as np
import pytest

from bindelta import CATEGORIES
from bindelta.assets import lookup
from bindelta.assets.library import library_models
from bindelta.assets.loaders import list_models, load_model
from bindelta.render import model_cache
from bindelta.render.backend import import_pyrender
from bindelta.render.scene import model_meshes


def assert_same_meshes(made, rebuilt):
    """Every array (values and dtype) and material field of every primitive equal."""
    assert [len(m.primitives) for m in made] == [len(m.primitives) for m in rebuilt]
    pairs = [(p, q) for m, n in zip(made, rebuilt) for p, q in zip(m.primitives, n.primitives)]
    for p, q in pairs:
        for f in model_cache.PRIMITIVE_ARRAYS + model_cache.PRIMITIVE_ABSENT:
            a, b = getattr(p, f), getattr(q, f)
            assert (a is None) == (b is None), f
            if a is not None:
                assert a.dtype == b.dtype and np.array_equal(a, b), f
        assert p.mode == q.mode and type(p.material) is type(q.material)
        for f in model_cache.MATERIAL_FIELDS + model_cache.TEXTURE_FIELDS:
            a, b = getattr(p.material, f), getattr(q.material, f)
            if isinstance(a, np.ndarray):
                assert a.dtype == b.dtype and np.array_equal(a, b), f
            else:
                assert a == b, f
        assert p.is_transparent == q.is_transparent


def round_trip(scene, vertices, double_sided, tmp_path, name):
    pyrender = import_pyrender()
    made = model_meshes(scene, double_sided=double_sided)
    arrays = model_cache.pack(vertices, made, [False] * sum(len(m.primitives) for m in made))
    if arrays is None:
        return made, None
    model_cache.remember(name, arrays)  # through the file, as a later job reads it
    back = model_cache.recall(name)
    assert back is not None
    rebuilt, kept = model_cache.unpack(back, pyrender)
    np.testing.assert_array_equal(back["vertices"], vertices)
    return made, rebuilt


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BINDELTA_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache" / model_cache.KIND


def test_library_models_rebuild_into_the_same_primitives(library, tmp_path, cache):
    for category in CATEGORIES:
        for entry in library_models(library, category=category)[:2]:
            lm = load_model(entry.path, frame="pascal3d")
            verts = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
            made, rebuilt = round_trip(lm.scene, verts, False, tmp_path, f"{category}-{entry.id}")
            assert rebuilt is not None, f"{entry.id}: a library model should be kept"
            assert_same_meshes(made, rebuilt)


def test_real_cad_rebuilds_the_same_or_is_not_kept(reference_dir, tmp_path, cache):
    """Files made elsewhere, drawn from both sides: kept ones rebuild exactly; textured ones are
    not kept (None), and are loaded as before."""
    kept = skipped = 0
    folders = sorted(p for p in (reference_dir / "real_cad").iterdir() if p.is_dir())
    for folder in folders + [reference_dir / "shapenet_chair"]:
        for ref in list_models(folder)[:1]:
            lm = load_model(ref)
            verts = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
            made, rebuilt = round_trip(lm.scene, verts, True, tmp_path, folder.name)
            if rebuilt is None:
                assert any(p.material.baseColorTexture is not None or p.color_0 is not None
                           for m in made for p in m.primitives)
                skipped += 1
            else:
                assert_same_meshes(made, rebuilt)
                kept += 1
    assert kept and skipped  # the textured ShapeNet chair is one not kept


def test_unreadable_entry_is_ignored(tmp_path, cache):
    cache.mkdir(parents=True)
    (cache / "k.npz").write_bytes(b"not a zip")
    assert model_cache.recall("k") is None
    np.savez(cache / "k.npz", vertices=np.zeros((1, 3)))  # an .npz, not one of ours
    assert model_cache.recall("k") is None


def test_job_from_kept_models_parses_nothing_and_renders_the_same_bytes(library, tmp_path, monkeypatch):
    """Cache off (every model parsed to check and to render), a first job with the cache (fills
    it), and a job from it: the same shards; the last parses no model file at all."""
    from bindelta.render.job import RenderConfig, run_render_job

    parsed = []
    real = lookup.load_model
    monkeypatch.setattr(lookup, "load_model", lambda *a, **k: parsed.append(a[0]) or real(*a, **k))

    def job(out, cache, **kwargs):
        monkeypatch.setenv("BINDELTA_CACHE", cache)
        parsed.clear()
        run_render_job(RenderConfig(categories=["car"], n=6, out=out, size=32, library=str(library), variants=3,
                                    **kwargs), progress_bar=False)
        return {p.name: p.read_bytes() for p in sorted((out / "car").glob("*.tar"))}

    off = job(tmp_path / "off", "off")
    assert len(parsed) == 3
    assert job(tmp_path / "fill", str(tmp_path / "c")) == off
    assert len(list((tmp_path / "c" / model_cache.KIND).glob("*.npz"))) == 3
    assert job(tmp_path / "kept", str(tmp_path / "c")) == off and parsed == []
    assert job(tmp_path / "kept-textured", str(tmp_path / "c"), materials="textured") == \
        job(tmp_path / "off-textured", "off", materials="textured")
