"""The random choices of one Render-for-CNN-style sample, drawn from (seed, category, index).

Numbers from Render for CNN's public configuration (shared/design/RENDER_FOR_CNN.md);
where bindelta departs it says so here and offers the original as an option.

* Viewpoint (azimuth, elevation, theta, distance), degrees and model units
  (models have a unit bounding-box diagonal):

  - ``prior`` (default without Pascal3D+): a built-in per-category prior with Render
    for CNN's character: azimuth spread over the circle with more weight on the
    views photographers take (front/back and three-quarter views for vehicles,
    near-uniform for bottles and tables), elevation mostly slightly above
    (category mean 5-25 degrees), theta near 0, distance 2-6 (the unit-diagonal model spans 10-30 degrees).
  - ``kde``: a 4-D kernel density estimate per category fitted to Pascal3D+'s
    PASCAL VOC 2012 train objects with a fine viewpoint (``--pascal3d ROOT``),
    bandwidth 1.06 std n^(-1/5) per dimension; azimuth wrapped mod 360,
    elevation and theta folded into [-90, 90); distances outside [1, 29] resampled.
  - ``uniform``: rotations uniform on SO(3) (azimuth and theta uniform, elevation
    with density cos e), distance as the prior: for ablations.
  - ``azimuth``: every azimuth alike, the views of a photographer otherwise: azimuth
    U(0, 360), elevation U(-5, 35), theta N(0, 6), distance as the prior, no
    outliers. The test protocol of issue 23 (real CAD "at every azimuth"), beside the
    prior, so that a model is not judged only at the views the prior favours.

  In ``prior`` and ``kde``, 20% outliers replace the draws: azimuth U(0, 360),
  elevation N(mean over all classes, 20) clipped to +-85, theta N(mean over all
  classes, 20) clipped to +-45.

* Lights: ambient ("environment") energy U(0, 1); 0-6 point lights, each at azimuth
  U(0, 360), elevation U(-90, 90), distance U(8, 20), energy N(2, 2) (negative
  energies darken, as Blender's lamps do).

* Truncation: crop = the object's tight box, each side moved outward by
  offset * box size (negative offsets cut into the object). Without Pascal3D+ each
  (left, right, top, bottom) offset ~ N(0.04, 0.03) (a tight box with a small margin,
  like Pascal3D+ ground-truth boxes around projected CAD models); with ``--pascal3d``
  they come from the same KDE recipe fitted to how the real boxes deviate from
  projected CAD boxes. 20% outliers: N(0, 0.1) clipped to +-0.5, as Render for CNN.

* Background: 80% a random photo of ``--backgrounds`` (a random window of it), 20%
  uniform grey rand * 255; without ``--backgrounds``, procedural clutter images.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bindelta import CATEGORIES

VIEWPOINT_MODES = ("prior", "kde", "uniform", "azimuth")
#: the ``azimuth`` mode's elevation range and theta spread (degrees)
AZIMUTH_ELEVATION = (-5.0, 35.0)
AZIMUTH_THETA_STD = 6.0
OUTLIER_FRACTION = 0.2
DISTANCE_RANGE = (1.0, 29.0)  # Render for CNN resamples KDE distances outside this range


@dataclass(frozen=True)
class CategoryPrior:
    """Built-in viewpoint prior of one category.

    azimuth: mixture over ``modes`` (degrees) with von Mises spread ``kappa`` plus a
    uniform share ``uniform``; elevation ~ N(elev_mean, elev_std); theta ~ N(0,
    theta_std); distance ~ U(*distance).
    """

    modes: tuple[float, ...] = (0.0, 180.0, 45.0, 135.0, 225.0, 315.0, 90.0, 270.0)
    weights: tuple[float, ...] = (0.16, 0.10, 0.14, 0.12, 0.12, 0.14, 0.11, 0.11)
    kappa: float = 8.0
    uniform: float = 0.3
    elev_mean: float = 10.0
    elev_std: float = 8.0
    theta_std: float = 4.0
    distance: tuple[float, float] = (2.0, 6.0)


_ROUND = CategoryPrior(modes=(0.0,), weights=(1.0,), kappa=0.0, uniform=1.0)
PRIORS = {
    "aeroplane": CategoryPrior(elev_mean=8.0, elev_std=15.0, theta_std=8.0),
    "bicycle": CategoryPrior(elev_mean=7.0, elev_std=6.0),
    "boat": CategoryPrior(elev_mean=10.0, elev_std=8.0, uniform=0.4),
    "bottle": CategoryPrior(modes=_ROUND.modes, weights=_ROUND.weights, kappa=0.0, uniform=1.0,
                            elev_mean=12.0, elev_std=10.0),
    "bus": CategoryPrior(elev_mean=8.0, elev_std=6.0),
    "car": CategoryPrior(elev_mean=8.0, elev_std=6.0),
    "chair": CategoryPrior(elev_mean=18.0, elev_std=10.0, uniform=0.35),
    "diningtable": CategoryPrior(modes=(0.0, 180.0, 90.0, 270.0), weights=(0.3, 0.3, 0.2, 0.2), kappa=4.0,
                                 uniform=0.4, elev_mean=25.0, elev_std=10.0),
    "motorbike": CategoryPrior(elev_mean=7.0, elev_std=6.0),
    "sofa": CategoryPrior(modes=(0.0, 30.0, 330.0, 90.0, 270.0), weights=(0.35, 0.2, 0.2, 0.125, 0.125),
                          uniform=0.25, elev_mean=15.0, elev_std=8.0),
    "train": CategoryPrior(modes=(0.0, 30.0, 330.0, 90.0, 270.0, 180.0), weights=(0.3, 0.2, 0.2, 0.1, 0.1, 0.1),
                           elev_mean=8.0, elev_std=7.0),
    "tvmonitor": CategoryPrior(modes=(0.0, 20.0, 340.0, 45.0, 315.0), weights=(0.3, 0.2, 0.2, 0.15, 0.15),
                               kappa=6.0, uniform=0.2, elev_mean=10.0, elev_std=8.0),
}
ALL_CLASS_ELEV_MEAN = float(np.mean([p.elev_mean for p in PRIORS.values()]))
ALL_CLASS_THETA_MEAN = 0.0


@dataclass
class ViewpointKDE:
    """A product-Gaussian KDE over (azimuth, elevation, theta, distance) samples (n, 4),
    fitted by the data stage (``bindelta.data.pascal3d_fit``) and read from its file."""

    data: np.ndarray
    bandwidth: np.ndarray
    elev_mean_all: float = ALL_CLASS_ELEV_MEAN
    theta_mean_all: float = ALL_CLASS_THETA_MEAN

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.data[rng.integers(len(self.data))] + rng.normal(size=self.data.shape[1]) * self.bandwidth

    def to_json(self) -> dict:
        """Everything to rebuild it (the KDE file the data stage writes, bindelta.data.pascal3d_fit)."""
        return {"data": self.data.tolist(), "bandwidth": self.bandwidth.tolist(),
                "elev_mean_all": float(self.elev_mean_all), "theta_mean_all": float(self.theta_mean_all)}

    @classmethod
    def from_json(cls, d: dict) -> "ViewpointKDE":
        return cls(np.asarray(d["data"], np.float64), np.asarray(d["bandwidth"], np.float64),
                   float(d.get("elev_mean_all", ALL_CLASS_ELEV_MEAN)), float(d.get("theta_mean_all", 0.0)))


def _fold(x: float) -> float:
    """Fold an angle into [-90, 90) as Render for CNN does for elevation and tilt."""
    return float((x + 90.0) % 180.0 - 90.0)


def _prior_azimuth(rng, prior: CategoryPrior) -> float:
    if rng.uniform() < prior.uniform or prior.kappa <= 0:
        return float(rng.uniform(0.0, 360.0))
    k = rng.choice(len(prior.modes), p=np.asarray(prior.weights) / np.sum(prior.weights))
    return float((prior.modes[k] + np.degrees(rng.vonmises(0.0, prior.kappa))) % 360.0)


def sample_viewpoint(rng: np.random.Generator, category: str, mode: str = "prior",
                     kde: ViewpointKDE | None = None) -> tuple[float, float, float, float]:
    """(azimuth [0, 360), elevation, theta, distance) for one sample."""
    prior = PRIORS[category]
    if mode == "uniform":
        a = rng.uniform(0.0, 360.0)
        e = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0)))
        t = rng.uniform(-180.0, 180.0)
        return float(a), float(e), float(t), float(rng.uniform(*prior.distance))
    if mode == "azimuth":
        a = rng.uniform(0.0, 360.0)
        e = rng.uniform(*AZIMUTH_ELEVATION)
        t = rng.normal(0.0, AZIMUTH_THETA_STD)
        return float(a), float(e), float(t), float(rng.uniform(*prior.distance))
    if mode == "kde":
        if kde is None:
            raise ValueError("viewpoints 'kde' need a Pascal3D+ root (--pascal3d ROOT)")
        while True:
            a, e, t, d = kde.sample(rng)
            if DISTANCE_RANGE[0] <= d <= DISTANCE_RANGE[1]:
                break
        a, e, t, d = float(a % 360.0), _fold(e), _fold(t), float(d)
        elev_all, theta_all = kde.elev_mean_all, kde.theta_mean_all
    elif mode == "prior":
        a = _prior_azimuth(rng, prior)
        e = float(np.clip(rng.normal(prior.elev_mean, prior.elev_std), -85.0, 85.0))
        t = float(rng.normal(0.0, prior.theta_std))
        d = float(rng.uniform(*prior.distance))
        elev_all, theta_all = ALL_CLASS_ELEV_MEAN, ALL_CLASS_THETA_MEAN
    else:
        raise ValueError(f"unknown viewpoints {mode!r}: use one of {', '.join(VIEWPOINT_MODES)}")
    if rng.uniform() < OUTLIER_FRACTION:
        a = float(rng.uniform(0.0, 360.0))
        e = float(np.clip(rng.normal(elev_all, 20.0), -85.0, 85.0))
        t = float(np.clip(rng.normal(theta_all, 20.0), -45.0, 45.0))
    return a, e, t, d


@dataclass
class TruncationKDE:
    """KDE over (left, right, top, bottom) box offsets, as fractions of the box size."""

    data: np.ndarray
    bandwidth: np.ndarray

    def to_json(self) -> dict:
        return {"data": self.data.tolist(), "bandwidth": self.bandwidth.tolist()}

    @classmethod
    def from_json(cls, d: dict) -> "TruncationKDE":
        return cls(np.asarray(d["data"], np.float64), np.asarray(d["bandwidth"], np.float64))


def _outlier_offsets(rng) -> np.ndarray:
    return np.clip(rng.normal(0.0, 0.1, 4), -0.5, 0.5)


def sample_truncation(rng: np.random.Generator, kde: TruncationKDE | None = None) -> np.ndarray:
    """(left, right, top, bottom) offsets; positive adds margin, negative truncates."""
    if rng.uniform() < OUTLIER_FRACTION:
        return _outlier_offsets(rng)
    if kde is None:
        return rng.normal(0.04, 0.03, 4)
    x = kde.data[rng.integers(len(kde.data))] + rng.normal(size=4) * kde.bandwidth
    # Render for CNN: a draw whose opposite offsets cut away more than the whole box is replaced
    if -(x[0] + x[1]) > 1 or -(x[2] + x[3]) > 1:
        return _outlier_offsets(rng)
    return x


@dataclass
class PointLightSpec:
    azimuth: float
    elevation: float
    distance: float
    energy: float


@dataclass
class LightSpec:
    ambient: float
    points: list[PointLightSpec] = field(default_factory=list)


def sample_lights(rng: np.random.Generator) -> LightSpec:
    """Render for CNN's lighting: environment U(0, 1) and 0-6 point lights."""
    ambient = float(rng.uniform(0.0, 1.0))
    n = int(rng.integers(0, 7))
    pts = [PointLightSpec(float(rng.uniform(0, 360)), float(rng.uniform(-90, 90)), float(rng.uniform(8, 20)),
                          float(rng.normal(2.0, 2.0))) for _ in range(n)]
    return LightSpec(ambient, pts)


@dataclass
class SampleSpec:
    """Everything random about one sample; ``index`` is its number within the category."""

    category: str
    index: int
    model: int
    azimuth: float
    elevation: float
    theta: float
    distance: float
    lights: LightSpec
    truncation: np.ndarray
    background_kind: str  # "photo" | "grey" | "procedural"
    background_choice: float  # U(0, 1): which photo (or procedural pattern)
    background_window: tuple[float, float, float]  # U(0,1)^3: window scale and position
    grey: float
    seed: int
    material_seed: int = 0  # the colours of --materials random (drawn last: the other draws do not move)


def sample_rng(seed: int, category: str, index: int) -> np.random.Generator:
    """The generator of sample ``index``: depends only on (seed, category, index)."""
    return np.random.default_rng([int(seed), CATEGORIES.index(category), int(index)])


CROPS = ("truncated", "box")
#: "as-is": every part in its file's material; "random": each part's colour redrawn per
#: sample (half the parts a random colour, the others their own colour shifted), so that a
#: network cannot key on the library's colours (domain randomisation); "textured": the
#: colours of "random", then half the parts a procedural texture (noise, stripes, checker,
#: or a photo window when --backgrounds are given; render/textures.py)
MATERIALS = ("as-is", "random", "textured")
#: how a label names the view of a model with a rotational symmetry about its up axis (a bottle,
#: a dining table: ModelRef.symmetry). "canonical" (the default): of the azimuths that show the
#: same image the label takes the one nearest 0 (geometry.canonical_azimuth: a bottle's is 0, a
#: rectangular table's in [-90, 90)), so the label is a function of the image, as an annotator's
#: is; the azimuth drawn is kept as ``azimuth_drawn``. "drawn": the azimuth the sampler drew
#: (bindelta before issue 23's point 5), which no image can tell for a bottle. Why canonical:
#: the shape does not fix these azimuths, and Pascal3D+'s annotations of bottles are predictable
#: from the image (every method of the paper's Tables 1 and 2 has bottle MedErr 6.7-12.9 and
#: Acc_pi/6 0.91-0.97, impossible if the annotated azimuth of a solid of revolution were
#: spread over the circle); docs/library.md, "Symmetric and near-symmetric objects".
SYMMETRIC_LABELS = ("canonical", "drawn")
#: finishes that tell an object's ends and faces apart on real objects too (a car's white
#: headlights and red tail lights, glass, tyres, a screen's dark face): under "random" and
#: "textured" a part of one of these materials keeps its own colour, shifted, and no texture.
#: Why (issue 23): with every part redrawn, half the renders showed red "headlights" and
#: white "tail lights", so the one cue that separates a car's front from its back in a side
#: or three-quarter view was noise in training (see docs/synthetic-to-real.md for the runs).
MARKER_FINISHES = ("headlight", "taillight", "glass", "rubber", "screen")
#: under --materials random / textured, the share of samples (``--single-colour``) whose every
#: part, markers included, takes one colour and no texture: how a CAD file without materials
#: renders (ModelNet's .off files carry none; a glTF may keep its colours in files beside it).
#: Why (issue 23): with the marker finishes always kept, every training car had dark glass and
#: tyres and every screen a dark face, and the real models that render in one colour were among
#: the worst of the development set (the OpenMATERIAL coupe, whose glTF names its materials but
#: gives them no colour: 103.5 degrees at the prior; the ModelNet chairs 42-44 at the prior, the
#: ModelNet jet 39.2: benchmarks/results/transfer_earlier/lr5e-4_300+3x250steps_island_starboard.md).
#: Our choice; Render for CNN's ShapeNet models all came with their materials, and the paper is
#: silent. Measured (docs/synthetic-to-real.md, "Why a quarter of the renders in one colour"):
#: those models mostly better, the real TVs worse at every azimuth (a one-colour flat panel's
#: front and back differ only by its stand), the real-CAD means within one seed's noise.
SINGLE_COLOUR_SHARE = 0.25


def _hsv(rng: np.random.Generator) -> tuple[float, float, float]:
    """A random part colour's draw, in HSV: hue uniform, saturation 0-0.9, value 0.15-1."""
    return rng.uniform(), rng.uniform(0.0, 0.9), rng.uniform(0.15, 1.0)


def random_colours(seed: int, originals: list, keep=None) -> list[tuple[float, float, float]]:
    """The ``--materials random`` colours (RGB in [0, 1]) of parts whose own colours are
    ``originals``: each part with probability 1/2 a colour drawn uniformly in HSV (value
    0.15-1), else its own colour times a factor U(0.6, 1.4) per channel. A part whose
    ``keep`` is true (a :data:`MARKER_FINISHES` material) always takes the second; every part
    uses the same draws either way, so the other parts' colours do not move."""
    import colorsys

    rng = np.random.default_rng(seed)
    keep = list(keep) if keep is not None else [False] * len(originals)
    out = []
    for rgb, kept in zip(originals, keep):
        if rng.uniform() < 0.5:
            hsv = _hsv(rng)
            if not kept:
                out.append(colorsys.hsv_to_rgb(*hsv))
                continue
            shift = 0.6 + 0.8 * np.asarray(hsv)  # a kept part: its own colour, shifted by the same three draws
        else:
            shift = rng.uniform(0.6, 1.4, 3)
        out.append(tuple(np.clip(np.asarray(rgb[:3], float) * shift, 0.0, 1.0)))
    return [tuple(round(float(c), 4) for c in rgb) for rgb in out]


def single_colour(seed: int, share: float) -> tuple[float, float, float] | None:
    """The one colour (RGB in [0, 1]) of every part of a ``--single-colour`` sample, or None
    for a sample whose parts are coloured one by one (:func:`random_colours`). Drawn with
    probability ``share`` from a stream of its own (``random_colours`` and the textures' draws
    do not move): half the time a grey of value U(0.35, 0.95), as an uncoloured file renders
    in a viewer's default material, else a colour uniform in HSV as :func:`random_colours`'."""
    import colorsys

    if share <= 0:
        return None
    rng = np.random.default_rng([int(seed), 2])
    if rng.uniform() >= share:
        return None
    if rng.uniform() < 0.5:
        v = float(rng.uniform(0.35, 0.95))
        return (round(v, 4),) * 3
    rgb = colorsys.hsv_to_rgb(*_hsv(rng))
    return tuple(round(float(c), 4) for c in rgb)


def draw_sample(seed: int, category: str, index: int, n_models: int, viewpoints: str = "prior",
                viewpoint_kde: ViewpointKDE | None = None, truncation_kde: TruncationKDE | None = None,
                have_photos: bool = False, crop: str = "truncated") -> SampleSpec:
    """All random choices of sample ``index`` (model ``index % n_models``: each model gets an equal share).

    crop: "truncated" (Render for CNN's truncation crops) or "box" (the object's tight box,
    as Pascal3D+ test crops cut at the ground-truth box); both draw the same random numbers,
    so the two sets differ only in their crops.
    """
    rng = sample_rng(seed, category, index)
    a, e, t, d = sample_viewpoint(rng, category, viewpoints, viewpoint_kde)
    lights = sample_lights(rng)
    trunc = sample_truncation(rng, truncation_kde)
    if crop == "box":
        trunc = np.zeros(4)
    u = rng.uniform()
    kind = "grey" if u < 0.2 else ("photo" if have_photos else "procedural")
    return SampleSpec(
        category=category, index=int(index), model=int(index % n_models), azimuth=a, elevation=e, theta=t,
        distance=d, lights=lights, truncation=trunc, background_kind=kind,
        background_choice=float(rng.uniform()), background_window=tuple(float(x) for x in rng.uniform(size=3)),
        grey=float(rng.uniform() * 255.0), seed=int(seed), material_seed=int(rng.integers(2 ** 31)),
    )
