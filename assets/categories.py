"""Shape generators of the 12 Pascal3D+ categories.

Each category has ``sample_<category>(rng) -> params`` (a JSON-able dict of shape
parameters, rounded so that the manifest alone rebuilds the model) and
``build_<category>(params) -> Model``. Models are made in the Pascal3D+ object
frame (z up, front toward -y, x to the object's right, ground at z = 0) and are
mirror-symmetric about x = 0 (as CONVENTIONS.md's flip assumes), except where the
real objects are not (a bus door, a motorbike exhaust). Symmetries the real objects
have are kept: bottles are solids of revolution with no marking that would break
it, dining tables are front-back symmetric, flat tv monitors nearly so.

The library (``bindelta.assets.library``) normalises every model (centred, unit
bounding-box diagonal) after building.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from bindelta.assets.shapes import (
    Part, box, circle, cylinder, ellipsoid, lathe, loft, panel, rounded_rect_y, torus, tube, wheel,
)


@dataclass(frozen=True)
class Material:
    """An MTL-style material: diffuse colour (0-1 RGB), specular level, shininess (MTL Ns)."""

    rgb: tuple[float, float, float]
    specular: float = 0.1
    shininess: float = 10.0


#: shared finishes; a model's own colours are added per model (see Model.materials)
FINISHES = {
    "glass": Material((0.10, 0.13, 0.18), 0.8, 200.0),
    "rubber": Material((0.05, 0.05, 0.05), 0.05, 5.0),
    "metal": Material((0.62, 0.63, 0.66), 0.7, 120.0),
    "darkmetal": Material((0.22, 0.22, 0.24), 0.5, 60.0),
    "headlight": Material((0.97, 0.95, 0.85), 0.9, 200.0),
    "taillight": Material((0.75, 0.05, 0.05), 0.6, 100.0),
    "black": Material((0.03, 0.03, 0.03), 0.3, 40.0),
    "screen": Material((0.02, 0.03, 0.05), 0.9, 250.0),
    "white": Material((0.92, 0.92, 0.90), 0.3, 40.0),
    "sail": Material((0.95, 0.94, 0.90), 0.05, 5.0),
}

PAINTS = [
    (0.72, 0.07, 0.07), (0.10, 0.22, 0.60), (0.75, 0.76, 0.78), (0.92, 0.92, 0.92), (0.08, 0.08, 0.09),
    (0.12, 0.42, 0.20), (0.90, 0.72, 0.10), (0.45, 0.48, 0.52), (0.55, 0.10, 0.35), (0.85, 0.40, 0.10),
]
WOODS = [(0.45, 0.28, 0.14), (0.62, 0.44, 0.26), (0.30, 0.18, 0.10), (0.75, 0.60, 0.42)]
FABRICS = [(0.35, 0.37, 0.42), (0.55, 0.20, 0.18), (0.20, 0.30, 0.45), (0.70, 0.65, 0.55), (0.25, 0.40, 0.30),
           (0.15, 0.15, 0.17), (0.60, 0.50, 0.35)]
GLASS_TINTS = [(0.10, 0.35, 0.12), (0.35, 0.20, 0.06), (0.70, 0.80, 0.82), (0.15, 0.30, 0.55)]


@dataclass
class Model:
    """A procedural model: its parts and the materials they name."""

    category: str
    params: dict
    parts: list[Part] = field(default_factory=list)
    materials: dict[str, Material] = field(default_factory=lambda: dict(FINISHES))

    def add(self, *parts: Part | list) -> None:
        for p in parts:
            if isinstance(p, list):
                self.add(*p)
            else:
                self.parts.append(p)

    def add_pair(self, *parts: Part | list) -> None:
        """Add parts made on the right (+x) side and their mirror images on the left."""
        for p in parts:
            if isinstance(p, list):
                self.add_pair(*p)
            else:
                self.parts += [p, p.mirrored_x()]

    def colour(self, name: str, rgb, specular: float = 0.3, shininess: float = 40.0) -> str:
        self.materials[name] = Material(tuple(float(c) for c in rgb), specular, shininess)
        return name


def _r(x, nd: int = 4):
    """Round a float (or list of floats) so the params survive a JSON round trip."""
    if isinstance(x, (list, tuple)):
        return [_r(v, nd) for v in x]
    return round(float(x), nd)


def _pick(rng, options):
    return options[int(rng.integers(len(options)))]


# --------------------------------------------------------------------------- #
# car
# --------------------------------------------------------------------------- #
#: car body styles: a three-box sedan, a hatchback, an SUV, an estate (wagon), a low coupe,
#: a one-box van with a short bonnet, and a pickup whose cab ends halfway before an open bed
CAR_STYLES = ["sedan", "hatchback", "suv", "wagon", "coupe", "van", "pickup"]


def sample_car(rng) -> dict:
    style = _pick(rng, CAR_STYLES)
    length = rng.uniform(3.8, 5.0) if style != "hatchback" else rng.uniform(3.5, 4.2)
    height = {"suv": rng.uniform(1.6, 1.85), "coupe": rng.uniform(1.2, 1.35), "van": rng.uniform(1.8, 2.1),
              "pickup": rng.uniform(1.7, 1.85)}.get(style, rng.uniform(1.38, 1.52))
    return {
        "style": style,
        "length": _r(length),
        "width": _r(length * rng.uniform(0.40, 0.45)),
        "height": _r(height),
        "wheel_radius": _r(rng.uniform(0.30, 0.34) + (0.05 if style == "suv" else 0.0)),
        "wheelbase_frac": _r(rng.uniform(0.57, 0.63)),
        "clearance": _r(rng.uniform(0.14, 0.18) + (0.08 if style == "suv" else 0.0)),
        "bonnet_frac": _r({"suv": rng.uniform(0.18, 0.24), "van": rng.uniform(0.1, 0.15),
                           "pickup": rng.uniform(0.2, 0.25)}.get(style, rng.uniform(0.24, 0.32))),
        "body_frac": _r(rng.uniform(0.52, 0.6)),
        "paint": _r(list(_pick(rng, PAINTS))),
    }


def build_car(p) -> Model:
    m = Model("car", p)
    paint = m.colour("paint", p["paint"], 0.6, 80.0)
    L, W, H = p["length"], p["width"], p["height"]
    c, rw = p["clearance"], p["wheel_radius"]
    zb = c + (H - c) * p["body_frac"]  # belt line
    r = 0.08 * W
    y0, y1 = -L / 2, L / 2
    m.add(loft([
        rounded_rect_y(y0, W * 0.88, c + 0.12, zb - 0.12, r),
        rounded_rect_y(y0 + 0.12, W * 0.97, c + 0.02, zb - 0.03, r),
        rounded_rect_y(y0 + 0.35, W, c, zb, r),
        rounded_rect_y(y1 - 0.3, W, c, zb, r),
        rounded_rect_y(y1 - 0.08, W * 0.97, c + 0.03, zb - 0.02, r),
        rounded_rect_y(y1, W * 0.9, c + 0.1, zb - 0.08, r),
    ], paint))
    # greenhouse: windscreen, roof, rear window (glass), with a painted roof panel
    style = p["style"]
    ws0 = y0 + L * p["bonnet_frac"]
    roof_top = H
    rear_end = {"hatchback": y1 - 0.12, "suv": y1 - 0.12, "wagon": y1 - 0.15, "van": y1 - 0.06,
                "pickup": ws0 + 0.45 * L}.get(style, y1 - L * 0.2)
    ws1 = ws0 + (0.75 if style not in ("suv", "van") else 0.45) * (H - zb) / 0.55 * 0.5
    rear_slope = {"hatchback": 0.25, "suv": 0.12, "wagon": 0.12, "coupe": 0.9, "van": 0.04,
                  "pickup": 0.03}.get(style, 0.65)
    rr0 = rear_end - rear_slope * (H - zb)
    cw = W * 0.86
    rings = [
        rounded_rect_y(ws0, cw, zb - 0.05, zb + 0.01, 0.02),
        rounded_rect_y(ws1, cw * 0.9, zb - 0.05, roof_top - 0.03, 0.06),
        rounded_rect_y(rr0, cw * 0.9, zb - 0.05, roof_top - 0.03, 0.06),
        rounded_rect_y(rear_end, cw, zb - 0.05,
                       zb + 0.01 + (0.1 if style in ("hatchback", "suv", "wagon", "van", "pickup") else 0.0), 0.02),
    ]
    m.add(loft(rings, "glass"))
    m.add(loft([
        rounded_rect_y(ws1 + 0.05, cw * 0.91, roof_top - 0.05, roof_top, 0.02),
        rounded_rect_y(rr0 - 0.05, cw * 0.91, roof_top - 0.05, roof_top, 0.02),
    ], paint))
    # pillars between windscreen and side windows, door line
    for y_a, y_b in ((ws0 + 0.02, ws1 + 0.05), ((ws1 + rr0) / 2 - 0.05, (ws1 + rr0) / 2 + 0.05)):
        m.add_pair(box([cw * 0.455, (y_a + y_b) / 2, (zb + roof_top) / 2], [0.03, y_b - y_a, roof_top - zb - 0.02], paint))
    # wheels at the corners, slightly proud of the body
    wb = L * p["wheelbase_frac"]
    tyre_w = 0.2 + 0.03 * (style == "suv")
    for y in (-wb / 2 - 0.05, wb / 2 - 0.05):
        m.add_pair(wheel([W / 2 - tyre_w / 2 + 0.03, y, rw], rw, tyre_w, "rubber", "metal"))
        # dark wheel arch under the body line
        m.add_pair(box([W / 2 - 0.01, y, rw + 0.02], [0.04, 2 * rw + 0.18, 2 * rw * 0.8], "black"))
    # lights, grille, bumpers, plate: break the front/back symmetry like a real car
    zl = zb - 0.15
    m.add_pair(box([W * 0.33, y0 + 0.04, zl], [W * 0.2, 0.1, 0.1], "headlight"))
    m.add(box([0.0, y0 + 0.05, zl - 0.03], [W * 0.36, 0.1, 0.14], "black"))
    m.add_pair(box([W * 0.36, y1 - 0.03, zl + 0.02], [W * 0.18, 0.08, 0.1], "taillight"))
    m.add(box([0.0, y0 + 0.07, c + 0.1], [W * 0.92, 0.16, 0.14], "darkmetal"))
    m.add(box([0.0, y1 - 0.05, c + 0.1], [W * 0.92, 0.12, 0.14], "darkmetal"))
    m.add_pair(box([W / 2 + 0.05, ws0 + 0.2, zb + 0.05], [0.1, 0.08, 0.08], paint))  # mirrors
    if style == "pickup":  # the open bed behind the cab: side walls and a tailgate on the body
        bed0, bed1 = rear_end + 0.05, y1 - 0.04
        m.add_pair(box([W / 2 - 0.03, (bed0 + bed1) / 2, zb + 0.12], [0.05, bed1 - bed0, 0.24], paint))
        m.add(box([0.0, bed1 - 0.02, zb + 0.12], [W - 0.02, 0.05, 0.24], paint))
        m.add(box([0.0, (bed0 + bed1) / 2, zb + 0.005], [W - 0.1, bed1 - bed0, 0.01], "black"))  # bed floor
    return m


# --------------------------------------------------------------------------- #
# bus
# --------------------------------------------------------------------------- #
#: bus kinds: a low-floor city single-decker, a double-decker, a touring coach (high floor,
#: luggage bays, raked windscreen), a school bus (a bonnet ahead of the windscreen) and a
#: minibus (short, van-like raked front); Pascal3D+'s bus subtypes hold single- and
#: double-deckers and coaches (issue 23)
BUS_KINDS = ["city", "city", "double", "coach", "school", "minibus"]


def sample_bus(rng) -> dict:
    kind = _pick(rng, BUS_KINDS)
    length = {"minibus": rng.uniform(6.0, 7.5), "school": rng.uniform(9.0, 11.0),
              "coach": rng.uniform(12.0, 13.5)}.get(kind, rng.uniform(9.0, 13.0))
    height = {"double": rng.uniform(4.1, 4.4), "coach": rng.uniform(3.5, 3.8), "minibus": rng.uniform(2.5, 2.8),
              "school": rng.uniform(2.9, 3.1)}.get(kind, rng.uniform(2.9, 3.4))
    paints = [(0.95, 0.75, 0.10), (0.75, 0.10, 0.10), (0.90, 0.90, 0.90), (0.12, 0.30, 0.65), (0.15, 0.50, 0.25),
              (0.95, 0.50, 0.10)]
    return {
        "kind": kind,
        "length": _r(length),
        "width": _r(rng.uniform(2.45, 2.55) if kind != "minibus" else rng.uniform(2.0, 2.2)),
        "height": _r(height),
        "decks": 2 if kind == "double" else 1,
        "wheel_radius": _r(rng.uniform(0.48, 0.54) if kind != "minibus" else rng.uniform(0.36, 0.4)),
        "front_overhang": _r({"minibus": rng.uniform(0.9, 1.2), "school": rng.uniform(1.3, 1.6)}.get(
            kind, rng.uniform(2.2, 2.8))),
        "rear_overhang": _r(rng.uniform(1.0, 1.4) if kind == "minibus" else rng.uniform(2.6, 3.6)),
        "tag_axle": bool(kind == "coach" and rng.uniform() < 0.5),
        "paint": _r(list((0.96, 0.72, 0.05) if kind == "school" else _pick(rng, paints))),
        "stripe": _r(list(_pick(rng, PAINTS))),
        "bonnet": _r(rng.uniform(1.3, 1.7) if kind == "school" else 0.0),
        "rake": _r({"coach": rng.uniform(0.5, 0.8), "minibus": rng.uniform(0.8, 1.1)}.get(kind, 0.1)),
    }


def build_bus(p) -> Model:
    """Front at -y. A coach and a minibus rake their windscreen back by ``rake`` metres at
    the roof; a school bus's body starts ``bonnet`` metres behind its nose."""
    m = Model("bus", p)
    paint = m.colour("paint", p["paint"], 0.5, 60.0)
    stripe = m.colour("stripe", p["stripe"], 0.5, 60.0)
    L, W, H, rw = p["length"], p["width"], p["height"], p["wheel_radius"]
    kind = p["kind"]
    c = {"coach": 0.45, "minibus": 0.3}.get(kind, 0.35)
    y0, y1 = -L / 2, L / 2
    r = 0.18
    yb = y0 + p["bonnet"]  # where the body (and windscreen) begins
    rake = p["rake"]
    m.add(loft([
        rounded_rect_y(yb, W * 0.96, c + 0.05, H - 0.08 - rake * 0.6, r),
        rounded_rect_y(yb + 0.1 + rake, W, c, H, r),
        rounded_rect_y(y1 - 0.1, W, c, H, r),
        rounded_rect_y(y1, W * 0.97, c + 0.05, H - 0.05, r),
    ], paint))
    if p["bonnet"] > 0:  # a school bus's engine bonnet and grille ahead of the body
        hb = c + (H - c) * 0.38
        m.add(loft([rounded_rect_y(y0, W * 0.7, c + 0.1, hb - 0.1, 0.12),
                    rounded_rect_y(yb + 0.05, W * 0.8, c, hb, 0.12)], paint))
        m.add(box([0.0, y0 - 0.01, c + 0.35], [W * 0.45, 0.03, 0.4], "darkmetal"))
        m.add(box([0.0, y0 - 0.02, c + 0.05], [W * 0.95, 0.12, 0.2], "black"))  # bumper
        m.add_pair(wheel([W / 2 - 0.16, y0 + p["front_overhang"], rw], rw, 0.3, "rubber", "metal"))
    deck_h = (H - c) / p["decks"]
    for d in range(p["decks"]):
        lo, hi = (0.5, 0.92) if kind == "coach" else (0.42, 0.9)
        zw0, zw1 = c + d * deck_h + deck_h * lo, c + d * deck_h + deck_h * hi
        ys0 = yb + rake + (1.6 if d == 0 and kind != "minibus" else 0.6)
        m.add_pair(box([W / 2 + 0.005, (ys0 + y1 - 0.5) / 2, (zw0 + zw1) / 2], [0.02, y1 - 0.5 - ys0, zw1 - zw0], "glass"))
        for y in np.linspace(ys0 + 1.2, y1 - 0.9, 5 if kind != "minibus" else 3):  # window pillars
            m.add_pair(box([W / 2 + 0.012, y, (zw0 + zw1) / 2], [0.02, 0.12, zw1 - zw0], paint))
    # big windscreen (leaning back with the rake), destination sign, rear window
    zs0, zs1 = c + deck_h * 0.37, c + deck_h * 0.95
    m.add(panel([[W * 0.45, yb - 0.005, zs0], [-W * 0.45, yb - 0.005, zs0],
                 [-W * 0.45, yb + rake * 0.95 - 0.005, zs1], [W * 0.45, yb + rake * 0.95 - 0.005, zs1]][::-1], 0.02,
                "glass"))
    m.add(box([0.0, yb + rake - 0.01, H - 0.25 if p["decks"] == 1 else c + deck_h * 1.55], [W * 0.7, 0.03, 0.28],
              "black"))
    m.add(box([0.0, y1 + 0.005, H - deck_h * 0.35], [W * 0.7, 0.02, deck_h * 0.3], "glass"))
    m.add_pair(box([W / 2 + 0.01, 0.0, c + 0.5], [0.02, L - 0.4, 0.25], stripe))
    if kind == "coach":  # luggage bay doors between the axles
        for y in np.linspace(y0 + p["front_overhang"] + 1.4, y1 - p["rear_overhang"] - 1.0, 3):
            m.add_pair(box([W / 2 + 0.012, y, c + 0.45], [0.02, 1.2, 0.6], "darkmetal"))
    # door on the right (kerb) side, behind the front wheels: buses are not mirror symmetric
    m.add(box([W / 2 + 0.012, yb + rake + 0.8, c + deck_h * 0.5], [0.02, 0.9, deck_h * 0.85], "glass"))
    zl = c + 0.35 if p["bonnet"] == 0 else c + 0.6
    m.add_pair(box([W * 0.38 if p["bonnet"] == 0 else W * 0.3, y0 - 0.01, zl], [0.3, 0.03, 0.15], "headlight"))
    m.add_pair(box([W * 0.4, y1 + 0.01, c + 0.5], [0.2, 0.03, 0.3], "taillight"))
    m.add(box([0.0, yb + 0.02, c + 0.1], [W * 0.98, 0.1, 0.3], "darkmetal"))
    axles = [y0 + p["front_overhang"], y1 - p["rear_overhang"]] if p["bonnet"] == 0 else [y1 - p["rear_overhang"]]
    if p["tag_axle"]:
        axles.append(y1 - p["rear_overhang"] + 1.3)
    for y in axles:
        m.add_pair(wheel([W / 2 - 0.16, y, rw], rw, 0.3, "rubber", "metal"))
        m.add_pair(box([W / 2 - 0.005, y, rw + 0.05], [0.03, 2 * rw + 0.25, 2 * rw * 0.9], "black"))
    return m


# --------------------------------------------------------------------------- #
# train
# --------------------------------------------------------------------------- #
#: train kinds: a high-speed train (long bullet nose), an electric multiple unit (slanted
#: cab front), a diesel locomotive (a cab at the front end, a narrower engine hood behind
#: it with walkways along both sides) and a tram (short low cars, a blunt rounded front,
#: tall windows, a pantograph); Pascal3D+'s train subtypes hold locomotives, carriages and
#: trams (issue 23)
TRAIN_KINDS = ["highspeed", "emu", "locomotive", "tram"]


def sample_train(rng) -> dict:
    kind = _pick(rng, TRAIN_KINDS)
    nose = {"highspeed": "bullet", "emu": "slanted"}.get(kind, "blunt")
    return {
        "kind": kind,
        "nose": nose,
        "car_length": _r({"tram": rng.uniform(9.0, 13.0), "locomotive": rng.uniform(16.0, 20.0)}.get(
            kind, rng.uniform(16.0, 22.0))),
        "width": _r(rng.uniform(2.9, 3.2) if kind != "tram" else rng.uniform(2.3, 2.65)),
        "height": _r(rng.uniform(3.6, 4.2) if kind != "tram" else rng.uniform(3.2, 3.5)),
        "nose_length": _r({"blunt": rng.uniform(0.6, 1.2), "slanted": rng.uniform(2.0, 3.0),
                           "bullet": rng.uniform(4.0, 6.0)}[nose]),
        "cars": 1 if (kind == "locomotive" or rng.uniform() < 0.7) else 2,
        "pantograph": bool(kind == "tram" or (kind != "locomotive" and rng.uniform() < 0.6)),
        "paint": _r(list(_pick(rng, [(0.92, 0.92, 0.92), (0.75, 0.10, 0.10), (0.15, 0.30, 0.60),
                                     (0.95, 0.75, 0.10), (0.20, 0.45, 0.25), (0.45, 0.48, 0.52)]))),
        "stripe": _r(list(_pick(rng, PAINTS))),
        "hood_width": _r(rng.uniform(0.6, 0.75)),
    }


def _locomotive(p) -> Model:
    """A diesel locomotive, front at -y: a full-width cab with a windscreen, then a hood
    narrower than the frame (walkway and handrails either side), on two three-axle bogies."""
    m = Model("train", p)
    paint = m.colour("paint", p["paint"], 0.5, 60.0)
    stripe = m.colour("stripe", p["stripe"], 0.5, 60.0)
    L, W, H = p["car_length"], p["width"], p["height"]
    c = 1.1
    ya, yb = -L / 2, L / 2
    cab = 3.0
    m.add(box([0.0, 0.0, c + 0.15], [W, L, 0.3], "darkmetal"))  # frame and walkway deck
    m.add(loft([rounded_rect_y(ya + 0.3, W * 0.95, c + 0.3, H - 0.1, 0.25), rounded_rect_y(ya + 0.6, W, c + 0.3, H, 0.3),
                rounded_rect_y(ya + cab, W, c + 0.3, H, 0.3)], paint))
    hw = W * p["hood_width"]
    m.add(loft([rounded_rect_y(ya + cab, hw, c + 0.3, H - 0.35, 0.3), rounded_rect_y(yb - 0.4, hw, c + 0.3, H - 0.35, 0.3),
                rounded_rect_y(yb - 0.2, hw * 0.9, c + 0.3, H - 0.5, 0.3)], paint))
    zs = c + 0.3 + (H - c - 0.3) * 0.55
    m.add(box([0.0, ya + 0.28, zs + 0.25], [W * 0.75, 0.04, 0.7], "glass"))  # windscreen
    m.add_pair(box([W / 2 + 0.005, ya + 1.6, zs + 0.25], [0.02, 1.2, 0.6], "glass"))  # cab side windows
    m.add_pair(box([W * 0.3, ya + 0.27, c + 0.7], [0.3, 0.04, 0.2], "headlight"))
    m.add_pair(box([hw / 2 + 0.01, 0.0 + cab / 2, c + 0.9], [0.02, L - cab - 1.0, 0.25], stripe))
    m.add_pair(tube([[W / 2 - 0.05, ya + cab, c + 1.3], [W / 2 - 0.05, yb - 0.3, c + 1.3]], 0.03, "metal", 6))  # rails
    for y in np.linspace(ya + cab + 1.5, yb - 1.5, 4):  # radiator grilles on the hood sides
        m.add_pair(box([hw / 2 + 0.01, y, c + 1.6], [0.02, 1.2, 0.7], "darkmetal"))
    m.add(box([0.0, ya - 0.05, c + 0.1], [W * 0.9, 0.2, 0.4], "darkmetal"))  # buffer beam
    for yc in (ya + 0.22 * L, yb - 0.22 * L):
        m.add(box([0.0, yc, c * 0.55], [W * 0.75, 3.6, 0.6], "darkmetal"))
        for dy in (-1.3, 0.0, 1.3):
            m.add_pair(cylinder([W * 0.36, yc + dy, 0.5], [W * 0.28, yc + dy, 0.5], 0.5, "darkmetal", 16))
    m.add(box([0.0, 0.0, c * 0.5], [W * 0.5, L * 0.25, 0.8], "darkmetal"))  # fuel tank
    return m


def build_train(p) -> Model:
    """Front at -y: the leading car's nose (blunt for a tram, slanted for an EMU, a long
    bullet for a high-speed train); a locomotive is built by ``_locomotive``."""
    if p["kind"] == "locomotive":
        return _locomotive(p)
    m = Model("train", p)
    paint = m.colour("paint", p["paint"], 0.5, 60.0)
    stripe = m.colour("stripe", p["stripe"], 0.5, 60.0)
    Lc, W, H, nl = p["car_length"], p["width"], p["height"], p["nose_length"]
    tram = p["kind"] == "tram"
    c, gap = (0.45, 0.4) if tram else (1.0, 0.6)
    y_front = -(p["cars"] * Lc + (p["cars"] - 1) * gap) / 2
    r = 0.35
    for k in range(p["cars"]):
        ya, yb = y_front + k * (Lc + gap), y_front + k * (Lc + gap) + Lc
        if k == 0:  # the leading car has the nose, at -y
            tip = {"blunt": (0.9, 0.85), "slanted": (0.7, 0.6), "bullet": (0.35, 0.3)}[p["nose"]]
            mid_z = c + (H - c) * 0.35
            rings = [
                rounded_rect_y(ya, W * tip[0], c + 0.1, mid_z + (H - mid_z) * tip[1] * 0.6, 0.3),
                rounded_rect_y(ya + nl * 0.35, W * (0.5 + tip[0]) / 1.5, c + 0.02, c + (H - c) * (0.55 + 0.3 * tip[1]), r),
                rounded_rect_y(ya + nl, W, c, H, r),
                rounded_rect_y(yb, W, c, H, r),
            ]
            # windscreen on the nose slope
            zs0, zs1 = c + (H - c) * 0.5, c + (H - c) * 0.82
            ys = ya + nl * (0.55 if p["nose"] != "blunt" else 0.0) - 0.02
            m.add(box([0.0, ys, (zs0 + zs1) / 2], [W * 0.7, max(0.05, nl * 0.35), zs1 - zs0], "glass"))
            m.add_pair(box([W * 0.3, ya + nl * 0.2, c + 0.35], [0.35, 0.08, 0.15], "headlight"))
        else:
            rings = [rounded_rect_y(ya, W * 0.95, c + 0.05, H - 0.05, r), rounded_rect_y(ya + 0.1, W, c, H, r),
                     rounded_rect_y(yb, W, c, H, r)]
        m.add(loft(rings, paint))
        y_win0 = ya + (nl + 1.0 if k == 0 else 1.0)
        zw0, zw1 = (c + (H - c) * 0.32, c + (H - c) * 0.82) if tram else (c + (H - c) * 0.5, c + (H - c) * 0.78)
        m.add_pair(box([W / 2 + 0.005, (y_win0 + yb - 1.0) / 2, (zw0 + zw1) / 2], [0.02, yb - 1.0 - y_win0, zw1 - zw0], "glass"))
        for y in np.linspace(y_win0 + 1.5, yb - 2.5, 6):
            m.add_pair(box([W / 2 + 0.012, y, (zw0 + zw1) / 2], [0.02, 0.15, zw1 - zw0], paint))
        m.add_pair(box([W / 2 + 0.01, (ya + nl * (k == 0) + yb) / 2, c + 0.45], [0.02, yb - ya - nl * (k == 0) - 0.2, 0.25], stripe))
        # two bogies of two axles
        for yc in (ya + 0.18 * Lc + nl * 0.3 * (k == 0), yb - 0.18 * Lc):
            m.add(box([0.0, yc, c * 0.55], [W * 0.7, 2.8, 0.5], "darkmetal"))
            for dy in (-0.9, 0.9):
                m.add_pair(cylinder([W * 0.36, yc + dy, 0.45], [W * 0.28, yc + dy, 0.45], 0.45, "darkmetal", 16))
        m.add(box([0.0, (ya + yb) / 2, c * 0.6], [W * 0.5, Lc * 0.3, 0.6], "darkmetal"))  # underfloor
        if p["pantograph"] and k == p["cars"] - 1:
            yp = (ya + yb) / 2
            m.add(box([0.0, yp, H + 0.1], [1.0, 1.2, 0.2], "darkmetal"))
            m.add(tube([[0.0, yp - 0.5, H + 0.2], [0.0, yp + 0.3, H + 0.9], [0.0, yp - 0.2, H + 1.5]], 0.05, "metal"))
            m.add(box([0.0, yp - 0.2, H + 1.5], [1.6, 0.1, 0.05], "metal"))
    return m


# --------------------------------------------------------------------------- #
# aeroplane
# --------------------------------------------------------------------------- #
#: aeroplane kinds: a swept-wing airliner with wing engines, a fighter-style jet, a
#: straight-wing propeller aircraft, a glider (long slender wings, T-tail, no engine), a
#: business jet (engines on the rear fuselage, T-tail) and a biplane (two stacked straight
#: wings joined by struts, a radial engine and propeller in the nose, fixed gear, open
#: cockpit): Pascal3D+'s aeroplane CAD subtypes span airliners, fighters, propeller planes
#: and biplanes (issue 23). The biplane once: listed twice it read the ShapeNet biplane better
#: but the OpenMATERIAL coupe worse, 5 cases above 45 against 5 over training seeds 0-2, and the
#: held-out library 10.26 against 9.65 (stops 55-56, not adopted:
#: benchmarks/results/transfer_earlier/biplane_twice_seeds.md, docs/synthetic-to-real.md)
AEROPLANE_KINDS = ["airliner", "airliner", "jet", "propeller", "glider", "bizjet", "biplane"]


def sample_aeroplane(rng) -> dict:
    kind = _pick(rng, AEROPLANE_KINDS)
    return {
        "kind": kind,
        "fuselage_radius": _r({"jet": rng.uniform(0.035, 0.045), "glider": rng.uniform(0.028, 0.036)}.get(
            kind, rng.uniform(0.045, 0.06))),
        # span for a fuselage of length 1. A propeller plane's and a biplane's wings are long for
        # their fuselage: length / span in published specifications, propeller monoplanes
        # Piper J-3 Cub 6.8/10.7 m = 0.64, DC-3 19.7/29.0 = 0.68, Cessna 172 8.3/11.0 = 0.75,
        # Spitfire 9.1/11.2 = 0.81, P-51 9.8/11.3 = 0.87; biplanes Curtiss JN-4 8.3/13.3 = 0.63,
        # Sopwith Camel 5.7/8.5 = 0.67, SPAD S.XIII 6.25/8.25 = 0.76, Fokker D.VII 6.95/8.9 = 0.78,
        # Tiger Moth 7.3/8.9 = 0.82; airliners about 1.0-1.1 (A320 37.6/35.8), fighters 1.5 (F-16
        # 15.1/9.96). The first library drew both at 0.9-1.2 and 0.8-1.0 (length / span 0.83-1.2):
        # planes of a fighter's proportions (issue 23). Same draws as before, scaled.
        "span": _r({"jet": rng.uniform(0.6, 0.8), "glider": rng.uniform(1.4, 1.8), "bizjet": rng.uniform(0.75, 0.95),
                    "biplane": rng.uniform(1.05, 1.45)}.get(kind, rng.uniform(0.9, 1.2) * (1.25 if kind == "propeller"
                                                                                          else 1.0))),
        "sweep_deg": _r(rng.uniform(20, 35) if kind not in ("propeller", "glider", "biplane") else rng.uniform(0, 8)),
        "root_chord": _r({"jet": rng.uniform(0.3, 0.4), "glider": rng.uniform(0.08, 0.11)}.get(
            kind, rng.uniform(0.18, 0.24))),
        "taper": _r(rng.uniform(0.25, 0.4)),
        "wing_y": _r(rng.uniform(-0.08, 0.02)),
        "high_wing": bool((kind == "propeller" and rng.uniform() < 0.6) or kind == "glider"),
        "engines": int({"airliner": _pick(rng, [2, 2, 4]), "propeller": 2, "bizjet": 2}.get(kind, 0)),
        "tail_colour": _r(list(_pick(rng, PAINTS))),
        "body_colour": _r(list(_pick(rng, [(0.93, 0.93, 0.93), (0.90, 0.90, 0.92), (0.7, 0.72, 0.75)]))),
    }


def build_aeroplane(p) -> Model:
    if p["kind"] == "biplane":
        return _biplane(p)
    m = Model("aeroplane", p)
    body = m.colour("body", p["body_colour"], 0.5, 80.0)
    tail = m.colour("tail", p["tail_colour"], 0.5, 80.0)
    rf = p["fuselage_radius"]
    L = 1.0
    # fuselage along y, nose at -y, tail cone raised
    profile = [(-0.5, 0.05, 0.0), (-0.48, 0.45, -0.1), (-0.45, 0.75, -0.08), (-0.4, 0.95, 0.0), (-0.32, 1.0, 0.0),
               (0.22, 1.0, 0.0), (0.35, 0.75, 0.25), (0.46, 0.4, 0.55), (0.5, 0.15, 0.7)]
    rings = [circle([0.0, y * L, z * rf], [0.0, 1.0, 0.0], f * rf, 20) for y, f, z in profile]
    m.add(loft(rings, body, smooth_along=True))
    m.add(box([0.0, -0.445, rf * 0.35], [rf * 1.1, 0.03, rf * 0.3], "glass"))  # cockpit windows
    m.add_pair(box([rf * 0.96, 0.0, rf * 0.3], [0.01, 0.5, rf * 0.12], "glass"))  # cabin window band
    # wings: swept trapezoids on the right, mirrored to the left
    s = p["span"] / 2
    sweep = np.tan(np.radians(p["sweep_deg"]))
    cr, ct = p["root_chord"], p["root_chord"] * p["taper"]
    zw = rf * (0.7 if p["high_wing"] else -0.55)
    yl = p["wing_y"]
    dihedral = 0.06 * s if not p["high_wing"] else -0.02 * s
    wing = [[0.0, yl + cr, zw], [0.0, yl, zw], [s, yl + s * sweep, zw + dihedral], [s, yl + s * sweep + ct, zw + dihedral]]
    m.add_pair(panel(wing, 0.018, body))
    # tail plane and fin
    st, ht = s * 0.35, 0.16
    ty = 0.38
    t_tail = p["kind"] in ("glider", "bizjet")
    zt = rf * 0.7 + ht if t_tail else rf * 0.45  # a T-tail's tailplane sits on top of the fin
    tailplane = [[0.0, ty + 0.1, zt], [0.0, ty, zt], [st, ty + st * sweep + 0.05, zt + rf * 0.05],
                 [st, ty + st * sweep + 0.1, zt + rf * 0.05]]
    m.add_pair(panel(tailplane, 0.012, body))
    fin = [[0.0, 0.5, rf * 0.7], [0.0, 0.47, rf * 0.7 + ht], [0.0, 0.41, rf * 0.7 + ht], [0.0, 0.3, rf * 0.7]]
    m.add(panel(fin, 0.012, tail))
    if p["kind"] == "bizjet":  # two engines on pylons at the rear fuselage
        m.add_pair(cylinder([rf * 1.9, 0.18, rf * 0.5], [rf * 1.9, 0.33, rf * 0.5], rf * 0.55, "darkmetal", 16, rf * 0.45))
        m.add_pair(box([rf * 1.3, 0.26, rf * 0.5], [rf * 1.0, 0.06, 0.008], body))
    # engines under the wings (or propellers on a straight wing)
    n_side = p["engines"] // 2 if p["kind"] != "bizjet" else 0
    for k in range(n_side):
        x = s * (0.33 + 0.3 * k)
        y = yl + x * sweep - 0.05
        z = zw + dihedral * x / s - rf * 0.55
        if p["kind"] == "propeller":
            z = zw + dihedral * x / s
            m.add_pair(cylinder([x, y - 0.08, z], [x, y + 0.12, z], rf * 0.35, body, 16, rf * 0.25))
            m.add_pair(box([x, y - 0.085, z], [0.16, 0.008, 0.02], "black"))
            m.add_pair(box([x, y - 0.085, z], [0.02, 0.008, 0.16], "black"))
        else:
            m.add_pair(cylinder([x, y - 0.08, z], [x, y + 0.06, z], rf * 0.5, "darkmetal", 16, rf * 0.4))
            m.add_pair(cylinder([x, y - 0.081, z], [x, y - 0.075, z], rf * 0.42, "black", 16))
    if p["kind"] == "jet":  # a fighter-style jet: intakes and a canopy instead of engines on the wings
        m.add(ellipsoid([0.0, -0.34, rf * 0.85], [rf * 0.6, 0.09, rf * 0.45], "glass"))
        m.add_pair(cylinder([rf * 0.9, -0.2, -rf * 0.2], [rf * 0.9, 0.1, -rf * 0.2], rf * 0.45, "darkmetal", 14))
    # landing gear
    m.add(cylinder([0.0, -0.4, -rf * 0.9], [0.0, -0.4, -rf * 1.6], 0.004, "metal", 8))
    m.add_pair(cylinder([rf * 0.8, yl + cr * 0.6, -rf * 0.9], [rf * 0.8, yl + cr * 0.6, -rf * 1.6], 0.005, "metal", 8))
    return m


def _biplane(p) -> Model:
    """A biplane, nose at -y: a short fuselage tapering to the tail, a radial engine cowl
    and two-blade propeller at the nose, two straight wings (the upper one ahead of the
    lower, stagger) joined by struts, an open cockpit behind the upper wing, fixed main
    gear with wheels under the nose and a tail skid."""
    m = Model("aeroplane", p)
    body = m.colour("body", p["body_colour"], 0.4, 40.0)
    tail = m.colour("tail", p["tail_colour"], 0.4, 40.0)
    rf = p["fuselage_radius"] * 1.5
    profile = [(-0.42, 0.75, 0.0), (-0.38, 1.0, 0.0), (-0.1, 1.0, 0.1), (0.2, 0.6, 0.35), (0.42, 0.2, 0.6)]
    m.add(loft([circle([0.0, y, z * rf], [0.0, 1.0, 0.0], f * rf, 16) for y, f, z in profile], body, smooth_along=True))
    m.add(cylinder([0.0, -0.45, 0.0], [0.0, -0.39, 0.0], rf * 1.05, "darkmetal", 16, rf * 0.95))  # engine cowl
    m.add(box([0.0, -0.46, 0.0], [rf * 3.6, 0.008, rf * 0.3], "black"))  # two-blade propeller
    m.add(ellipsoid([0.0, -0.465, 0.0], [rf * 0.25, 0.02, rf * 0.25], "metal"))
    m.add(torus([0.0, -0.16, rf * 0.95], [0, 0, 1], rf * 0.45, rf * 0.1, "black", 16, 6))  # cockpit rim
    s, c = p["span"] / 2, p["root_chord"]
    gap = rf * 2.6
    y_up, y_low = p["wing_y"] - 0.3 * c - 0.1, p["wing_y"] - 0.1
    for y, z, span in ((y_up, rf * 0.3 + gap, s), (y_low, -rf * 0.7, s * 0.92)):
        m.add_pair(panel([[0.0, y + c, z], [0.0, y, z], [span, y, z + 0.02 * span], [span, y + c, z + 0.02 * span]],
                         0.016, body))
    for x in (s * 0.45, s * 0.85):  # interplane struts, leaning back from the upper wing's stagger
        for dy in (0.2 * c, 0.8 * c):
            m.add_pair(cylinder([x, y_low + dy, -rf * 0.7], [x, y_up + dy, rf * 0.3 + gap], 0.004, "darkmetal", 6))
    m.add_pair(cylinder([rf * 0.5, y_up + 0.5 * c, rf * 0.9], [rf * 1.4, y_up + 0.5 * c, rf * 0.3 + gap], 0.004,
                        "darkmetal", 6))  # cabane struts
    st = s * 0.4
    m.add_pair(panel([[0.0, 0.44, rf * 0.6], [0.0, 0.33, rf * 0.6], [st, 0.37, rf * 0.6], [st, 0.44, rf * 0.6]],
                     0.01, body))
    m.add(panel([[0.0, 0.46, rf * 0.6], [0.0, 0.43, rf * 0.6 + 0.12], [0.0, 0.38, rf * 0.6 + 0.12],
                 [0.0, 0.32, rf * 0.6]], 0.01, tail))
    yg, zg = y_low - 0.02, -rf * 2.4
    m.add_pair(tube([[rf * 0.4, yg - 0.05, -rf * 0.8], [rf * 1.6, yg, zg], [rf * 0.4, yg + 0.06, -rf * 0.8]], 0.005,
                    "darkmetal", 6))
    m.add(cylinder([-rf * 1.6, yg, zg], [rf * 1.6, yg, zg], 0.004, "darkmetal", 6))  # axle
    m.add_pair(wheel([rf * 1.75, yg, zg], rf * 0.7, rf * 0.35, "rubber", "metal", 16))
    m.add(tube([[0.0, 0.4, rf * 0.2], [0.0, 0.43, -rf * 0.3]], 0.004, "darkmetal", 6))  # tail skid
    return m


# --------------------------------------------------------------------------- #
# boat
# --------------------------------------------------------------------------- #
def _hull_ring(y, width, z_deck, z_keel, z_chine, sheer=0.0) -> np.ndarray:
    """A pentagonal hull section at ``y``, counter-clockwise about +y."""
    half = width / 2
    pts = [[0.0, y, z_deck + sheer], [half, y, z_deck + sheer], [half * 0.85, y, z_chine],
           [0.0, y, z_keel], [-half * 0.85, y, z_chine], [-half, y, z_deck + sheer]]
    return np.asarray(pts)


#: boat kinds: a motorboat (cabin, outboard), a sailboat (mast, main and jib, keel fin), a
#: ship (superstructure, funnel, cargo hatches), a rowboat (thwarts, oars) and a grey warship,
#: either an aircraft carrier (a flat flight deck the length of the hull, its island on the
#: starboard side) or a destroyer (a gun forward, the bridge, masts and funnel amidships):
#: Pascal3D+'s boats are sail, motor and rowing boats and ships. The warship was added
#: (issue 23) after the development set's aircraft carrier (../shared/reference/real_cad)
#: failed at 117-122 degrees with no flat-decked ship in the library: a lever chosen from
#: that set.
#: Starboard is the ship's own right: facing its bow (-y) with z up, that is -x. (The first
#: carriers had the island at +x and 5-20% of the length aft of midships; the real carrier, whose
#: island is at -x and 7% forward of midships, was then read at its half turn in 45% of its
#: renders: docs/synthetic-to-real.md.) Real carriers put the island from a little forward of
#: midships to well aft, so the library draws it anywhere in that range.
#: Three kinds more (issue 23), after six real boats of another collection (Quaternius' CC0 ship
#: pack: an open boat, a sailing dinghy, a cruise ship, an inflatable, a galleon, a longship) were
#: read at 65-121 degrees while the library's own boats in one colour were read at 21.5
#: (docs/synthetic-to-real.md, "Why a ferry, an inflatable and a tall ship"): a passenger ship
#: or ferry (decks of windows stepping back from the bow over most of the length, funnels aft),
#: an inflatable (a U of tubes round a rounded bow, open at the stern over a transom and its
#: outboard) and a tall ship (high sides, a stern castle, two or three masts of square sails, a
#: bowsprit). Photos of boats (Pascal3D+'s PASCAL VOC and ImageNet boats) show all three; the
#: small boats' beam now reaches half their length, as dinghies' does.
#: The warship is listed twice (stop 53): with it once, 6 of the 100 boats were carriers, 4 of
#: them in training (about 200 of a boat's 4000 renders), and the development set's carrier
#: was read from the wrong end in most of its back-quarter renders; twice, about 15 carriers
#: of 100, 11 in training (stop 43 drew this count with another deck outline at the same time).
#: With make transfer's 3 x 333 main steps, over training seeds 0-2 the carrier read 78.5 / 76.0
#: pooled at the prior / every azimuth against 123.7 / 102.9 with the warship once, and the
#: real-CAD means 23.40 / 22.83 against 29.35 / 26.52 (benchmarks/results/transfer.md,
#: transfer_carriers_seed{1,2}.md; docs/synthetic-to-real.md, "More carriers with a third more steps").
BOAT_KINDS = ["motorboat", "sailboat", "ship", "rowboat", "warship", "warship", "ferry", "inflatable", "tallship"]
#: ships (a ship's hull: raked stem, deep forefoot, the run rising to a transom), not small boats
SHIP_KINDS = ("ship", "warship", "ferry", "tallship")
#: warship greys (the hull; the superstructure is the same grey a little lighter)
NAVY_GREYS = [(0.42, 0.45, 0.48), (0.55, 0.57, 0.6), (0.35, 0.37, 0.4), (0.62, 0.63, 0.64)]


def sample_boat(rng) -> dict:
    kind = _pick(rng, BOAT_KINDS)
    # beam / length: a cargo ship 1/6-1/5, a destroyer 1/8-1/6, a ferry 1/6-1/4.5, a tall ship
    # 1/4.5-1/3.3, a rowing dinghy 1/2.9-1/2 (Quaternius' open boat: 1/1.9), an inflatable 1/2.5-1/2
    beam = {"ship": rng.uniform(0.16, 0.2), "rowboat": rng.uniform(0.35, 0.5),
            "warship": rng.uniform(0.13, 0.17), "ferry": rng.uniform(0.16, 0.22),
            "tallship": rng.uniform(0.22, 0.3), "inflatable": rng.uniform(0.4, 0.5)}.get(kind, rng.uniform(0.28, 0.4))
    params = {
        "kind": kind,
        "beam": _r(beam),
        "depth": _r(rng.uniform(0.12, 0.18) if kind not in SHIP_KINDS else
                    rng.uniform(0.16, 0.22) if kind == "tallship" else rng.uniform(0.1, 0.14)),
        "bow_frac": _r(rng.uniform(0.25, 0.4)),
        "hull_colour": _r(list(_pick(rng, [(0.92, 0.92, 0.92), (0.70, 0.10, 0.10), (0.10, 0.20, 0.45),
                                           (0.15, 0.15, 0.15), (0.20, 0.45, 0.30)]))),
        "cabin_frac": _r(rng.uniform(0.25, 0.4)),
        "wood": _r(list(_pick(rng, WOODS))),
    }
    if kind == "warship":  # drawn last: the other kinds draw what they drew before (a fifth kind changes which boat is which)
        params |= {"form": "carrier" if rng.uniform() < 0.5 else "destroyer",
                   "hull_colour": _r(list(_pick(rng, NAVY_GREYS))),
                   "island_frac": _r(rng.uniform(0.4, 0.7))}
        # a carrier's proportions (drawn after the others): its flight deck is 1/8 to 1/4 of its
        # length wide (Essex class 263 x 32.9 m: 1/8; Nimitz, with its angled deck, 333 x 76.8 m:
        # 1/4.3) and 1.15-1.2 times the hull's beam (Essex: 32.9 / 28.3 m at the waterline); its
        # profile is low, keel to flight deck about a tenth of the length. The first carriers'
        # decks were 1/4-1/5 of the length wide and their hulls 1/6-1/8 deep (issue 23).
        deck_ratio, low = rng.uniform(4.3, 8.3), rng.uniform(0.65, 0.8)
        if params["form"] == "carrier":
            # the depth at most 0.098 of the length, so that keel to flight deck (1.22 depths and
            # the deck plate) stays within an eighth of it: with the warship listed twice a drawn
            # carrier reached 0.136
            params |= {"deck_width": _r(1.0 / deck_ratio), "beam": _r(1.0 / deck_ratio / 1.18),
                       "depth": _r(min(params["depth"] * low, 0.098))}
    if kind == "ferry":  # 2-4 decks of windows, each deck 0.45-0.65 hull depths high; 1-2 funnels
        params |= {"decks": int(rng.integers(2, 5)), "deck_height": _r(rng.uniform(0.45, 0.65)),
                   "superstructure_from": _r(rng.uniform(0.12, 0.25)), "funnels": int(rng.integers(1, 3)),
                   "superstructure_colour": _r(list(_pick(rng, [(0.95, 0.95, 0.95), (0.9, 0.9, 0.86), (0.75, 0.77, 0.8)])))}
    elif kind == "inflatable":  # tubes of 0.07-0.1 of the length in radius (Quaternius' 0.09)
        params |= {"tube_radius": _r(rng.uniform(0.07, 0.1))}
    elif kind == "tallship":  # 2-3 masts of 2-3 square sails, 0.55-0.8 of the length high
        params |= {"masts": int(rng.integers(2, 4)), "sails_per_mast": int(rng.integers(2, 4)),
                   "mast_height": _r(rng.uniform(0.55, 0.8)), "hull_colour": _r(list(_pick(rng, WOODS + [(0.12, 0.12, 0.12)])))}
    if kind in SHIP_KINDS:  # drawn last, so the small boats keep their draws
        # A ship's hull, not a planing boat's (issue 23): the stem rakes forward from a deep
        # forefoot (its head 0.3-0.9 depths ahead of its foot: 15-40 degree rakes, cargo ships to
        # destroyers), the keel runs level to the stern's last 15-30% of the length, then rises
        # (the run, to the propellers) to a transom 0.4-0.65 of the depth above it. A carrier's
        # flight deck overhangs the hull at both ends: Essex class 266 m deck on a 250 m
        # waterline, the bow's overhang the larger. Chosen after the development set's carrier
        # (../shared/reference/real_cad) was read at its half turn in 39-55% of its renders:
        # the library's boats all had the motorboat's profile, a long rising bow and a square
        # transom at the keel, which is a ship's profile turned end for end.
        params |= {"stem_rake": _r(rng.uniform(0.3, 0.9)), "run": _r(rng.uniform(0.15, 0.3)),
                   "transom": _r(rng.uniform(0.4, 0.65))}
        if params.get("form") == "carrier":
            params |= {"bow_overhang": _r(rng.uniform(0.03, 0.08)), "stern_overhang": _r(rng.uniform(0.01, 0.04))}
    return params


def _ship_hull(p, L: float, B: float, D: float, zd: float, zc: float) -> list[np.ndarray]:
    """A ship's hull sections, bow (-y) to stern (+y): the raked stem from its head to a deep
    forefoot, the full sections, the run rising aft to the transom (see ``sample_boat``)."""
    y0 = -L / 2 + L * p.get("bow_overhang", 0.0)
    y1 = L / 2 - L * p.get("stern_overhang", 0.0)
    length = y1 - y0
    yb = y0 + length * p["bow_frac"]
    y_run = y1 - length * p["run"]
    zt, zf = D * p["transom"], D * 0.03  # the transom's and the forefoot's keel heights
    return [
        _hull_ring(y0, 0.01, zd, zd * 0.7, zd * 0.85, sheer=D * 0.2),
        _hull_ring(y0 + D * p["stem_rake"], B * 0.3, zd, zf, max(zc, zf + D * 0.2), sheer=D * 0.15),
        _hull_ring(yb, B, zd, 0.0, zc),
        _hull_ring(y_run, B, zd, 0.0, zc),
        _hull_ring((y_run + y1) / 2, B * 0.97, zd, zt * 0.3, max(zc, zt * 0.3 + D * 0.15)),
        _hull_ring(y1, B * 0.85, zd, zt, max(zc, zt + D * 0.15)),
    ]


def build_boat(p) -> Model:
    m = Model("boat", p)
    hull = m.colour("hull", p["hull_colour"], 0.5, 60.0)
    wood = m.colour("wood", p["wood"], 0.1, 10.0)
    B, D = p["beam"], p["depth"]
    L = 1.0
    zk, zc, zd = 0.0, D * 0.45, D
    yb = -L / 2 + L * p["bow_frac"]
    if p["kind"] == "inflatable":
        return _inflatable(m, p, hull, wood)
    if "stem_rake" in p:  # a ship's hull (SHIP_KINDS)
        rings = _ship_hull(p, L, B, D, zd, zc)
    else:  # a small boat's planing hull: the bow rising from the keel, a square transom
        rings = [
            _hull_ring(-L / 2, 0.01, zd, zd * 0.55, zd * 0.8, sheer=D * 0.25),
            _hull_ring(-L / 2 + L * p["bow_frac"] * 0.35, B * 0.6, zd, zk + D * 0.15, zc + D * 0.1, sheer=D * 0.12),
            _hull_ring(yb, B, zd, zk, zc),
            _hull_ring(L / 2 - 0.05, B * 0.95, zd, zk + D * 0.08, zc),
            _hull_ring(L / 2, B * 0.9, zd, zk + D * 0.25, zc),
        ]
    m.add(loft(rings, hull))
    m.add(box([0.0, 0.05, zd + 0.004], [B * 0.8, L * 0.7, 0.008], wood if p["kind"] != "warship" else hull))  # deck
    kind = p["kind"]
    cab_l = L * p["cabin_frac"]
    if kind == "motorboat":
        yc = 0.02
        m.add(box([0.0, yc, zd + D * 0.35], [B * 0.6, cab_l, D * 0.7], "white"))
        m.add(panel([[B * 0.3, yc - cab_l / 2, zd + D * 0.7], [-B * 0.3, yc - cab_l / 2, zd + D * 0.7],
                     [-B * 0.28, yc - cab_l / 2 + D * 0.5, zd + D * 1.1], [B * 0.28, yc - cab_l / 2 + D * 0.5, zd + D * 1.1]][::-1],
                    0.008, "glass"))
        m.add_pair(box([B * 0.3 + 0.002, yc, zd + D * 0.5], [0.004, cab_l * 0.7, D * 0.25], "glass"))
        m.add(box([0.0, L / 2 + 0.02, zd * 0.7], [B * 0.3, 0.06, D * 0.5], "darkmetal"))  # outboard
    elif kind == "sailboat":
        ym = yb - 0.02
        mast_h = L * 1.1
        m.add(box([0.0, 0.1, zd + D * 0.25], [B * 0.5, cab_l, D * 0.5], "white"))
        m.add(cylinder([0.0, ym, zd], [0.0, ym, zd + mast_h], 0.006, "metal", 10))
        m.add(cylinder([0.0, ym, zd + 0.08], [0.0, ym + L * 0.45, zd + 0.08], 0.005, "metal", 10))  # boom
        m.add(panel([[0.0, ym + 0.01, zd + 0.09], [0.0, ym + L * 0.44, zd + 0.09], [0.0, ym + 0.01, zd + mast_h * 0.95]],
                    0.004, "sail"))
        m.add(panel([[0.0, -L / 2 + 0.02, zd + D * 0.3], [0.0, ym - 0.01, zd + 0.05], [0.0, ym - 0.01, zd + mast_h * 0.8]],
                    0.004, "sail"))
        m.add(box([0.0, 0.05, -D * 0.6], [0.01, L * 0.2, D * 1.2], hull))  # keel fin
    elif kind == "ship":
        m.add(box([0.0, 0.15, zd + D * 0.4], [B * 0.75, L * 0.25, D * 0.8], "white"))
        m.add(box([0.0, 0.12, zd + D * 1.0], [B * 0.65, L * 0.14, D * 0.45], "white"))
        m.add(box([0.0, 0.06, zd + D * 1.0], [B * 0.66, 0.004, D * 0.15], "glass"))
        m.add(cylinder([0.0, 0.25, zd + D * 0.8], [0.0, 0.25, zd + D * 1.9], B * 0.14, hull, 14))  # funnel
        m.add_pair(box([B / 2 + 0.001, 0.15, zd + D * 0.5], [0.003, L * 0.22, D * 0.12], "glass"))
        for y in (-0.25, -0.12):
            m.add(box([0.0, y, zd + D * 0.25], [B * 0.5, 0.06, D * 0.5], "darkmetal"))  # cargo hatches
    elif kind == "warship":
        grey = m.colour("superstructure", [min(1.0, c * 1.08) for c in p["hull_colour"]], 0.3, 30.0)
        if p["form"] == "carrier":
            # the flight deck overhangs the hull on both sides and narrows to the bow (-y); the island
            # stands at its starboard edge (-x, the ship's own right)
            deck_w = p.get("deck_width", B * 1.5)

            def deck(w, ys, z):  # counter-clockwise seen from above
                return [[w / 2, ys[0], z], [-w / 2, ys[0], z], [-w / 2, ys[1], z], [-w / 4, ys[2], z],
                        [w / 4, ys[2], z], [w / 2, ys[1], z]]

            m.add(panel(deck(deck_w, (L * 0.5, -L * 0.22, -L * 0.5), zd + D * 0.12), D * 0.2, grey))
            m.add(panel(deck(deck_w * 0.97, (L * 0.49, -L * 0.22, -L * 0.49), zd + D * 0.224), 0.004, "darkmetal"))
            yi = -L / 2 + L * p["island_frac"]
            xi = -(deck_w / 2 - B * 0.12)
            m.add(box([xi, yi, zd + D * 0.75], [B * 0.2, L * 0.12, D * 1.0], grey))
            m.add(box([xi + B * 0.101, yi - L * 0.03, zd + D * 1.05], [0.004, L * 0.05, D * 0.15], "glass"))
            m.add(cylinder([xi, yi, zd + D * 1.25], [xi, yi, zd + D * 2.1], 0.004, "metal", 8))  # mast
        else:
            m.add(box([0.0, -0.05, zd + D * 0.45], [B * 0.7, L * 0.22, D * 0.9], grey))  # bridge block
            m.add(box([0.0, -0.13, zd + D * 0.95], [B * 0.6, 0.004, D * 0.15], "glass"))
            m.add(box([0.0, 0.18, zd + D * 0.35], [B * 0.6, L * 0.18, D * 0.7], grey))  # aft deckhouse
            m.add(cylinder([0.0, 0.08, zd + D * 0.6], [0.0, 0.08, zd + D * 1.5], B * 0.16, grey, 12))  # funnel
            m.add(cylinder([0.0, -0.02, zd + D * 0.9], [0.0, -0.02, zd + D * 2.4], 0.005, "metal", 8))  # mast
            m.add(cylinder([0.0, -0.3, zd], [0.0, -0.3, zd + D * 0.3], B * 0.22, grey, 14))  # gun turret
            m.add(cylinder([0.0, -0.3, zd + D * 0.18], [0.0, -0.42, zd + D * 0.22], 0.006, "darkmetal", 8))  # barrel
    elif kind == "ferry":
        # decks of windows from superstructure_from of the length behind the bow to near the
        # stern, each one higher stepping back 4% of the length at the front and 2% aft; the
        # bridge's windows face forward on the top deck; the funnels stand aft of midships
        sup = m.colour("superstructure", p["superstructure_colour"], 0.3, 30.0)
        h = D * p["deck_height"]
        for i in range(p["decks"]):
            ya, yb = -L / 2 + L * (p["superstructure_from"] + 0.04 * i), L / 2 - L * (0.06 + 0.02 * i)
            w, zc_i = B * (0.9 - 0.06 * i), zd + h * (i + 0.5)
            m.add(box([0.0, (ya + yb) / 2, zc_i], [w, yb - ya, h], sup))
            m.add_pair(box([w / 2 + 0.001, (ya + yb) / 2, zc_i + h * 0.08], [0.003, (yb - ya) * 0.92, h * 0.32], "glass"))
        m.add(box([0.0, ya - 0.001, zc_i + h * 0.08], [w * 0.85, 0.003, h * 0.32], "glass"))  # the bridge
        top = zd + h * p["decks"]
        for f in range(p["funnels"]):
            yf = -L / 2 + L * (0.62 + 0.13 * f)
            m.add(cylinder([0.0, yf, top - 0.005], [0.0, yf, top + D * 0.7], B * 0.13, hull, 14))
    elif kind == "tallship":
        # a stern castle and a forecastle; masts fore (0.28 of the length), main (0.47) and, with
        # three, mizzen (0.66); square sails across the ship, narrower up the mast; a bowsprit
        m.add(box([0.0, L / 2 - L * 0.1, zd + D * 0.35], [B * 0.85, L * 0.2, D * 0.7], wood))
        m.add(box([0.0, -L / 2 + L * 0.2, zd + D * 0.15], [B * 0.7, L * 0.12, D * 0.3], wood))
        ys, main = ([0.28, 0.47, 0.66], 1) if p["masts"] == 3 else ([0.3, 0.58], 0)
        for j, f in enumerate(ys):
            ym = -L / 2 + L * f
            hm = L * p["mast_height"] * (1.0 if j == main else 0.88)
            m.add(cylinder([0.0, ym, zd], [0.0, ym, zd + hm], 0.007, wood, 10))
            n = p["sails_per_mast"]
            for k in range(n):
                z0, z1 = zd + D * 0.6 + (hm - D * 0.6) * k / n, zd + D * 0.6 + (hm - D * 0.6) * (k + 0.9) / n
                w0, w1 = B * (1.9 - 0.35 * k), B * (1.9 - 0.35 * (k + 0.9))
                m.add(panel([[-w0 / 2, ym + 0.012, z0], [w0 / 2, ym + 0.012, z0], [w1 / 2, ym + 0.012, z1],
                             [-w1 / 2, ym + 0.012, z1]], 0.004, "sail"))
        m.add(cylinder([0.0, -L / 2 + 0.01, zd + D * 0.2], [0.0, -L / 2 - L * 0.14, zd + D * 0.9], 0.006, wood, 8))
    else:  # rowboat: thwarts and oars
        for y in (-0.15, 0.05, 0.3):
            m.add(box([0.0, y, zd * 0.75], [B * 0.85, 0.05, 0.01], wood))
        m.add_pair(tube([[B * 0.45, 0.05, zd + 0.01], [B * 1.1, 0.1, zd - 0.02]], 0.005, wood))
    return m


def _inflatable(m: Model, p: dict, hull: str, wood: str) -> Model:
    """An inflatable: a U of tubes (``tube_radius`` of the length) round a rounded bow (-y),
    its two ends running past a transom at the stern (+y) that carries an outboard; a floor
    and a thwart inside. Keel (the tubes' bottom) at z = 0."""
    B, r, L = p["beam"], p["tube_radius"], 1.0
    half = B / 2 - r  # the tubes' centre lines
    yc = -L / 2 + B / 2  # the bow semicircle's centre
    bow = [[half * np.cos(a), yc - half * np.sin(a), r] for a in np.linspace(0.0, np.pi, 9)]
    m.add(tube([[half, L / 2, r]] + bow + [[-half, L / 2, r]], r, hull))
    yt = L / 2 - 1.3 * r
    m.add(box([0.0, (yc + yt) / 2, r * 0.3], [2 * half, yt - yc, r * 0.3], wood))  # the floor
    m.add(box([0.0, 0.02, r * 1.3], [2 * half, 0.06, 0.02], wood))  # a thwart
    m.add(box([0.0, yt, r * 1.1], [2 * half, 0.02, r * 1.6], wood))  # the transom
    m.add(box([0.0, yt + 0.04, r * 1.4], [B * 0.16, 0.06, r * 2.4], "darkmetal"))  # the outboard
    return m


# --------------------------------------------------------------------------- #
# bicycle
# --------------------------------------------------------------------------- #
#: bicycle kinds: a road bike (drop bars, thin tyres), a city bike (mudguards, upright
#: bar), a mountain bike (thick tyres, sloping top tube) and a children's bicycle (small
#: wheels, high riser bar, stabilisers at the rear wheel); Pascal3D+'s bicycle subtypes
#: hold road, mountain and children's bicycles (issue 23)
BICYCLE_KINDS = ["road", "city", "mountain", "child"]


def sample_bicycle(rng) -> dict:
    kind = _pick(rng, BICYCLE_KINDS)
    child = kind == "child"
    return {
        "kind": kind,
        "wheel_radius": _r(rng.uniform(0.2, 0.24) if child else
                           rng.uniform(0.33, 0.35) if kind != "mountain" else rng.uniform(0.31, 0.34)),
        "wheelbase": _r(rng.uniform(0.66, 0.76) if child else rng.uniform(0.98, 1.08)),
        "frame_size": _r(rng.uniform(0.28, 0.34) if child else rng.uniform(0.5, 0.6)),
        "tube_radius": _r(rng.uniform(0.014, 0.018) if kind not in ("mountain", "child") else rng.uniform(0.018, 0.024)),
        "top_tube_drop": _r(rng.uniform(0.0, 0.05) if kind == "road" else rng.uniform(0.08, 0.25)),
        "tyre_radius": _r({"road": 0.013, "city": 0.02}.get(kind, 0.028)),
        "frame_colour": _r(list(_pick(rng, PAINTS))),
    }


def build_bicycle(p) -> Model:
    m = Model("bicycle", p)
    frame = m.colour("frame", p["frame_colour"], 0.6, 80.0)
    rw, wb, fs, tr = p["wheel_radius"], p["wheelbase"], p["frame_size"], p["tube_radius"]
    front = np.array([0.0, -wb / 2, rw])
    rear = np.array([0.0, wb / 2, rw])
    child = p["kind"] == "child"
    # a child's bicycle: the adult geometry scaled to its wheelbase, the head tube high
    k = wb / 1.03 if child else 1.0
    bb = np.array([0.0, wb / 2 - 0.42 * k, 0.29 * rw / 0.34 if child else 0.29])
    seat_top = bb + np.array([0.0, 0.2 * fs / 0.55, fs])
    head_top = np.array([0.0, -wb / 2 + 0.17 * k, (fs + 0.3 - p["top_tube_drop"] * 0.2) * (1.25 * k if child else 1.0)])
    head_bot = head_top + np.array([0.0, -0.05, -0.16])
    for centre in (front, rear):
        m.add(torus(centre, [1, 0, 0], rw - p["tyre_radius"], p["tyre_radius"], "rubber", 36, 8))
        m.add(torus(centre, [1, 0, 0], rw - 2.2 * p["tyre_radius"] - 0.01, 0.01, "metal", 36, 6))
        m.add(cylinder(centre - [0.05, 0, 0], centre + [0.05, 0, 0], 0.02, "metal", 10))
        for k in range(8):  # spokes
            a = k * np.pi / 4
            rim = centre + (rw - 2.2 * p["tyre_radius"] - 0.01) * np.array([0.0, np.cos(a), np.sin(a)])
            m.add(cylinder(centre + [0.02 * (-1) ** k, 0, 0], rim, 0.002, "metal", 4))
    top_mid = seat_top + np.array([0.0, 0.0, -p["top_tube_drop"]])
    m.add(tube([top_mid, head_top], tr, frame))
    m.add(tube([bb, head_bot], tr * 1.2, frame))
    m.add(tube([bb, seat_top], tr, frame))
    m.add(tube([head_bot, head_top], tr * 1.3, frame))
    for side in (1.0, -1.0):
        off = np.array([0.05 * side, 0.0, 0.0])
        m.add(tube([bb + off * 0.4, rear + off], tr * 0.7, frame))  # chain stays
        m.add(tube([seat_top - [0, 0, 0.04], rear + off], tr * 0.7, frame))  # seat stays
        m.add(tube([head_bot + off * 0.5, front + off], tr * 0.8, frame))  # fork
    post = seat_top + np.array([0.0, 0.03, 0.12])
    m.add(cylinder(seat_top, post, tr * 0.7, "metal", 10))
    m.add(ellipsoid(post + [0, 0.02, 0.02], [0.07, 0.13, 0.03], "black"))
    stem = head_top + np.array([0.0, -0.08, 0.05])
    m.add(tube([head_top, stem], tr * 0.8, "metal"))
    if child:  # a riser bar well above the saddle, and stabilisers beside the rear wheel
        stem = stem + np.array([0.0, 0.03, 0.08])
        m.add(tube([head_top, stem], tr * 0.8, "metal"))
        m.add(cylinder(stem - [0.2, 0, 0], stem + [0.2, 0, 0], 0.012, "metal", 10))
        m.add_pair(cylinder(stem + [0.14, 0, 0], stem + [0.2, 0, 0], 0.02, "black", 10))
        m.add_pair(tube([rear + [0.05, 0, 0], rear + [0.16, 0.02, -rw * 0.45], [0.17, rear[1] + 0.02, 0.07]], 0.008, "metal"))
        m.add_pair(wheel([0.18, rear[1] + 0.02, 0.07], 0.07, 0.025, "rubber", "white", 16))
    elif p["kind"] == "road":
        m.add(cylinder(stem - [0.21, 0, 0], stem + [0.21, 0, 0], 0.012, "black", 10))
        m.add_pair(tube([[0.2, stem[1], stem[2]], [0.2, stem[1] - 0.08, stem[2] - 0.04], [0.2, stem[1] - 0.02, stem[2] - 0.13]], 0.011, "black"))
    else:
        bar = stem + np.array([0.0, 0.06 if p["kind"] == "city" else 0.0, 0.04])
        m.add(cylinder(bar - [0.3, 0, 0], bar + [0.3, 0, 0], 0.012, "metal", 10))
        m.add_pair(cylinder(bar + [0.22, 0, 0], bar + [0.3, 0, 0], 0.018, "black", 10))
    # drivetrain: chainring, cranks and pedals (on the right, as on a real bicycle)
    m.add(torus(bb + [0.06, 0, 0], [1, 0, 0], 0.09, 0.008, "darkmetal", 24, 6))
    m.add(cylinder(bb - [0.07, 0, 0], bb + [0.07, 0, 0], 0.025, "darkmetal", 10))
    for side, ang in ((1.0, 0.4), (-1.0, 0.4 + np.pi)):
        end = bb + np.array([0.08 * side, 0.17 * np.cos(ang), 0.17 * np.sin(ang)])
        m.add(tube([bb + [0.07 * side, 0, 0], end], 0.01, "darkmetal"))
        m.add(box(end + [0.04 * side, 0, 0], [0.08, 0.06, 0.02], "black"))
    if p["kind"] == "city":  # mudguards
        for centre in (front, rear):
            arc = [centre + (rw + 0.03) * np.array([0.0, np.cos(a), np.sin(a)]) for a in np.linspace(0.3, 2.6, 7)]
            m.add(tube(arc, 0.012, frame))
    return m


# --------------------------------------------------------------------------- #
# motorbike
# --------------------------------------------------------------------------- #
#: motorbike kinds: a sport bike (fairing), a cruiser (long rake and wheelbase), a naked
#: bike and a scooter (small wheels, step-through floor): Pascal3D+'s sport bikes,
#: cruisers and scooters
MOTORBIKE_KINDS = ["sport", "cruiser", "naked", "scooter"]


def sample_motorbike(rng) -> dict:
    kind = _pick(rng, MOTORBIKE_KINDS)
    return {
        "kind": kind,
        "wheel_radius": _r(rng.uniform(0.3, 0.34) if kind != "scooter" else rng.uniform(0.22, 0.26)),
        "wheelbase": _r(rng.uniform(1.35, 1.5) if kind != "cruiser" else rng.uniform(1.55, 1.7)),
        "tyre_radius": _r(rng.uniform(0.055, 0.07)),
        "fork_rake_deg": _r(rng.uniform(22, 27) if kind != "cruiser" else rng.uniform(30, 36)),
        "paint": _r(list(_pick(rng, PAINTS))),
    }


def build_motorbike(p) -> Model:
    m = Model("motorbike", p)
    paint = m.colour("paint", p["paint"], 0.7, 100.0)
    rw, wb, tyr = p["wheel_radius"], p["wheelbase"], p["tyre_radius"]
    front = np.array([0.0, -wb / 2, rw])
    rear = np.array([0.0, wb / 2, rw])
    for centre in (front, rear):
        m.add(torus(centre, [1, 0, 0], rw - tyr, tyr, "rubber", 36, 10))
        m.add(cylinder(centre - [0.04, 0, 0], centre + [0.04, 0, 0], rw - 1.5 * tyr, "darkmetal", 24))
        m.add(cylinder(centre - [0.06, 0, 0], centre + [0.06, 0, 0], 0.05, "metal", 12))
    rake = np.radians(p["fork_rake_deg"])
    head = front + np.array([0.0, np.sin(rake), np.cos(rake)]) * (0.75 if p["kind"] != "scooter" else 0.7)
    m.add_pair(tube([front + [0.08, 0, 0], head + [0.08, 0, 0]], 0.022, "metal"))
    m.add(box(head + [0, 0.0, 0.02], [0.2, 0.08, 0.06], "darkmetal"))
    bar_y = head[1] + 0.08
    m.add(cylinder([-0.36, bar_y, head[2] + 0.08], [0.36, bar_y, head[2] + 0.08], 0.013, "metal", 10))
    m.add_pair(cylinder([0.3, bar_y, head[2] + 0.08], [0.38, bar_y, head[2] + 0.08], 0.02, "black", 10))
    m.add(cylinder(head + [0, -0.06, -0.02], head + [0, -0.12, -0.02], 0.08, "darkmetal", 16, 0.085))
    m.add(cylinder(head + [0, -0.121, -0.02], head + [0, -0.125, -0.02], 0.075, "headlight", 16))
    seat_h = rw + 0.5
    kind = p["kind"]
    if kind == "scooter":
        m.add(loft([rounded_rect_y(front[1] + 0.2, 0.3, rw * 0.6, head[2] - 0.05, 0.1),
                    rounded_rect_y(front[1] + 0.35, 0.34, rw * 0.6, head[2] - 0.15, 0.1)], paint))
        m.add(box([0.0, 0.0, rw * 0.55], [0.3, 0.6, 0.06], "darkmetal"))  # floorboard
        m.add(loft([rounded_rect_y(0.15, 0.34, rw * 0.5, seat_h - 0.1, 0.1),
                    rounded_rect_y(rear[1] + 0.12, 0.26, rw * 0.9, seat_h - 0.15, 0.08)], paint))
        m.add(ellipsoid([0.0, 0.38, seat_h - 0.05], [0.15, 0.3, 0.05], "black"))
    else:
        tank_y = head[1] + 0.3
        m.add(ellipsoid([0.0, tank_y, seat_h + 0.08], [0.16, 0.26, 0.13], paint))
        m.add(ellipsoid([0.0, tank_y + 0.42, seat_h + 0.02], [0.14, 0.28, 0.05], "black"))
        m.add(box([0.0, tank_y + 0.05, rw + 0.1], [0.3, 0.4, 0.34], "darkmetal"))  # engine
        for k in range(3):
            m.add(box([0.0, tank_y + 0.05, rw + 0.06 + 0.1 * k], [0.34, 0.36, 0.02], "metal"))  # fins
        m.add(tube([head + [0, 0.05, -0.05], [0.0, tank_y + 0.5, seat_h - 0.05], rear + [0, -0.05, 0.05]], 0.02, "darkmetal"))
        m.add(box([0.0, rear[1] + 0.1, seat_h - 0.03], [0.18, 0.3, 0.06], paint))  # tail
        m.add(box([0.0, rear[1] + 0.25, seat_h - 0.05], [0.12, 0.04, 0.04], "taillight"))
        if kind == "sport":
            m.add(ellipsoid(head + [0, 0.05, -0.08], [0.22, 0.28, 0.26], paint))
            m.add(ellipsoid(head + [0, 0.03, 0.14], [0.14, 0.06, 0.1], "glass"))
    # exhaust on the right side only, like most bikes; swingarm; fenders
    m.add(tube([[0.12, rear[1] - 0.75, rw - 0.05], [0.17, rear[1] - 0.3, rw - 0.02], [0.17, rear[1] + 0.1, rw + 0.12]], 0.04, "metal"))
    m.add_pair(tube([[0.09, 0.0, rw + 0.05], rear + [0.09, 0, 0]], 0.025, "darkmetal"))
    arc = [front + (rw + 0.04) * np.array([0.0, -np.cos(a), np.sin(a)]) for a in np.linspace(0.6, 2.0, 6)]
    m.add(tube(arc, 0.035, paint))
    return m


# --------------------------------------------------------------------------- #
# bottle
# --------------------------------------------------------------------------- #
#: bottle kinds (solids of revolution): wine, beer, a ridged plastic water bottle, a jar and
#: a soda bottle: Pascal3D+'s wine, water and soda bottles and more
BOTTLE_KINDS = ["wine", "beer", "water", "jar", "soda"]


def sample_bottle(rng) -> dict:
    kind = _pick(rng, BOTTLE_KINDS)
    base = {"wine": (0.26, 0.55, 0.1, 0.3), "beer": (0.28, 0.48, 0.11, 0.26), "water": (0.33, 0.58, 0.14, 0.14),
            "jar": (0.42, 0.7, 0.3, 0.06), "soda": (0.3, 0.5, 0.12, 0.2)}[kind]
    j = rng.uniform(0.9, 1.1, 4)
    return {
        "kind": kind,
        "body_radius": _r(base[0] * j[0]),
        "body_height": _r(base[1] * j[1]),
        "neck_radius": _r(base[2] * j[2]),
        "neck_height": _r(base[3] * j[3]),
        "tint": _r(list(_pick(rng, GLASS_TINTS))),
        "cap": _r(list(_pick(rng, [(0.85, 0.75, 0.20), (0.1, 0.1, 0.1), (0.75, 0.1, 0.1), (0.9, 0.9, 0.9), (0.2, 0.3, 0.7)]))),
        "label": bool(rng.uniform() < 0.6),
        "label_colour": _r(list(_pick(rng, [(0.95, 0.93, 0.85), (0.9, 0.85, 0.3), (0.8, 0.2, 0.2), (0.2, 0.2, 0.5)]))),
    }


def build_bottle(p) -> Model:
    """A solid of revolution: no part breaks the rotational symmetry of a real bottle."""
    m = Model("bottle", p)
    glass = m.colour("bottle_glass", p["tint"], 0.9, 200.0)
    cap = m.colour("cap", p["cap"], 0.5, 60.0)
    rb, hb, rn, hn = p["body_radius"], p["body_height"], p["neck_radius"], p["neck_height"]
    shoulder = 0.12 if p["kind"] != "jar" else 0.04
    profile = [(rb * 0.85, 0.0), (rb, 0.02), (rb, hb), (rb * 0.8, hb + shoulder * 0.5), (rn * 1.15, hb + shoulder),
               (rn, hb + shoulder + hn * 0.3), (rn, hb + shoulder + hn)]
    if p["kind"] == "water":  # ridged plastic bottle
        profile = [(rb * 0.85, 0.0), (rb, 0.02)] + [
            (rb * (0.93 if k % 2 else 1.0), 0.02 + (hb - 0.02) * (k + 1) / 6) for k in range(6)
        ] + profile[3:]
    m.add(lathe(profile, glass, sections=32))
    top = hb + shoulder + hn
    m.add(lathe([(rn * 1.12, top - 0.01), (rn * 1.12, top + 0.05), (rn * 0.5, top + 0.055)], cap, sections=24))
    if p["label"]:
        label = m.colour("label", p["label_colour"], 0.1, 10.0)
        m.add(lathe([(rb * 1.004, hb * 0.25), (rb * 1.004, hb * 0.8)], label, sections=32, smooth=False))
    return m


# --------------------------------------------------------------------------- #
# chair
# --------------------------------------------------------------------------- #
#: chair kinds: a four-legged dining chair with a slat or panel back, a boxy armchair, an
#: office chair on a five-star base, a high stool with a low back, a modern wooden lounge
#: armchair whose curved rail runs from one armrest round the back to the other, a
#: one-piece shell (bucket) seat on four legs or a pedestal, a Windsor chair with a
#: spindle back under a curved top rail, and a low-back wooden armchair (captain's,
#: Hiroshima, Wishbone style): tapered legs, the rear legs rising into raked back posts that
#: hold a low back board barely above the arms, arms on posts continuing the front legs.
#: Dining chairs have arms one time in four.
CHAIR_KINDS = ["dining", "dining", "armchair", "office", "stool_back", "lounge", "lounge", "shell", "windsor",
               "captain", "captain"]


def sample_chair(rng) -> dict:
    kind = _pick(rng, CHAIR_KINDS)
    wide = kind in ("armchair", "lounge", "captain")
    back = {"lounge": (0.22, 0.38), "captain": (0.2, 0.34), "dining": (0.3, 0.5)}.get(kind, (0.38, 0.5))
    return {
        "kind": kind,
        "seat_width": _r(rng.uniform(0.42, 0.5) if not wide else rng.uniform(0.5, 0.62)),
        "seat_depth": _r(rng.uniform(0.4, 0.48) if kind != "lounge" else rng.uniform(0.46, 0.56)),
        "seat_height": _r(rng.uniform(0.43, 0.48) if kind != "lounge" else rng.uniform(0.37, 0.44)),
        "back_height": _r(rng.uniform(*back)),
        "back_tilt": _r(rng.uniform(0.0, 0.08) if kind not in ("lounge", "shell", "captain")
                        else rng.uniform(0.04, 0.14)),
        "slats": int(rng.integers(0, 4)) if kind != "windsor" else int(rng.integers(5, 10)),
        "leg_radius": _r(rng.uniform(0.015, 0.025)),
        "splay": _r(rng.uniform(0.0, 0.06) if kind in ("lounge", "shell", "windsor") else 0.0),
        "arm_height": _r(rng.uniform(0.17, 0.26)),
        "pedestal": bool(kind == "shell" and rng.uniform() < 0.4),
        "wood": _r(list(_pick(rng, WOODS))),
        "fabric": _r(list(_pick(rng, FABRICS))),
        "shell_colour": _r(list(_pick(rng, PAINTS + [(0.92, 0.92, 0.9), (0.08, 0.08, 0.09)]))),
        # drawn last, so the draws above keep their values for the kinds that do not use them
        "arms": bool(kind in ("armchair", "captain") or (kind == "dining" and rng.uniform() < 0.25)),
        "board_height": _r(rng.uniform(0.06, 0.14)),
        "board_curve": _r(rng.uniform(0.0, 0.08)),
        "taper": _r(rng.uniform(0.5, 1.0)),
    }


def _arc_back(w: float, d: float, y0: float, depth: float, n: int = 7) -> np.ndarray:
    """(n, 2) points (x >= 0, y) of the right half of a U in plan: from the back centre
    (0, y0 + depth) round to the right side at (w / 2, y0), the back of a chair."""
    t = np.linspace(0.0, np.pi / 2, n)
    return np.stack([w / 2 * np.sin(t), y0 + depth * np.cos(t)], 1)


def _band(points: np.ndarray, z_bottom, z_top, thickness: float, material: str) -> list[Part]:
    """A curved upright band through plan points (n, 2): one thin panel a segment, its
    bottom and top at heights z_bottom[i], z_top[i]."""
    zb, zt = np.broadcast_to(z_bottom, len(points)), np.broadcast_to(z_top, len(points))
    out = []
    for i in range(len(points) - 1):
        (x0, y0), (x1, y1) = points[i], points[i + 1]
        corners = [[x0, y0, zb[i]], [x1, y1, zb[i + 1]], [x1, y1, zt[i + 1]], [x0, y0, zt[i]]]
        out.append(panel(corners, thickness, material))
    return out


def _four_legs(m: Model, w: float, d: float, top: float, lr: float, splay: float, frame: str) -> None:
    """Four legs from the seat corners down to the floor, splayed outward by ``splay``."""
    for y, sy in ((-d / 2 + 0.04, -1.0), (d / 2 - 0.04, 1.0)):
        m.add_pair(tube([[w / 2 - 0.04 + splay, y + sy * splay, 0.0], [w / 2 - 0.04, y, top]], lr, frame, 10))


def build_chair(p) -> Model:
    """Seat faces -y (a sitter looks toward -y); the backrest is at +y."""
    m = Model("chair", p)
    wood = m.colour("wood", p["wood"], 0.15, 15.0)
    fabric = m.colour("fabric", p["fabric"], 0.05, 5.0)
    w, d, hs, hb = p["seat_width"], p["seat_depth"], p["seat_height"], p["back_height"]
    lr = p["leg_radius"]
    t = 0.05
    kind = p["kind"]
    if kind in ("lounge", "shell", "windsor", "captain"):
        {"lounge": _lounge_chair, "shell": _shell_chair, "windsor": _windsor_chair,
         "captain": _captain_chair}[kind](m, p, wood, fabric)
        return m
    frame = "darkmetal" if kind == "office" else wood
    m.add(box([0.0, 0.0, hs - t / 2], [w, d, t], fabric if kind != "stool_back" else wood))
    if kind == "office":
        m.add(cylinder([0, 0, 0.1], [0, 0, hs - t], 0.03, "metal", 12))
        for k in range(5):
            a = k * 2 * np.pi / 5 + np.pi / 2
            end = [0.3 * np.cos(a), 0.3 * np.sin(a), 0.07]
            m.add(tube([[0, 0, 0.1], end], 0.02, "darkmetal"))
            m.add(ellipsoid([end[0], end[1], 0.03], [0.03, 0.03, 0.03], "black"))
        back_bottom = hs + 0.08
        m.add(box([0.0, d / 2 - 0.02, hs], [0.05, 0.04, 0.12], "darkmetal"))
        m.add(box([0.0, d / 2 + p["back_tilt"] * 0.5, back_bottom + hb / 2], [w * 0.95, 0.06, hb], fabric))
    else:
        for y in (-d / 2 + 0.03, d / 2 - 0.03):
            m.add_pair(cylinder([w / 2 - 0.03, y, 0.0], [w / 2 - 0.03, y, hs - t], lr, frame, 10))
        m.add_pair(box([w / 2 - 0.03, 0.0, 0.15], [0.02, d - 0.06, 0.02], frame))  # stretchers
        tilt = p["back_tilt"]
        for x in (w / 2 - 0.03, -(w / 2 - 0.03)):  # back posts rise from the rear legs
            m.add(tube([[x, d / 2 - 0.03, hs - t], [x, d / 2 - 0.03 + tilt, hs + hb]], lr, frame, 10))
        m.add(box([0.0, d / 2 - 0.03 + tilt, hs + hb - 0.06], [w - 0.04, 0.03, 0.12], frame))  # top rail
        if p["slats"] == 0:
            m.add(box([0.0, d / 2 - 0.03 + tilt * 0.6, hs + hb * 0.5], [w - 0.06, 0.025, hb * 0.6], fabric))
        else:
            for x in np.linspace(-(w / 2 - 0.03), w / 2 - 0.03, p["slats"] + 2)[1:-1]:
                m.add(box([x, d / 2 - 0.03 + tilt * 0.5, hs + hb * 0.45], [0.03, 0.02, hb * 0.8], frame))
    if kind == "armchair" or p.get("arms"):
        m.add_pair(box([w / 2 - 0.02, 0.0, hs + 0.22], [0.05, d * 0.9, 0.04], frame))
        m.add_pair(cylinder([w / 2 - 0.02, -d / 2 + 0.06, hs - t], [w / 2 - 0.02, -d / 2 + 0.06, hs + 0.2], lr, frame, 10))
    return m


def _lounge_chair(m: Model, p: dict, wood: str, fabric: str) -> None:
    """A modern wooden armchair: splayed legs, a cushion, and one curved rail that runs from
    the front of the right armrest round the back (rising to the backrest) to the left."""
    w, d, hs, hb, lr, splay = p["seat_width"], p["seat_depth"], p["seat_height"], p["back_height"], \
        p["leg_radius"] * 1.3, p["splay"]
    ha, tilt = hs + p["arm_height"], p["back_tilt"]
    m.add(box([0.0, 0.0, hs - 0.05], [w - 0.04, d - 0.04, 0.04], wood))  # seat frame
    m.add(box([0.0, -0.01, hs + 0.01], [w - 0.08, d - 0.08, 0.07], fabric))  # cushion
    _four_legs(m, w, d, hs - 0.05, lr, splay, wood)
    plan = _arc_back(w, d, -d / 2 + 0.06, d - 0.02 + tilt, 8)  # back centre -> right side, toward the front
    heights = ha + (hs + hb + 0.12 - ha) * np.cos(np.linspace(0.0, np.pi / 2, len(plan))) ** 2
    rail = [[x, y, z] for (x, y), z in zip(plan, heights)] + [[w / 2, -d / 2 + 0.02, ha]]
    m.add_pair(tube(rail, lr * 0.9, wood, 10))
    m.add_pair(_band(plan[:4], heights[:4] - 0.05 - hb * 0.35, heights[:4] - 0.01, 0.02, wood))  # backrest
    m.add_pair(tube([[w / 2 - 0.04, -d / 2 + 0.04, hs - 0.05], [w / 2, -d / 2 + 0.04, ha]], lr, wood, 10))  # arm post
    m.add_pair(tube([[w / 2 - 0.04, d / 2 - 0.04, hs - 0.05], [plan[3][0], plan[3][1], heights[3]]], lr, wood, 10))


def _captain_chair(m: Model, p: dict, wood: str, fabric: str) -> None:
    """A low-back wooden armchair: tapered legs, the rear legs rising (raked back) into the
    back posts, a low back board between them (flat or curved in plan), arms from the posts
    forward onto the front legs, which rise through the seat to hold them."""
    w, d, hs, hb, lr = p["seat_width"], p["seat_depth"], p["seat_height"], p["back_height"], p["leg_radius"]
    ha, tilt, taper = hs + p["arm_height"], p["back_tilt"], p["taper"]
    x = w / 2 - 0.03
    yf, yb = -d / 2 + 0.04, d / 2 - 0.04
    m.add(box([0.0, 0.0, hs - 0.04], [w - 0.02, d - 0.02, 0.035], wood))  # seat frame
    m.add(box([0.0, -0.01, hs], [w - 0.08, d - 0.08, 0.05], fabric))  # cushion
    # front legs, tapered toward the floor, continuing up as the arm posts
    m.add_pair(cylinder([x, yf, 0.0], [x, yf, hs - 0.05], lr * 1.2 * taper, wood, 10, radius1=lr * 1.2))
    m.add_pair(cylinder([x, yf, hs - 0.05], [x, yf - 0.01, ha], lr * 0.9, wood, 10))
    # rear legs splayed back, then the back posts raked back to the board
    top = [x + 0.005, yb + tilt, hs + hb]
    m.add_pair(tube([[x, yb + 0.05, 0.0], [x, yb, hs - 0.05], top], lr * 1.1, wood, 10))
    # the back board: right half in plan from the centre to the post, bowed back at the centre
    n = 5
    xs = np.linspace(0.0, x + 0.01, n)
    ys = yb + tilt + p["board_curve"] * (1 - (xs / (x + 0.01)) ** 2)
    plan = np.stack([xs, ys], 1)
    zt = hs + hb + 0.01
    m.add_pair(_band(plan, zt - p["board_height"], zt, 0.025, wood))
    # arms: from the back post at arm height forward over the front post
    arm_back = [x + 0.005, yb + tilt * (ha - hs) / max(hb, 1e-3), ha]
    m.add_pair(tube([arm_back, [x, yf - 0.03, ha]], lr * 0.9, wood, 8))


def _shell_chair(m: Model, p: dict, wood: str, fabric: str) -> None:
    """A one-piece shell: a seat whose sides and back rise round it, on four thin legs or a
    pedestal with a cross base."""
    w, d, hs, hb, lr, splay = p["seat_width"], p["seat_depth"], p["seat_height"], p["back_height"], \
        p["leg_radius"], p["splay"]
    shell = m.colour("shell", p["shell_colour"], 0.4, 60.0)
    m.add(box([0.0, 0.0, hs - 0.02], [w, d, 0.03], shell))
    plan = _arc_back(w, d, -d / 2 + 0.08, d - 0.08 + p["back_tilt"], 8)
    rise = np.cos(np.linspace(0.0, np.pi / 2, len(plan)))  # 1 at the back centre, 0 at the sides
    m.add_pair(_band(plan, hs - 0.02, hs + 0.08 + (hb - 0.04) * rise, 0.025, shell))
    if p["pedestal"]:
        m.add(cylinder([0, 0, 0.03], [0, 0, hs - 0.03], 0.025, "metal", 12))
        m.add_pair(box([0.14, 0.0, 0.015], [0.28, 0.04, 0.03], "metal"))
        m.add(box([0.0, 0.0, 0.015], [0.04, 0.56, 0.03], "metal"))
    else:
        _four_legs(m, w * 0.9, d * 0.9, hs - 0.03, lr * 0.7, splay, "metal" if p["slats"] % 2 else wood)


def _windsor_chair(m: Model, p: dict, wood: str, fabric: str) -> None:
    """A Windsor chair: a thick seat on splayed legs with stretchers, spindles rising from the
    rear of the seat to a curved top rail."""
    w, d, hs, hb, lr, splay = p["seat_width"], p["seat_depth"], p["seat_height"], p["back_height"], \
        p["leg_radius"], p["splay"]
    tilt = p["back_tilt"]
    m.add(box([0.0, 0.0, hs - 0.025], [w, d, 0.05], wood))
    _four_legs(m, w, d, hs - 0.05, lr, splay, wood)
    m.add_pair(tube([[w / 2 - 0.04 + splay * 0.6, -d / 2 + 0.04, 0.16], [w / 2 - 0.04 + splay * 0.6, d / 2 - 0.04,
                                                                            0.16]], lr * 0.7, wood, 8))
    base = _arc_back(w * 0.85, d, 0.0, d / 2 - 0.04, 7)
    top = _arc_back(w * 0.95, d, tilt * 0.6, d / 2 - 0.04 + tilt * 0.6, 7)
    m.add_pair(tube([[x, y, hs + hb] for x, y in top], lr * 1.2, wood, 10))
    n = max(2, p["slats"] // 2)
    for k in range(n):  # spindles of the right half; the mirror adds the left
        i = int(round(k * (len(base) - 2) / max(n - 1, 1)))
        (x0, y0), (x1, y1) = base[i], top[i]
        m.add_pair(tube([[x0 + 0.01, y0, hs], [x1 + 0.01, y1, hs + hb]], lr * 0.5, wood, 8))


# --------------------------------------------------------------------------- #
# dining table
# --------------------------------------------------------------------------- #
#: dining table kinds: the top's shape (rectangular, oval, round) with its base (four legs,
#: a pedestal, trestles); a rectangular top stands on legs or trestles: Pascal3D+'s round
#: and rectangular tables
DININGTABLE_KINDS = ["rect-four", "rect-trestle", "oval-four", "oval-pedestal", "oval-trestle", "round-four",
                     "round-pedestal", "round-trestle"]


def sample_diningtable(rng) -> dict:
    shape = _pick(rng, ["rect", "rect", "rect", "oval", "round"])
    length = rng.uniform(1.2, 2.0) if shape != "round" else rng.uniform(0.9, 1.2)
    params = {
        "shape": shape,
        "length": _r(length),
        "depth": _r(length if shape == "round" else rng.uniform(0.8, 1.0)),
        "height": _r(rng.uniform(0.72, 0.77)),
        "top_thickness": _r(rng.uniform(0.03, 0.05)),
        "legs": _pick(rng, ["four", "four", "pedestal", "trestle"]) if shape != "rect" else _pick(rng, ["four", "four", "trestle"]),
        "leg_size": _r(rng.uniform(0.04, 0.07)),
        "wood": _r(list(_pick(rng, WOODS))),
    }
    # the kind is the top's shape and the base together (drawn above; naming it draws nothing)
    return {"kind": f"{params['shape']}-{params['legs']}", **params}


def build_diningtable(p) -> Model:
    """Long side along x; front-back (and left-right) symmetric, with no marking that breaks it."""
    m = Model("diningtable", p)
    wood = m.colour("wood", p["wood"], 0.2, 20.0)
    L, D, H, T, ls = p["length"], p["depth"], p["height"], p["top_thickness"], p["leg_size"]
    if p["shape"] == "rect":
        m.add(box([0.0, 0.0, H - T / 2], [L, D, T], wood))
    else:
        ring = circle([0.0, 0.0, H - T], [0, 0, 1], L / 2, 40, rz=D / 2)
        m.add(loft([ring, ring + [0.0, 0.0, T]], wood))
    apron = 0.1
    ix, iy = L / 2 - ls - 0.05, D / 2 - ls - 0.05
    if p["shape"] != "rect":
        ix, iy = ix * 0.7, iy * 0.7
    if p["legs"] == "four":
        for y in (-iy, iy):
            m.add_pair(box([ix, y, (H - T) / 2], [ls, ls, H - T], wood))
        m.add(box([0.0, iy, H - T - apron / 2], [2 * ix, 0.02, apron], wood))
        m.add(box([0.0, -iy, H - T - apron / 2], [2 * ix, 0.02, apron], wood))
        m.add_pair(box([ix, 0.0, H - T - apron / 2], [0.02, 2 * iy, apron], wood))
    elif p["legs"] == "pedestal":
        m.add(cylinder([0, 0, 0.04], [0, 0, H - T], ls * 1.5, wood, 20))
        m.add(cylinder([0, 0, 0.0], [0, 0, 0.04], min(L, D) * 0.3, wood, 24))
    else:  # trestle: two end frames and a stretcher
        for x in (ix, -ix):
            m.add(box([x, 0.0, (H - T) / 2], [ls, ls * 1.5, H - T], wood))
            m.add(box([x, 0.0, 0.03], [ls * 1.5, D * 0.8, 0.06], wood))
            m.add(box([x, 0.0, H - T - 0.03], [ls * 1.5, D * 0.8, 0.06], wood))
        m.add(box([0.0, 0.0, 0.25], [2 * ix, ls, ls], wood))
    return m


# --------------------------------------------------------------------------- #
# sofa
# --------------------------------------------------------------------------- #
#: sofa kinds: a one-seat (club armchair sized) sofa, a two-seater, a three-seater and an
#: L-shaped sectional (a chaise longue at one end reaching forward); Pascal3D+'s sofa
#: subtypes run from one to three seats and an L shape (issue 23)
SOFA_KINDS = ["one", "two", "three", "three", "lshape"]


def sample_sofa(rng) -> dict:
    kind = _pick(rng, SOFA_KINDS)
    seats = {"one": 1, "two": 2, "three": 3, "lshape": 3}[kind]
    return {
        "kind": kind,
        "seats": seats,
        "seat_width": _r(rng.uniform(0.55, 0.7)),
        "depth": _r(rng.uniform(0.85, 1.0)),
        "seat_height": _r(rng.uniform(0.4, 0.46)),
        "back_height": _r(rng.uniform(0.75, 0.95)),
        "arm_width": _r(rng.uniform(0.12, 0.25)),
        "arm_height": _r(rng.uniform(0.55, 0.7)),
        "rolled_arms": bool(rng.uniform() < 0.35),
        "fabric": _r(list(_pick(rng, FABRICS))),
        "wood": _r(list(_pick(rng, WOODS))),
        "chaise_side": 1 if rng.uniform() < 0.5 else -1,
        "chaise_length": _r(rng.uniform(0.6, 0.9)),
    }


def build_sofa(p) -> Model:
    """Seats face -y; the backrest is at +y and the arms at both ends in x."""
    m = Model("sofa", p)
    fabric = m.colour("fabric", p["fabric"], 0.05, 5.0)
    cushion = m.colour("cushion", [min(1.0, c * 1.12) for c in p["fabric"]], 0.05, 5.0)
    wood = m.colour("wood", p["wood"], 0.2, 20.0)
    n, sw, D, hs, hb = p["seats"], p["seat_width"], p["depth"], p["seat_height"], p["back_height"]
    aw, ah = p["arm_width"], p["arm_height"]
    W = n * sw + 2 * aw
    base_top = hs - 0.12
    m.add(box([0.0, 0.0, (0.1 + base_top) / 2], [W, D, base_top - 0.1], fabric))
    back_d = 0.2
    m.add(box([0.0, D / 2 - back_d / 2, (base_top + hb) / 2], [W - 2 * aw + 0.02, back_d, hb - base_top], fabric))
    for k in range(n):
        x = -n * sw / 2 + sw * (k + 0.5)
        m.add(box([x, -back_d / 2, hs - 0.06], [sw - 0.02, D - back_d - 0.02, 0.12], cushion))
        m.add(box([x, D / 2 - back_d - 0.07, (hs + hb) / 2 + 0.02], [sw - 0.03, 0.14, hb - hs - 0.08], cushion))
    xa = W / 2 - aw / 2
    if p["rolled_arms"]:
        m.add_pair(box([xa, 0.0, (0.1 + ah - aw / 2) / 2], [aw, D, ah - aw / 2 - 0.1], fabric))
        m.add_pair(cylinder([xa, -D / 2, ah - aw / 2], [xa, D / 2, ah - aw / 2], aw / 2 + 0.01, fabric, 16))
    else:
        m.add_pair(box([xa, 0.0, (0.1 + ah) / 2], [aw, D, ah - 0.1], fabric))
    for y in (-D / 2 + 0.06, D / 2 - 0.06):
        m.add_pair(cylinder([W / 2 - 0.06, y, 0.0], [W / 2 - 0.06, y, 0.1], 0.025, wood, 10, 0.03))
    if p.get("kind") == "lshape":
        # the chaise: the end seat (on chaise_side in x) runs forward (-y) by chaise_length,
        # its arm extended along it; the sofa is no longer mirror-symmetric, as real sectionals
        sx, cl = p["chaise_side"], p["chaise_length"]
        xc = sx * (n * sw / 2 - sw / 2)
        yc = -D / 2 - cl / 2
        m.add(box([xc + sx * aw / 2, yc, (0.1 + base_top) / 2], [sw + aw, cl, base_top - 0.1], fabric))
        m.add(box([xc, yc + 0.01, hs - 0.06], [sw - 0.02, cl + 0.02, 0.12], cushion))
        m.add(box([sx * xa, yc, (0.1 + ah) / 2], [aw, cl, ah - 0.1], fabric))
        m.add(cylinder([sx * (W / 2 - 0.06), -D / 2 - cl + 0.06, 0.0], [sx * (W / 2 - 0.06), -D / 2 - cl + 0.06, 0.1],
                       0.025, wood, 10, 0.03))
        m.add(cylinder([xc - sx * (sw / 2 - 0.06), -D / 2 - cl + 0.06, 0.0],
                       [xc - sx * (sw / 2 - 0.06), -D / 2 - cl + 0.06, 0.1], 0.025, wood, 10, 0.03))
    return m


# --------------------------------------------------------------------------- #
# tv monitor
# --------------------------------------------------------------------------- #
#: tv monitor kinds: a flat-screen TV on feet or a pedestal, a flat computer monitor on a
#: stand, a CRT television (a deep tube housing sitting on its base) and a CRT computer
#: monitor (a shallower tube on a tilt-swivel foot); Pascal3D+'s tvmonitor subtypes hold CRTs,
#: flat screens and monitors on stands (issue 23)
TVMONITOR_KINDS = ["flat", "flat", "flat", "monitor", "crt", "crt_monitor"]


def sample_tvmonitor(rng) -> dict:
    kind = _pick(rng, TVMONITOR_KINDS)
    crt = kind in ("crt", "crt_monitor")
    aspect = _pick(rng, [16 / 9, 16 / 10]) if not crt else 4 / 3
    width = {"flat": rng.uniform(0.8, 1.4), "monitor": rng.uniform(0.5, 0.7), "crt": rng.uniform(0.4, 0.6),
             "crt_monitor": rng.uniform(0.3, 0.4)}[kind]
    params = {
        "kind": kind,
        "width": _r(width),
        "aspect": _r(aspect),
        "depth": _r({"flat": rng.uniform(0.03, 0.06), "monitor": rng.uniform(0.03, 0.05), "crt": width * rng.uniform(0.8, 1.0),
                     "crt_monitor": width * rng.uniform(0.7, 0.9)}[kind]),
        "bezel": _r(rng.uniform(0.01, 0.03) if not crt else rng.uniform(0.04, 0.06)),
        "stand": _pick(rng, ["feet", "pedestal"]) if kind == "flat" else "pedestal",
        "casing": _r(list(_pick(rng, [(0.05, 0.05, 0.06), (0.12, 0.12, 0.13), (0.6, 0.6, 0.62), (0.85, 0.85, 0.83)]))),
    }
    if not crt:  # drawn last, so the CRTs keep their draws
        # A flat screen's rear housing (issue 23): the panel is thin at its edges and the
        # electronics and the stand's mount sit in a tapered housing on its back, 60-95% of the
        # panel wide at its base and 0.5-2.5 panel depths deep. It is what tells a one-colour
        # flat screen's back from its front: --single-colour renders draw the screen in the
        # casing's colour, and with a plain slab for a back the development set's flat TV
        # (../shared/reference/real_cad, whose back is such a housing) was read from the
        # wrong side in 36-40% of its renders at every azimuth.
        base_w, base_h = rng.uniform(0.6, 0.95), rng.uniform(0.55, 0.9)
        params["housing"] = _r([base_w, base_h, base_w * rng.uniform(0.55, 0.85), base_h * rng.uniform(0.55, 0.85),
                                rng.uniform(0.5, 2.5)])
    return params


def build_tvmonitor(p) -> Model:
    """Screen faces -y. A flat panel's back carries a tapered rear housing (``housing``: its
    base's width and height as fractions of the panel's, its back face's, and its depth in
    panel depths), so its front and back differ in shape as well as in the screen's finish."""
    m = Model("tvmonitor", p)
    casing = m.colour("casing", p["casing"], 0.4, 50.0)
    W = p["width"]
    Hs = W / p["aspect"]
    dep, bz = p["depth"], p["bezel"]
    kind = p["kind"]
    stand_h = {"flat": 0.08, "monitor": 0.15, "crt": 0.02, "crt_monitor": 0.07}[kind]
    zc = stand_h + Hs / 2 + bz
    if kind in ("crt", "crt_monitor"):
        m.add(box([0.0, 0.0, zc], [W + 2 * bz, 0.12, Hs + 2 * bz], casing))
        m.add(loft([rounded_rect_y(0.06, W * 0.9, zc - Hs * 0.45, zc + Hs * 0.45, 0.05),
                    rounded_rect_y(dep, W * 0.5, zc - Hs * 0.3, zc + Hs * 0.25, 0.05)], casing))
        m.add(box([0.0, -0.065, zc], [W, 0.01, Hs], "screen"))
        if kind == "crt":
            m.add(box([0.0, dep * 0.4, 0.01], [W * 0.7, dep * 0.8, 0.02], casing))
        else:  # a round tilt-swivel foot under the tube, on a short neck
            m.add(cylinder([0.0, dep * 0.35, 0.0], [0.0, dep * 0.35, 0.02], W * 0.33, casing, 24))
            m.add(cylinder([0.0, dep * 0.35, 0.02], [0.0, dep * 0.35, stand_h + 0.01], W * 0.12, casing, 16))
    else:
        m.add(box([0.0, 0.0, zc], [W + 2 * bz, dep, Hs + 2 * bz], casing))
        m.add(box([0.0, -dep / 2 - 0.002, zc], [W, 0.004, Hs], "screen"))
        if "housing" in p:
            bw, bh, tw, th, hd = p["housing"]
            m.add(loft([rounded_rect_y(dep / 2 - 0.001, W * bw, zc - Hs * bh / 2, zc + Hs * bh / 2, 0.01),
                        rounded_rect_y(dep / 2 + dep * hd, W * tw, zc - Hs * th / 2, zc + Hs * th / 2, 0.01)], casing))
        if p["stand"] == "feet":
            m.add_pair(box([W * 0.4, 0.0, stand_h / 2], [0.04, 0.25, stand_h], casing))
            m.add_pair(box([W * 0.4, 0.0, 0.005], [0.06, 0.3, 0.01], casing))
        else:
            neck_h = zc - Hs / 2 if "housing" not in p else zc  # up into the housing, where there is one
            m.add(box([0.0, dep / 2 + 0.02, neck_h / 2 + 0.01], [0.08, 0.03, neck_h], casing))
            m.add(box([0.0, 0.02, 0.01], [W * 0.35, 0.22, 0.02], casing))
    return m


# --------------------------------------------------------------------------- #
GENERATORS: dict[str, tuple[Callable, Callable]] = {
    "aeroplane": (sample_aeroplane, build_aeroplane),
    "bicycle": (sample_bicycle, build_bicycle),
    "boat": (sample_boat, build_boat),
    "bottle": (sample_bottle, build_bottle),
    "bus": (sample_bus, build_bus),
    "car": (sample_car, build_car),
    "chair": (sample_chair, build_chair),
    "diningtable": (sample_diningtable, build_diningtable),
    "motorbike": (sample_motorbike, build_motorbike),
    "sofa": (sample_sofa, build_sofa),
    "train": (sample_train, build_train),
    "tvmonitor": (sample_tvmonitor, build_tvmonitor),
}
"""category -> (sample params from a numpy Generator, build a Model from params)"""

#: category -> the kinds its generator draws (each once, in drawing order); a model's kind
#: is ``kind_of(params)``
KINDS: dict[str, list[str]] = {
    category: list(dict.fromkeys(kinds)) for category, kinds in {
        "aeroplane": AEROPLANE_KINDS, "bicycle": BICYCLE_KINDS, "boat": BOAT_KINDS, "bottle": BOTTLE_KINDS,
        "bus": BUS_KINDS, "car": CAR_STYLES, "chair": CHAIR_KINDS, "diningtable": DININGTABLE_KINDS,
        "motorbike": MOTORBIKE_KINDS, "sofa": SOFA_KINDS, "train": TRAIN_KINDS, "tvmonitor": TVMONITOR_KINDS,
    }.items()
}


def kind_of(params: dict) -> str:
    """The kind of a model from its generator parameters (a car's body style is its kind)."""
    return str(params.get("kind", params.get("style", "")))


#: the rotational symmetry about the up axis that a category's models made elsewhere are taken
#: to have when their frame file does not say (``symmetry:`` line, assets/loaders.py): a bottle
#: is a solid of revolution, a dining table the same after a half turn (the common rectangular
#: or oval table); every other category has none. 0 = every turn, n = a turn of 360/n degrees.
DEFAULT_SYMMETRY: dict[str, int] = {"bottle": 0, "diningtable": 2}


def symmetry_order(category: str, params: dict) -> int:
    """The rotational symmetry about z of the library model built from ``params``: 0 for a solid
    of revolution (bottles, a round top on a pedestal), n >= 2 when a turn of 360/n degrees
    leaves it unchanged (a rectangular or oval table: 2; a round top on four legs: 4), 1 for
    none. Render labels use it to give equivalent views one azimuth (geometry.canonical_azimuth);
    tests/test_assets_library.py checks every model against it."""
    if category == "bottle":
        return 0
    if category == "diningtable":
        if params["shape"] == "round":
            return {"pedestal": 0, "four": 4}.get(params["legs"], 2)
        return 2
    return 1
