"""`bindelta render`: labels that project onto the masks, determinism, resume after kill -9,
workers and Ray giving the same bytes, bad input in one line."""
import io
import json
import logging
import os
import signal
import subprocess
import sys
import tarfile
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from bindelta import CATEGORIES
from bindelta import geometry as g
from bindelta.assets.loaders import load_model
from bindelta.assets.lookup import ModelsError
from bindelta.render.job import RenderConfig, RenderJobError, run_render_job
from bindelta.shards import read_manifest, read_member
from cli_runner import run_cli

BINDELTA = str(Path(sys.executable).parent / "bindelta")


def job(out, library, **kw):
    kw.setdefault("categories", ["car"])
    kw.setdefault("n", 12)
    kw.setdefault("size", 64)
    kw.setdefault("shard_size", 5)
    return run_render_job(RenderConfig(out=Path(out), library=str(library), **kw), progress_bar=False)


def samples(folder):
    """{key: {ext: bytes}} of every shard in a category folder (read by tarfile, not the index)."""
    out = {}
    for tar_path in sorted(Path(folder).glob("shard-*.tar")):
        with tarfile.open(tar_path) as tar:
            for m in tar.getmembers():
                key, ext = m.name.split(".", 1)
                out.setdefault(key, {})[ext] = tar.extractfile(m).read()
    return out


def tree_bytes(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).glob("shard-*.tar"))}


def object_mesh(manifest, model_id):
    """The mesh of a manifest's model, read from its file and moved by its to_object."""
    entry = manifest.models[model_id]
    raw = trimesh.load(entry.path.split("#")[0], force="mesh", process=False)
    T = np.asarray(entry.to_object)
    return raw.vertices @ T[:3, :3].T + T[:3, 3], np.asarray(raw.faces)


def silhouette(uv, faces, shape, scale=4):
    """Our own rasterisation of the projected triangles: a pixel is in when any of its
    scale x scale sub-pixels is (GL takes a pixel when its centre is inside, so the GL
    mask must lie inside this). ``uv`` in OpenCV pixels (centres at integers); PIL's
    polygon coordinates are pixel edges."""
    from PIL import ImageDraw

    h, w = shape
    im = Image.new("L", (w * scale, h * scale), 0)
    draw = ImageDraw.Draw(im)
    for tri in (uv[faces] + 0.5) * scale:
        draw.polygon([tuple(p) for p in tri], fill=1)
    return np.asarray(im).reshape(h, scale, w, scale).any(axis=(1, 3))


def erode(m):
    out = m.copy()
    out[1:] &= m[:-1]; out[:-1] &= m[1:]; out[:, 1:] &= m[:, :-1]; out[:, :-1] &= m[:, 1:]
    return out


def check_projection(folder, max_outside=0.002, max_beyond=0.05):
    """Project each sample's mesh with its label's K, R_cv, t_cv: the silhouette must be the saved mask.

    Both ways: the mask lies inside the projected silhouette (any-coverage, so exactly
    up to rounding), and the silhouette shrunk by two pixels lies inside the mask (thin
    parts such as spokes, which the GL rasteriser may skip, vanish then). The same check
    with the projection moved by one pixel must fail: the test can tell.
    """
    manifest = read_manifest(folder)
    meshes = {}
    n, shifted = 0, []
    for key, files in samples(folder).items():
        label = json.loads(files["json"])
        mask = np.asarray(Image.open(io.BytesIO(files["mask.png"]))) > 127
        V, F = meshes.setdefault(label["model_id"], object_mesh(manifest, label["model_id"]))
        K, R, t = (np.asarray(label[k]) for k in ("K", "R_cv", "t_cv"))
        cam = V @ R.T + t
        assert np.all(cam[:, 2] > 0)
        uv = cam @ K.T
        uv = uv[:, :2] / uv[:, 2:]
        ours = silhouette(uv, F, mask.shape)
        outside = (mask & ~ours).sum() / mask.sum()
        beyond = (erode(erode(ours)) & ~mask).sum() / mask.sum()
        assert mask.sum() > 20 and outside <= max_outside and beyond <= max_beyond, (key, outside, beyond)
        shifted.append((mask & ~silhouette(uv + [1.0, 1.0], F, mask.shape)).sum() / mask.sum())
        # the label's rotation is the Pascal3D+ R of its angles
        np.testing.assert_allclose(label["rotation"], g.viewpoint_to_rotation(label["azimuth"], label["elevation"],
                                                                              label["theta"]), atol=1e-5)
        np.testing.assert_allclose(g.so3_exp(np.asarray(label["axis_angle"])), label["rotation"], atol=1e-5)
        n += 1
    assert np.mean(shifted) > 3 * max_outside, np.mean(shifted)
    return n


def test_labels_project_onto_masks_for_every_category(library, tmp_path):
    job(tmp_path, library, categories=list(CATEGORIES), n=10, save_masks=True, size=96)
    for cat in CATEGORIES:
        # a bicycle is all thin tubes and tyres, which the any-coverage silhouette widens
        # (the mask still lies inside the projection, the strict half of the test)
        assert check_projection(tmp_path / cat, max_beyond=0.12 if cat == "bicycle" else 0.05) == 10


def test_reference_shapenet_chair_labels_project(reference_dir, library, tmp_path):
    job(tmp_path, library, categories=["chair"], n=8, save_masks=True,
        models=str(reference_dir / "shapenet_chair" / "model.obj"), frame="shapenet")
    m = read_manifest(tmp_path / "chair")
    (entry,) = m.models.values()
    assert entry.frame == "shapenet" and np.asarray(entry.to_object).shape == (4, 4)
    assert check_projection(tmp_path / "chair") == 8


def test_label_fields_and_random_access(library, tmp_path):
    job(tmp_path, library, n=7, save_masks=True)
    m = read_manifest(tmp_path / "car")
    assert m.n == 7 and [s.count for s in m.shards] == [5, 2]
    assert set(m.models) and all(v.split in ("train", "test") for v in m.models.values())
    s = m.shards[1]
    label = json.loads(read_member(tmp_path / "car", s, "car_00000006.json"))
    for field in ("category", "model_id", "azimuth", "elevation", "theta", "distance", "rotation", "axis_angle",
                  "K", "R_cv", "t_cv", "crop", "size", "lights", "background", "seed"):
        assert field in label
    assert label["size"] == [64, 64] and 0 <= label["azimuth"] < 360
    img = Image.open(io.BytesIO(read_member(tmp_path / "car", s, "car_00000006.jpg")))
    assert img.size == (64, 64)


def test_same_command_gives_identical_bytes(library, tmp_path):
    job(tmp_path / "a", library, n=12)
    job(tmp_path / "b", library, n=12)
    assert tree_bytes(tmp_path / "a" / "car") == tree_bytes(tmp_path / "b" / "car")
    job(tmp_path / "c", library, n=12, seed=1)
    assert tree_bytes(tmp_path / "c" / "car") != tree_bytes(tmp_path / "a" / "car")


def test_extend_and_workers_give_the_same_samples(library, tmp_path):
    job(tmp_path / "ref", library, n=23)
    job(tmp_path / "ext", library, n=8)
    job(tmp_path / "ext", library, n=23)  # extends: shard 1 grows from 3 to 5, shards 2-4 are new
    assert tree_bytes(tmp_path / "ext" / "car") == tree_bytes(tmp_path / "ref" / "car")
    job(tmp_path / "w2", library, n=23, workers=2)
    assert tree_bytes(tmp_path / "w2" / "car") == tree_bytes(tmp_path / "ref" / "car")
    job(tmp_path / "ref", library, n=10)  # asking for fewer keeps what is there
    assert read_manifest(tmp_path / "ref" / "car").n == 23


def test_kill_minus_9_then_resume_finishes_only_what_is_missing(library, tmp_path):
    env = dict(os.environ, BINDELTA_LIBRARY=str(library))
    args = [BINDELTA, "render", "--category", "car", "--n", "60", "--size", "64", "--shard-size", "4",
            "--out", str(tmp_path / "k")]
    proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((tmp_path / "k" / "car").glob("shard-*.tar"))) < 3:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_manifest(tmp_path / "k" / "car")
    assert before is not None and 0 < before.n < 60
    out = subprocess.run(args, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "resuming" in out.stderr
    assert not list((tmp_path / "k" / "car").glob("*.tmp"))
    keys = samples(tmp_path / "k" / "car")
    assert sorted(keys) == [f"car_{i:08d}" for i in range(60)]
    job(tmp_path / "ref", library, n=60, shard_size=4)
    assert tree_bytes(tmp_path / "k" / "car") == tree_bytes(tmp_path / "ref" / "car")


def test_ray_local_cluster_gives_the_same_bytes(library, tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional extra bindelta[ray]")
    job(tmp_path / "ray", library, n=10, ray_address="local")
    job(tmp_path / "ref", library, n=10)
    assert tree_bytes(tmp_path / "ray" / "car") == tree_bytes(tmp_path / "ref" / "car")


def test_symmetric_models_are_labelled_at_the_equivalent_azimuth_nearest_zero(library, tmp_path):
    """--symmetric-labels canonical (the default): a bottle's label azimuth is 0 and a dining
    table's the view its shape shows the same nearest 0 (half and quarter turns, revolution);
    the image is the drawn one, byte for byte, the rotation the drawn one turned by a symmetry
    of the model, and a car's samples are untouched. A folder rendered the other way is refused."""
    from bindelta.assets.categories import symmetry_order
    from bindelta.assets.library import library_models

    cats = ["bottle", "diningtable", "car"]
    job(tmp_path / "canon", library, categories=cats, n=10)
    job(tmp_path / "drawn", library, categories=cats, n=10, symmetric_labels="drawn")
    params = {m.id: m.params for m in library_models(library)}
    assert tree_bytes(tmp_path / "canon" / "car") == tree_bytes(tmp_path / "drawn" / "car")
    orders = set()
    for cat in ("bottle", "diningtable"):
        canon, drawn = samples(tmp_path / "canon" / cat), samples(tmp_path / "drawn" / cat)
        for key, files in canon.items():
            assert files["jpg"] == drawn[key]["jpg"]
            lc, ld = json.loads(files["json"]), json.loads(drawn[key]["json"])
            n = symmetry_order(cat, params[lc["model_id"]])
            orders.add(n)
            assert lc["symmetry"] == n and "symmetry" not in ld and lc["azimuth_drawn"] == ld["azimuth"]
            assert lc["azimuth"] == pytest.approx(g.canonical_azimuth(ld["azimuth"], n), abs=1e-5)
            signed = (lc["azimuth"] + 180.0) % 360.0 - 180.0
            assert signed == 0.0 if n == 0 else -180.0 / n - 1e-6 <= signed < 180.0 / n + 1e-6
            turn = np.asarray(ld["rotation"]).T @ np.asarray(lc["rotation"])  # R_drawn^T R_label: about z
            k = np.degrees(np.arctan2(turn[1, 0], turn[0, 0])) / (360.0 / max(n, 1))
            np.testing.assert_allclose(turn[2], [0, 0, 1], atol=1e-5)
            assert n == 0 or abs(k - round(k)) < 1e-4, (key, n, k)
            for field in ("elevation", "theta", "tight_box", "K", "crop"):
                assert lc[field] == ld[field]
    assert orders == {0, 2, 4}, orders  # revolution (bottles, a pedestal table), half and quarter turns
    assert read_manifest(tmp_path / "canon" / "bottle").generation["label_symmetry"] == {
        m: 0 for m in read_manifest(tmp_path / "canon" / "bottle").model_order}
    assert "label_symmetry" not in read_manifest(tmp_path / "canon" / "car").generation
    with pytest.raises(RenderJobError, match="rendered with other settings .*label_symmetry"):
        job(tmp_path / "drawn", library, categories=["bottle"], n=12)


def test_other_settings_in_the_same_folder_are_refused(library, tmp_path):
    job(tmp_path, library, n=5)
    with pytest.raises(RenderJobError, match="rendered with other settings .*size"):
        job(tmp_path, library, n=5, size=32)


@pytest.mark.parametrize("kw,match", [
    ({"categories": ["horse"]}, "unknown category 'horse'; valid: aeroplane"),
    ({"n": 0}, "--n must be positive"),
    ({"viewpoints": "random"}, "unknown --viewpoints"),
    ({"symmetric_labels": "nearest"}, "unknown --symmetric-labels 'nearest'; use canonical or drawn"),
    ({"viewpoints": "kde"}, "needs --pascal3d"),
    ({"backgrounds": "/nonexistent"}, "no such folder"),
])
def test_bad_input_is_one_line(library, tmp_path, kw, match):
    from bindelta.errors import BindeltaError

    with pytest.raises(BindeltaError, match=match) as info:
        job(tmp_path, library, **kw)
    assert "\n" not in str(info.value)


def test_bad_models_and_backgrounds_are_skipped_by_name(library, tmp_path, reference_dir, caplog):
    models = tmp_path / "models"
    models.mkdir()
    trimesh.creation.box().export(models / "good.obj")
    (models / "broken.glb").write_bytes(b"not a mesh")
    (models / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    bg = tmp_path / "bg"
    bg.mkdir()
    for p in sorted((reference_dir / "backgrounds").glob("*.jpg"))[:3]:
        (bg / p.name).write_bytes(p.read_bytes())
    (bg / "zz_broken.jpg").write_bytes(b"\xff\xd8 broken")
    with caplog.at_level(logging.WARNING, logger="bindelta"):
        run_render_job(RenderConfig(categories=["car"], n=30, out=tmp_path / "out", size=48, shard_size=30,
                                    models=str(models), backgrounds=str(bg)), progress_bar=False)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("broken.glb" in w for w in warnings) and any("flat.obj" in w and "degenerate" in w for w in warnings)
    m = read_manifest(tmp_path / "out" / "car")
    assert list(m.models) == ["good"] and m.n == 30
    kinds = {json.loads(f["json"])["background"]["kind"] for f in samples(tmp_path / "out" / "car").values()}
    assert kinds <= {"photo", "grey"} and "photo" in kinds
    (models / "good.obj").unlink()
    with pytest.raises(ModelsError, match="no usable car model"):
        run_render_job(RenderConfig(categories=["car"], n=3, out=tmp_path / "out2", models=str(models)),
                       progress_bar=False)


def test_unreadable_background_is_named_once(tmp_path, reference_dir, caplog):
    from bindelta.render.backgrounds import PhotoBackgrounds

    good = reference_dir / "backgrounds" / sorted(os.listdir(reference_dir / "backgrounds"))[0]
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"nope")
    pb = PhotoBackgrounds([bad, good])
    with caplog.at_level(logging.WARNING, logger="bindelta"):
        for _ in range(3):
            img, info = pb.window(0.0, (0.5, 0.5, 0.5), (32, 24))
            assert np.asarray(img).shape == (24, 32, 3) and info["file"] == str(good)
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 1 and "bad.jpg" in said[0]


def test_procedural_window_is_one_resample_of_the_two_step_window():
    """A procedural background's window, resampled once from its small pattern, is the
    window of the pattern enlarged to ``side`` and then shrunk (the way of before issue 28)
    to within rounding: the same picture, the same window named in the label."""
    from PIL import Image

    from bindelta.render.backgrounds import ProceduralBackgrounds, window_box

    bank = ProceduralBackgrounds(seed=3, category_index=6, side=448, patterns=4)
    rng = np.random.default_rng(0)
    gaps = []
    for _ in range(40):
        choice, window = float(rng.uniform()), tuple(rng.uniform(size=3))
        image, info = bank.window(choice, window, (224, 224))
        pattern = bank._load(int(choice * 4))
        x0, y0, x1, y1 = window_box(448, 448, (224, 224), window)
        enlarged = np.asarray(pattern.resize((448, 448), Image.BILINEAR))
        before = np.asarray(Image.fromarray(enlarged[y0:y1, x0:x1]).resize((224, 224), Image.BILINEAR))
        assert info == {"kind": "procedural", "pattern": f"procedural-{int(choice * 4):02d}", "window": [x0, y0, x1, y1]}
        assert np.asarray(image).shape == (224, 224, 3)
        gaps.append(np.abs(np.asarray(image, float) - before).mean())
    # measured 0.5 grey levels on average; a window off by a pixel or a flipped axis is > 3
    assert max(gaps) < 1.5, max(gaps)


def test_missing_osmesa_names_the_install_command(monkeypatch):
    import ctypes.util

    from bindelta.render.backend import backend_library_problem

    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    assert "apt-get install -y libosmesa6" in backend_library_problem("osmesa")


def test_cli_render_progress_preview_and_no_torch(library, tmp_path):
    env = dict(os.environ, BINDELTA_LIBRARY=str(library))
    code = (
        "import sys, runpy; sys.argv = ['bindelta', 'render', '--category', 'bottle', '--n', '6', '--size', '48', "
        f"'--out', {str(tmp_path / 'd')!r}, '--preview', {str(tmp_path / 'p.png')!r}]\n"
        "from bindelta import cli\n"
        "try:\n    cli.main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
        "assert 'torch' not in sys.modules, 'bindelta render imported torch'\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "img/s" in out.stderr  # the progress bar
    assert (tmp_path / "p.png").is_file() and "bottle: 6 samples" in out.stdout


def test_models_folder_of_categories(library, tmp_path):
    """A Pascal3D+-style CAD/ folder: --category car takes CAD/car/, --category all each category's part."""
    cad = tmp_path / "CAD"
    (cad / "car").mkdir(parents=True)
    trimesh.creation.box(extents=(0.8, 2.0, 0.6)).export(cad / "car" / "01.off")
    trimesh.creation.box(extents=(0.9, 2.2, 0.7)).export(cad / "car" / "02.off")
    (cad / "bottle").mkdir()
    trimesh.creation.cylinder(radius=0.2, height=1.0).export(cad / "bottle" / "01.off")
    m = job(tmp_path / "one", library, models=str(cad), n=4)["car"]
    assert sorted(m.models) == ["01", "02"] and all(v.frame == "pascal3d" for v in m.models.values())
    ms = job(tmp_path / "two", library, models=str(cad), categories=["car", "bottle"], n=2)
    assert list(ms["bottle"].models) == ["01"]
    with pytest.raises(ModelsError, match="no models for chair"):
        job(tmp_path / "three", library, models=str(cad), categories=["car", "chair"], n=2)
    from bindelta.assets.lookup import CHECKED

    assert not CHECKED  # the cars loaded to check them are not kept after chair's planning failed


def test_workers_started_before_planning_end_with_its_error(library, tmp_path):
    """--workers 2 starts its processes before the job is planned (render/workers.py
    ProcessPool): a category that cannot be planned is still one line, and no worker is left."""
    import multiprocessing as mp

    cad = tmp_path / "CAD"
    (cad / "car").mkdir(parents=True)
    trimesh.creation.box(extents=(0.8, 2.0, 0.6)).export(cad / "car" / "01.off")
    with pytest.raises(ModelsError, match="no models for chair") as info:
        job(tmp_path / "w", library, models=str(cad), categories=["car", "chair"], n=6, workers=2)
    assert "\n" not in str(info.value)
    assert mp.active_children() == []
    assert not list((tmp_path / "w").rglob("shard-*.tar"))
    m = job(tmp_path / "w", library, models=str(cad), n=6, workers=2)["car"]  # and the same folder then renders
    assert m.n == 6


def test_box_crops_random_materials_and_library_variants(library, tmp_path):
    """--crop box: the crop is the object's tight box, with the same viewpoints as the truncated
    set; --materials random: each sample's part colours, recorded in its label, deterministic;
    --variants N: only the library's first N models of the category."""
    truncated = job(tmp_path / "t", library, n=6, shard_size=6)["car"]
    boxed = job(tmp_path / "b", library, n=6, shard_size=6, crop="box")["car"]
    assert boxed.generation["crop"] == "box" and "crop" not in truncated.generation
    for (kt, ft), (kb, fb) in zip(samples(tmp_path / "t" / "car").items(), samples(tmp_path / "b" / "car").items()):
        lt, lb = json.loads(ft["json"]), json.loads(fb["json"])
        assert lt["azimuth"] == lb["azimuth"] and lb["crop"] == lb["tight_box"] and lt["crop"] != lt["tight_box"]
    job(tmp_path / "m", library, n=6, shard_size=6, materials="random")
    job(tmp_path / "m2", library, n=6, shard_size=6, materials="random")
    assert tree_bytes(tmp_path / "m" / "car") == tree_bytes(tmp_path / "m2" / "car")
    colours = [json.loads(f["json"])["materials"] for f in samples(tmp_path / "m" / "car").values()]
    assert len({json.dumps(c) for c in colours}) == 6 and all(0 <= v <= 1 for c in colours for rgb in c for v in rgb)
    assert tree_bytes(tmp_path / "m" / "car") != tree_bytes(tmp_path / "t" / "car")
    few = job(tmp_path / "v", library, n=6, shard_size=6, variants=3)["car"]
    assert sorted(few.models) == ["car_000", "car_001", "car_002"]


def test_textured_materials(library, tmp_path):
    """--materials textured: the colours of --materials random (the same draws), then about half
    the parts one of the procedural textures, recorded per part in the label; deterministic; the
    images differ from the flat-coloured ones."""
    from bindelta.render.textures import KINDS, box_uv, make_texture, random_textures

    job(tmp_path / "r", library, n=12, shard_size=12, materials="random")
    job(tmp_path / "x", library, n=12, shard_size=12, materials="textured")
    job(tmp_path / "x2", library, n=12, shard_size=12, materials="textured")
    assert tree_bytes(tmp_path / "x" / "car") == tree_bytes(tmp_path / "x2" / "car")
    flat, textured = samples(tmp_path / "r" / "car"), samples(tmp_path / "x" / "car")
    from bindelta.render.recipe import MARKER_FINISHES

    models = read_manifest(tmp_path / "x" / "car").models
    names = {mid: [g.visual.material.name for g in load_model(e.path).scene.geometry.values()]
             for mid, e in models.items()}
    kinds = []
    for (kr, fr), (kx, fx) in zip(flat.items(), textured.items()):
        lr, lx = json.loads(fr["json"]), json.loads(fx["json"])
        assert lr["materials"] == lx["materials"] and len(lx["textures"]) == len(lx["materials"])
        # (marker finishes take no texture: test_random_materials_keep_the_marker_finishes)
        kinds += [t for t, n in zip(lx["textures"], names[lx["model_id"]]) if n not in MARKER_FINISHES]
    used = [k for k in kinds if k is not None]
    assert 0.25 < len(used) / len(kinds) < 0.75 and set(used) <= set(KINDS[:-1])  # no photos given: no photo kind
    assert tree_bytes(tmp_path / "x" / "car") != tree_bytes(tmp_path / "r" / "car")
    # the parts: deterministic plans and textures of the right shape
    assert random_textures(5, 8, False) == random_textures(5, 8, False)
    for kind in KINDS[:-1]:
        tex = make_texture(np.random.default_rng(0), kind, (0.6, 0.4, 0.2))
        assert tex.shape == (64, 64, 3) and tex.dtype == np.uint8 and tex.std() > 5, kind
    with pytest.raises(ValueError, match="backgrounds"):
        make_texture(np.random.default_rng(0), "photo", (0.5, 0.5, 0.5))
    # with --backgrounds, a window of a photo is one of the kinds
    photos = tmp_path / "photos"
    photos.mkdir()
    for k in range(2):
        Image.fromarray(np.random.default_rng(k).integers(0, 255, (80, 120, 3), dtype=np.uint8)).save(
            photos / f"p{k}.jpg")
    job(tmp_path / "xp", library, n=12, shard_size=12, materials="textured", backgrounds=str(photos))
    assert "photo" in {k for f in samples(tmp_path / "xp" / "car").values() for k in json.loads(f["json"])["textures"]}
    with pytest.raises(RenderJobError, match="unknown --materials 'shiny'; use as-is, random, textured"):
        job(tmp_path / "bad", library, n=2, materials="shiny")
    assert not (tmp_path / "bad" / "car").exists()
    uv = box_uv(np.array([[0.1, 0.2, 0.3], [0.1, 0.2, 0.3], [0.1, 0.2, 0.3]]), np.eye(3))
    assert np.allclose(uv, [[0.4, 0.6], [0.2, 0.6], [0.2, 0.4]])  # across x: (y, z); y: (x, z); z: (x, y); x2/unit


def test_one_folder_a_model_with_frame_files(library, tmp_path):
    """ROOT/{category}_NAME/ folders (the layout of ../shared/reference/real_cad): --category all
    takes the categories the folder holds, each model's id is its folder's name, and each
    model is read in the frame its source.txt states."""
    root = tmp_path / "mine"
    for name, extents, frame in (("car_long", (0.8, 0.6, 2.0), "up=+Y front=+Z"),
                                 ("car_short", (0.9, 0.7, 1.6), "up=+Y front=+Z"),
                                 ("bottle_round", (0.3, 1.0, 0.3), "up=+Y front=none")):
        (root / name).mkdir(parents=True)
        trimesh.creation.box(extents=extents).export(root / name / "mesh.obj")
        (root / name / "source.txt").write_text(f"made for a test\nframe: {frame}\n")
    from bindelta.assets.lookup import models_by_category

    assert models_by_category(root) == ["bottle", "car"]
    ms = job(tmp_path / "out", library, models=str(root), categories=["bottle", "car"], n=4)
    assert sorted(ms["car"].models) == ["car_long", "car_short"]
    assert {v.frame for v in ms["car"].models.values()} == {"+y,+z"}
    assert ms["bottle"].models["bottle_round"].frame == "+y,none"
    # the car's long axis (the file's z) became the object's y (front -y): length along y
    lm = load_model(ms["car"].models["car_long"].path)
    v = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
    assert np.argmax(np.ptp(v, 0)) == 1
    out = run_cli(["render", "--models", root, "--category", "all", "--n", "2", "--size", "32", "--workers", "1",
                   "--out", tmp_path / "cli"], {"BINDELTA_LIBRARY": library})
    assert out.returncode == 0, out.stderr
    assert "holds models of 2 categories: bottle, car" in out.stderr
    assert sorted(p.name for p in (tmp_path / "cli").iterdir() if p.is_dir()) == ["bottle", "car"]


def test_models_made_elsewhere_are_drawn_two_sided(tmp_path):
    """An open surface whose faces are wound away from the camera: culled when drawn one-sided
    (the library's closed parts), seen when drawn two-sided (models made elsewhere), and lit
    from the camera's side."""
    from bindelta.render.offscreen import OffscreenRenderer
    from bindelta.render.scene import add_default_lights, model_scene, two_sided

    # a square in the x-z plane whose face normal points to +y: away from a camera at azimuth 0 (at -y)
    sheet = trimesh.Trimesh(vertices=[[-0.5, 0, -0.5], [0.5, 0, -0.5], [0.5, 0, 0.5], [-0.5, 0, 0.5]],
                            faces=[[0, 2, 1], [0, 3, 2]], process=False)
    assert np.allclose(sheet.face_normals, [0, 1, 0])
    doubled = two_sided(sheet)
    assert len(doubled.faces) == 4 and np.allclose(doubled.face_normals[2:], [0, -1, 0])
    coverage = {}
    for double_sided in (False, True):
        scene = model_scene(trimesh.Scene(sheet), double_sided=double_sided)
        add_default_lights(scene)
        with OffscreenRenderer(48, 48) as r:
            view = r.render(scene, 0.0, 0.0, 0.0, 2.0, 40.0)
        coverage[double_sided] = (view.mask.mean(), view.color[view.mask].mean() if view.mask.any() else 0.0)
    assert coverage[False][0] == 0.0
    assert coverage[True][0] > 0.2 and coverage[True][1] > 60  # drawn, and lit (not black)


def test_random_materials_keep_the_marker_finishes(library, tmp_path):
    """--materials random / textured redraw part colours, but a car's headlights, tail lights,
    glass and tyres (recipe.MARKER_FINISHES) keep their own colour, shifted by at most 0.6-1.4
    per channel, and no texture: the cues that tell a car's front from its back stay true."""
    from bindelta.render.recipe import MARKER_FINISHES, random_colours

    # the pure function: kept parts take the 'own colour' branch, the others' draws do not move
    own = [(0.9, 0.9, 0.8), (0.7, 0.05, 0.05), (0.2, 0.4, 0.6)]
    free, kept = random_colours(3, own), random_colours(3, own, [True, True, False])
    assert kept[2] == free[2]
    for rgb, base in zip(kept[:2], own[:2]):
        ratio = np.asarray(rgb) / np.asarray(base)
        assert np.all(ratio > 0.6 - 1e-6) and np.all(ratio < 1.4 + 1e-6)
    job(tmp_path / "x", library, n=12, shard_size=12, materials="textured", single_colour=0.0)
    manifest = read_manifest(tmp_path / "x" / "car")
    lm = {mid: load_model(entry.path) for mid, entry in manifest.models.items()}
    names = {mid: [g.visual.material.name for g in m.scene.geometry.values()] for mid, m in lm.items()}
    owns = {mid: [g.visual.material.main_color[:3] / 255.0 for g in m.scene.geometry.values()] for mid, m in lm.items()}
    seen = 0
    for files in samples(tmp_path / "x" / "car").values():
        label = json.loads(files["json"])
        for name, rgb, own_rgb, texture in zip(names[label["model_id"]], label["materials"], owns[label["model_id"]],
                                               label["textures"]):
            if name in MARKER_FINISHES:
                seen += 1
                assert texture is None, name
                assert np.all(np.asarray(rgb) <= np.clip(np.asarray(own_rgb) * 1.4, 0, 1) + 0.02), (name, rgb, own_rgb)
                assert np.all(np.asarray(rgb) >= np.asarray(own_rgb) * 0.6 - 0.02), (name, rgb, own_rgb)
    assert seen >= 12 * 4  # every car has headlights, tail lights, glass and tyres


def test_single_colour_samples(library, tmp_path):
    """--single-colour P under --materials random / textured: about a share P of the samples draw
    every part, markers included, in one colour and no texture (as a CAD file without materials
    renders); every other sample keeps its bytes of --single-colour 0; as-is ignores it; a share
    outside 0-1 is one line; resuming a folder under another share is refused."""
    from bindelta.cli import render
    from bindelta.render.recipe import SINGLE_COLOUR_SHARE, single_colour

    import inspect

    assert inspect.signature(render).parameters["single_colour"].default.default == SINGLE_COLOUR_SHARE
    draws = [single_colour(s, 0.25) for s in range(400)]
    drawn = [d for d in draws if d is not None]
    assert 0.18 < len(drawn) / 400 < 0.32
    assert 0.3 < sum(d[0] == d[1] == d[2] for d in drawn) / len(drawn) < 0.7  # half of them greys
    assert all(0.0 <= c <= 1.0 for d in drawn for c in d)
    assert all(single_colour(s, 0.0) is None and single_colour(s, 1.0) is not None for s in range(50))
    job(tmp_path / "a", library, n=16, shard_size=16, materials="textured", single_colour=0.0)
    job(tmp_path / "b", library, n=16, shard_size=16, materials="textured", single_colour=0.5)
    one = kept = 0
    for fa, fb in zip(samples(tmp_path / "a" / "car").values(), samples(tmp_path / "b" / "car").values()):
        la, lb = json.loads(fa["json"]), json.loads(fb["json"])
        if la["materials"] == lb["materials"]:
            kept += 1
            assert fa == fb
            continue
        one += 1
        assert len({tuple(c) for c in lb["materials"]}) == 1 and set(lb["textures"]) == {None}
        assert fa["jpg"] != fb["jpg"]
        image = np.asarray(Image.open(io.BytesIO(fb["jpg"])).convert("RGB"), dtype=float)
        assert image.std() > 5  # the model is drawn, shaded, over its background
    assert one >= 3 and kept >= 3
    with pytest.raises(RenderJobError, match="rendered with other settings .*single_colour"):
        job(tmp_path / "b", library, n=16, shard_size=16, materials="textured", single_colour=0.25)
    # as-is materials: the share changes nothing
    job(tmp_path / "p", library, n=4, single_colour=0.0)
    job(tmp_path / "q", library, n=4, single_colour=1.0)
    assert tree_bytes(tmp_path / "p" / "car") == tree_bytes(tmp_path / "q" / "car")
    with pytest.raises(RenderJobError, match="--single-colour is a share of the samples: give a number from 0 to 1"):
        job(tmp_path / "bad", library, n=2, materials="random", single_colour=1.5)
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())


def test_more_workers_than_shards_says_so(library, tmp_path, capsys):
    """--workers 2 on a job of one shard renders in one process, and says how to use both."""
    job(tmp_path / "one", library, n=3, size=32, workers=2, shard_size=1000)
    said = capsys.readouterr().err
    assert "--workers 2: 1 shard to render, so 1 process will work" in said and "--shard-size (now 1000)" in said
    job(tmp_path / "two", library, n=4, size=32, workers=2, shard_size=2)
    assert "--workers" not in capsys.readouterr().err
