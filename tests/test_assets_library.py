"""The procedural library: reproducible, normalised, in the object frame, honest to symmetries."""
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from bindelta import CATEGORIES
from bindelta.assets.categories import SHIP_KINDS
from bindelta.assets.library import build_library, generate, library_models, read_manifest
from bindelta.assets.loaders import load_model


def tree_digest(root: Path) -> dict:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_manifest_lists_at_least_ten_models_per_category_with_split(library):
    m = read_manifest(library)
    assert m["variants"] >= 10
    for cat in CATEGORIES:
        entries = [e for e in m["models"] if e["category"] == cat]
        assert len(entries) >= 10
        assert sum(e["split"] == "test" for e in entries) == 3
        for e in entries:
            assert {"id", "category", "split", "file", "params", "sha256", "faces"} <= e.keys()
            assert (library / e["file"]).is_file() and (library / e["file"]).with_suffix(".mtl").is_file()
            assert 20 < e["faces"] < 20000
        # models differ from each other (the generators really draw shapes)
        assert len({json.dumps(e["params"], sort_keys=True) for e in entries}) == len(entries)


def test_build_is_bit_for_bit_reproducible_and_extends(library, tmp_path):
    again = build_library(tmp_path / "again", variants=10).parent
    assert tree_digest(again) == tree_digest(library)
    bigger = read_manifest(build_library(tmp_path / "bigger", variants=12).parent)
    small = {e["id"]: e["sha256"] for e in read_manifest(library)["models"]}
    big = {e["id"]: e["sha256"] for e in bigger["models"]}
    assert all(big[k] == v for k, v in small.items())
    assert sum(e["category"] == "car" for e in bigger["models"]) == 12


def test_models_are_centred_with_unit_diagonal(library):
    for e in library_models(library)[::7]:
        lm = load_model(e.path)
        v = np.concatenate([g.vertices for g in lm.scene.geometry.values()])
        lo, hi = v.min(0), v.max(0)
        np.testing.assert_allclose((lo + hi) / 2, 0, atol=2e-6)
        assert np.linalg.norm(hi - lo) == pytest.approx(1.0, abs=1e-5)
        np.testing.assert_allclose(lm.to_object, np.eye(4), atol=1e-5)  # already normalised


def verts(model, material=None):
    return np.concatenate([p.vertices for p in model.parts if material is None or p.material == material])


def centre(model):
    v = verts(model)
    return (v.min(0) + v.max(0)) / 2


@pytest.mark.parametrize("category,material", [("car", "headlight"), ("bus", "headlight"),
                                               ("train", "headlight"), ("motorbike", "headlight"),
                                               ("tvmonitor", "screen")])
def test_fronts_face_minus_y(category, material):
    for k in range(10):
        m = generate(category, k)
        assert verts(m, material)[:, 1].mean() < centre(m)[1], (category, k)


@pytest.mark.parametrize("category", ["chair", "sofa"])
def test_backrests_are_at_plus_y(category):
    for k in range(10):
        m = generate(category, k)
        v = verts(m)
        top = v[v[:, 2] > v[:, 2].min() + 0.8 * np.ptp(v[:, 2])]
        assert top[:, 1].mean() > centre(m)[1], (category, k)


def test_aeroplane_nose_at_minus_y_and_tail_fin_at_plus_y():
    for k in range(10):
        m = generate("aeroplane", k)
        assert verts(m, "tail")[:, 1].mean() > centre(m)[1] + 0.3


def symmetric_under(points, transform, tol):
    return cKDTree(points).query(transform(points))[0].max() < tol


@pytest.mark.parametrize("category", [c for c in CATEGORIES if c not in ("bus", "motorbike", "bicycle")])
def test_mirror_symmetric_left_right(category):
    for k in range(10):
        if generate(category, k).params.get("kind") == "lshape" or generate(category, k).params.get("form") == "carrier":
            continue  # a sectional's chaise and a carrier's island are on one side, as on real ones
        v = verts(generate(category, k))
        assert symmetric_under(v, lambda p: p * [-1, 1, 1], 1e-6 * np.ptp(v)), (category, k)


def test_bottles_are_solids_of_revolution():
    for k in range(10):
        v = verts(generate("bottle", k))
        a = np.pi / 4  # a multiple of every lathe's angular step (24 and 32 sections)
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        assert symmetric_under(v, lambda p: p @ R.T, 1e-6), k


def test_dining_tables_are_front_back_symmetric():
    for k in range(10):
        v = verts(generate("diningtable", k))
        assert symmetric_under(v, lambda p: p * [1, -1, 1], 1e-6), k


def _turn(degrees):
    a = np.radians(degrees)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    return lambda p: p @ R.T


@pytest.mark.parametrize("category", ["bottle", "diningtable"])
def test_symmetry_order_is_the_models_own(category):
    """symmetry_order (the labels' canonical azimuth) states each model's rotational symmetry
    exactly: unchanged by a turn of 360/n (by 90 degrees, a multiple of every lathe's step, for
    a solid of revolution), and for n = 2 changed by a quarter turn (the order is not understated)."""
    from bindelta.assets.categories import symmetry_order

    seen = set()
    for k in range(40):
        m = generate(category, k)
        v, n = verts(m), symmetry_order(category, m.params)
        seen.add((m.params.get("kind"), n))
        tol = 1e-6 * np.ptp(v)
        assert symmetric_under(v, _turn(90.0 if n == 0 else 360.0 / n), tol), (k, m.params.get("kind"), n)
        if n == 2:
            assert not symmetric_under(v, _turn(90.0), tol), (k, m.params.get("kind"))
    orders = {n for _, n in seen}
    assert orders == ({0} if category == "bottle" else {0, 2, 4}), seen


def test_other_categories_have_no_symmetry_order():
    from bindelta.assets.categories import symmetry_order

    for category in CATEGORIES:
        if category not in ("bottle", "diningtable"):
            assert symmetry_order(category, generate(category, 0).params) == 1


def test_a_carriers_island_is_on_its_starboard_side():
    """Starboard is the ship's own right: facing the bow (-y) with z up, -x. Drawn at +x, the
    island made the real carrier of the development set read at its half turn."""
    carriers = [m for m in (generate("boat", k) for k in range(100)) if m.params.get("form") == "carrier"]
    assert len(carriers) >= 5
    for m in carriers:
        island = verts(m, "superstructure")
        island = island[island[:, 2] > verts(m, "darkmetal")[:, 2].max() + 1e-6]  # above the flight deck
        assert island[:, 0].max() < 0.0, m.params
        assert -0.15 < island[:, 1].mean() < 0.25, m.params  # a little forward of midships to aft


def test_propeller_planes_and_biplanes_have_their_long_wings():
    """A propeller monoplane's or a biplane's fuselage is 0.6-0.95 of its span (published
    specifications, assets/categories.py sample_aeroplane); an airliner's about its span."""
    ratios = {}
    for k in range(140):
        m = generate("aeroplane", k)
        v = verts(m)
        ratios.setdefault(m.params["kind"], []).append(np.ptp(v[:, 1]) / np.ptp(v[:, 0]))
    for kind in ("propeller", "biplane"):
        assert len(ratios[kind]) >= 5 and 0.55 < min(ratios[kind]) and max(ratios[kind]) < 0.95, (kind, ratios[kind])
    assert 0.8 < np.median(ratios["airliner"]) < 1.25


def test_carriers_are_long_low_and_narrow():
    """A carrier's flight deck is 1/8.5-1/4.2 of its length wide (Essex class to Nimitz) and its
    profile, keel to flight deck, at most an eighth of its length."""
    carriers = [m for m in (generate("boat", k) for k in range(100)) if m.params.get("form") == "carrier"]
    assert len(carriers) >= 5
    for m in carriers:
        deck = verts(m, "darkmetal")  # the flight deck's top
        length = np.ptp(verts(m)[:, 1])
        assert 1 / 8.5 < np.ptp(deck[:, 0]) / length < 1 / 4.2, m.params
        assert (deck[:, 2].max() - verts(m)[:, 2].min()) / length < 1 / 8, m.params


def test_ships_have_a_ships_hull_and_carriers_an_overhanging_deck():
    """Ships (SHIP_KINDS, not the small boats): the stem rakes forward from a deep forefoot (the
    keel within 0.05 depths of the bottom less than a depth aft of the stem's head), and the
    run rises aft to a transom at least 0.35 depths above the keel. A carrier's flight deck
    overhangs its hull at both ends."""
    boats = [generate("boat", k) for k in range(100)]
    ships = [m for m in boats if m.params["kind"] in SHIP_KINDS]
    assert len(ships) >= 10 and sum(m.params.get("form") == "carrier" for m in ships) >= 5
    for m in ships:
        D = m.params["depth"]
        hull = verts(m, "hull")
        hull = hull[hull[:, 2] < D]  # the hull below its deck line (a warship's deck plate shares the material)
        bow, stern, keel = hull[:, 1].min(), hull[:, 1].max(), hull[:, 2].min()
        assert hull[hull[:, 1] < bow + D][:, 2].min() - keel < 0.05 * D, m.params
        assert hull[hull[:, 1] > stern - 1e-9][:, 2].min() - keel > 0.35 * D, m.params
        if m.params.get("form") == "carrier":
            deck = verts(m, "superstructure")
            assert deck[:, 1].min() < bow - 0.025 and deck[:, 1].max() > stern + 0.005, m.params
    for m in boats:  # the small boats keep the planing hull: the bow rises from the keel far aft of the stem
        if m.params["kind"] not in SHIP_KINDS + ("inflatable",):
            hull = verts(m, "hull")
            assert "stem_rake" not in m.params and hull[hull[:, 1] < hull[:, 1].min() + 0.05][:, 2].min() > 0.1 * m.params["depth"]


def test_flat_screens_have_a_rear_housing():
    """A flat TV's or monitor's back is not a mirror of its front: above its stand, the casing
    behind the panel is a housing whose back face is more than 0.3 of the panel wide and
    0.4-2.6 panel depths behind it,
    so a one-colour render (the screen in the casing's colour) still shows which side is which."""
    flats = [m for m in (generate("tvmonitor", k) for k in range(100)) if m.params["kind"] in ("flat", "monitor")]
    assert len(flats) >= 20
    for m in flats:
        W, dep = m.params["width"], m.params["depth"]
        casing = verts(m, "casing")
        panel_bottom = casing[np.abs(casing[:, 1]) < dep / 2 + 1e-9][:, 2].min()
        behind = casing[(casing[:, 1] > dep / 2 + 0.005) & (casing[:, 2] > panel_bottom + 1e-3)]
        assert len(behind) and np.ptp(behind[:, 0]) > 0.3 * W, m.params
        assert 0.4 * dep < behind[:, 1].max() - dep / 2 < 2.6 * dep, m.params


def test_every_chair_kind_is_built_upright_with_its_back_at_plus_y():
    """Each kind of CHAIR_KINDS appears among the library's 100 chairs, its back at +y and its
    left and right mirror images (the low-back captain's chair too: its top is the back board)."""
    from bindelta.assets.categories import CHAIR_KINDS

    first = {}
    for k in range(100):
        first.setdefault(generate("chair", k).params["kind"], k)
    assert set(first) == set(CHAIR_KINDS)
    for kind, k in first.items():
        v = verts(generate("chair", k))
        top = v[v[:, 2] > v[:, 2].min() + 0.8 * np.ptp(v[:, 2])]
        assert top[:, 1].mean() > centre(generate("chair", k))[1], kind
        assert symmetric_under(v, lambda p: p * [-1, 1, 1], 1e-6 * np.ptp(v)), kind


#: the part that marks each fronted category's front (-y), or None when the test is on the
#: upper fifth of the model lying behind its centre (+y: a chair's or sofa's back)
FRONT_MARK = {"car": "headlight", "bus": "headlight", "train": "headlight", "motorbike": "headlight",
              "tvmonitor": "screen", "chair": None, "sofa": None}


@pytest.mark.parametrize("category", CATEGORIES)
def test_every_category_draws_at_least_four_kinds_each_in_the_object_frame(category):
    """Issue 23: each category has >= 4 kinds (Pascal3D+'s CAD subtypes), every kind among the
    library's 100 models, each kind's first model sane (finite, on the ground, taller than
    nothing) and, for fronted categories, with its front at -y (aeroplanes: fin at +y)."""
    from bindelta.assets.categories import KINDS, kind_of

    assert len(KINDS[category]) >= 4
    first = {}
    for k in range(100):
        first.setdefault(kind_of(generate(category, k).params), k)
    assert set(first) == set(KINDS[category])
    for kind, k in first.items():
        m = generate(category, k)
        v = verts(m)
        assert np.isfinite(v).all() and np.ptp(v[:, 2]) > 0, kind
        if category == "aeroplane":
            assert verts(m, "tail")[:, 1].mean() > centre(m)[1], kind
        elif category in FRONT_MARK and FRONT_MARK[category]:
            assert verts(m, FRONT_MARK[category])[:, 1].mean() < centre(m)[1], kind
        elif category in FRONT_MARK:
            top = v[v[:, 2] > v[:, 2].min() + 0.8 * np.ptp(v[:, 2])]
            assert top[:, 1].mean() > centre(m)[1], kind
