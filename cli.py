"""bindelta's command line: a thin typer layer, one command per stage, no logic of its own.

Installed as the ``bindelta`` console script; ``python cli.py ...`` from a checkout
works the same.
"""
from __future__ import annotations

import sys
from pathlib import Path

if __name__ == "__main__" and not __package__:  # `python cli.py` from a checkout
    _here = Path(__file__).resolve().parent
    # The checkout root holds folders named data/, train/, evaluate/: keep them off
    # sys.path so that they never shadow other packages of those names.
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    try:
        import bindelta  # noqa: F401  (installed, e.g. `pip install -e .`)
    except ImportError:  # not installed: load the checkout itself as the package
        import importlib.util

        _spec = importlib.util.spec_from_file_location(
            "bindelta", _here / "__init__.py", submodule_search_locations=[str(_here)]
        )
        _module = importlib.util.module_from_spec(_spec)
        sys.modules["bindelta"] = _module
        _spec.loader.exec_module(_module)

from typing import Optional

import typer

app = typer.Typer(
    name="bindelta",
    help="Synthetic CAD renders and the bin & delta 3D pose estimators (Mahendran, Ali, Vidal, BMVC 2018).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """bindelta: render CAD models offscreen, train and evaluate bin & delta pose models."""


def _fail(message: str, code: int = 1) -> None:
    """Print one line to stderr and exit."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "not installed"


@app.command()
def info(
    root: Optional[Path] = typer.Option(None, help="Pascal3D+ release 1.1 root (default: $BINDELTA_PASCAL3D)."),
    backend: Optional[str] = typer.Option(
        None, help="Offscreen OpenGL backend: osmesa (CPU) or egl (GPU). Default: $PYOPENGL_PLATFORM or osmesa."
    ),
    sheet: Optional[Path] = typer.Option(None, help="Also save a contact sheet of the test scene to this PNG."),
) -> None:
    """Versions, the renderer backend (renders a test scene), torch devices, and data/weights locations.

    Exits non-zero, with the reason, when offscreen rendering does not work.
    """
    import platform

    import bindelta
    from bindelta.data.pascal3d import DOWNLOAD_HINT, ENV_VAR, check_layout, resolve_root
    from bindelta.render.backend import RenderBackendError, select_backend

    typer.echo(f"bindelta     {bindelta.__version__}  (python {platform.python_version()}, {sys.platform})")
    for dist in ("torch", "torchvision", "pyrender2", "PyOpenGL", "trimesh", "numpy", "scikit-learn"):
        typer.echo(f"{dist:<12} {_version(dist)}")

    # --- renderer -----------------------------------------------------------
    render_error = None
    try:
        name = select_backend(backend)
        typer.echo(f"renderer     backend {name} (PYOPENGL_PLATFORM={name}; choose with --backend osmesa|egl)")
        render_ok_line = _check_offscreen(name, sheet)
        typer.echo(f"offscreen    ok: {render_ok_line}")
    except RenderBackendError as exc:
        render_error = str(exc)
        typer.echo(f"offscreen    FAILED: {render_error}")

    # --- torch --------------------------------------------------------------
    import torch

    devices = ["cpu"]
    if torch.cuda.is_available():
        devices += [f"cuda:{i} ({torch.cuda.get_device_name(i)})" for i in range(torch.cuda.device_count())]
    cuda_build = torch.version.cuda or "none"
    typer.echo(f"torch        devices: {', '.join(devices)}  (CUDA build: {cuda_build}, threads: {torch.get_num_threads()})")

    # --- data and weights ---------------------------------------------------
    p3d = resolve_root(root)
    if p3d is None:
        typer.echo(f"pascal3d     not set: pass --root or set {ENV_VAR}. {DOWNLOAD_HINT}")
    elif not p3d.is_dir():
        typer.echo(f"pascal3d     {p3d}: no such folder")
    else:
        layout = check_layout(p3d)
        missing = [k for k, ok in layout.items() if not ok]
        state = "layout ok" if not missing else "missing " + ", ".join(missing)
        typer.echo(f"pascal3d     {p3d}: {state}")
    from bindelta.train.weights import cached_weights_file, hub_checkpoint_dir

    cached = cached_weights_file("resnet50")
    typer.echo(
        f"weights      --weights PATH, else the torch hub cache {hub_checkpoint_dir()}: "
        + (f"resnet50 found ({cached.name})" if cached else "no resnet50 weights there (never downloaded)")
    )
    if render_error:
        _fail(f"offscreen rendering does not work: {render_error}")


def _check_offscreen(backend: str, sheet: Optional[Path]) -> str:
    """Render the test scene; returns a one-line summary (raises RenderBackendError)."""
    import time

    from bindelta.render.backend import RenderBackendError
    from bindelta.render.offscreen import OffscreenRenderer
    from bindelta.render.testscene import TEST_DISTANCE, TEST_YFOV_DEG, orientation_scene, write_test_sheet

    t0 = time.perf_counter()
    with OffscreenRenderer(64, 64, backend=backend) as renderer:
        view = renderer.render(orientation_scene(), 30, 15, 0, TEST_DISTANCE, TEST_YFOV_DEG)
        gl = renderer.gl_renderer_name()
    seconds = time.perf_counter() - t0
    if not view.mask.any():
        raise RenderBackendError("the test scene rendered as an empty image")
    line = f"rendered a 64x64 test scene in {seconds:.2f} s on {gl} ({view.mask.mean():.0%} object pixels)"
    if sheet is not None:
        path = write_test_sheet(sheet, backend=backend)
        line += f"; contact sheet written to {path}"
    return line


# --------------------------------------------------------------------------- #
# assets
# --------------------------------------------------------------------------- #
assets_app = typer.Typer(help="The bundled procedural CAD library (12 categories) and loading real CAD files.",
                         no_args_is_help=True)
app.add_typer(assets_app, name="assets")

_LIBRARY_OPT = typer.Option(None, help="Library folder (default: $BINDELTA_LIBRARY or assets/library).")


def _library(library: Optional[Path], variants: int = 10) -> Path:
    """The library folder, built first (with a progress line) when missing or stale."""
    from bindelta.assets.library import LibraryError, ensure_library, is_current

    if not is_current(library, variants):
        typer.echo("building the procedural CAD library (first use or generator changed) ...", err=True)
    try:
        return ensure_library(library, variants=variants)
    except LibraryError as exc:
        _fail(str(exc))


@assets_app.command("list")
def assets_list(
    category: Optional[str] = typer.Option(None, help="Only this category."),
    split: Optional[str] = typer.Option(None, help="Only train or test models."),
    library: Optional[Path] = _LIBRARY_OPT,
    as_json: bool = typer.Option(False, "--json", help="One JSON object per model."),
) -> None:
    """List the library's models: id, category, split, faces, kind."""
    import json as _json

    from bindelta.assets.library import LibraryError, library_models, read_manifest

    lib = _library(library)
    variants = read_manifest(lib)["variants"]
    try:
        models = library_models(lib, category=category, split=split)
    except LibraryError as exc:
        _fail(str(exc))
    if as_json:
        for m in models:
            typer.echo(_json.dumps({"id": m.id, "category": m.category, "split": m.split, "file": str(m.path),
                                    "faces": m.faces, "params": m.params}))
        return
    typer.echo(f"{'id':<18}{'category':<13}{'split':<7}{'faces':>7}  kind")
    for m in models:
        kind = m.params.get("style") or m.params.get("kind") or m.params.get("shape") or ""
        typer.echo(f"{m.id:<18}{m.category:<13}{m.split:<7}{m.faces:>7}  {kind}")
    cats = sorted({m.category for m in models})
    n_train = sum(m.split == "train" for m in models)
    typer.echo(f"{len(models)} models in {len(cats)} categories ({n_train} train, {len(models) - n_train} test); "
               f"{variants} per category in {lib}")


@assets_app.command("build")
def assets_build(
    variants: int = typer.Option(10, help="Models per category (the first 10 are the same for any N)."),
    out: Optional[Path] = typer.Option(None, help="Where to write it (default: the library folder)."),
    check: bool = typer.Option(False, help="Rebuild in a temporary folder and compare bytes with the existing library."),
) -> None:
    """Regenerate the procedural library from code (deterministic, bit-for-bit)."""
    import tempfile

    from bindelta.assets.library import LibraryError, build_library, default_library_dir, read_manifest

    target = out or default_library_dir()
    try:
        if check:
            old = read_manifest(target)
            with tempfile.TemporaryDirectory() as tmp:
                new = read_manifest(build_library(Path(tmp) / "lib", variants=old["variants"]).parent)
            a = {e["id"]: e["sha256"] for e in old["models"]}
            b = {e["id"]: e["sha256"] for e in new["models"]}
            differ = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
            if differ:
                _fail(f"{len(differ)} of {len(a)} models differ from a rebuild (e.g. {', '.join(differ[:5])}); "
                      f"run: bindelta assets build")
            typer.echo(f"{len(a)} models in {target}: bit-for-bit identical to a rebuild from code")
            return
        last = {"cat": None}

        def progress(done, total, mid):
            cat = mid.rsplit("_", 1)[0]
            if cat != last["cat"]:
                last["cat"] = cat
                typer.echo(f"  [{done:>4}/{total}] {cat}")

        manifest = build_library(target, variants=variants, progress=progress)
    except LibraryError as exc:
        _fail(str(exc))
    m = read_manifest(manifest.parent)
    typer.echo(f"wrote {len(m['models'])} models ({variants} per category) and {manifest}")


@assets_app.command("sheet")
def assets_sheet(
    out: Path = typer.Option(..., help="PNG to write."),
    category: Optional[str] = typer.Option(None, help="Only this category (library models)."),
    views: str = typer.Option("default", help="Comma list of front, side, back, above, default (= 30:15) or AZ:EL[:THETA]."),
    models: Optional[Path] = typer.Option(None, help="Draw these model files instead (a file or folder), e.g. to check a frame."),
    frame: Optional[str] = typer.Option(None, help="Axes of --models files: pascal3d, shapenet or UP,FRONT (e.g. +y,+x)."),
    size: int = typer.Option(112, help="Tile size in pixels."),
    per_category: Optional[int] = typer.Option(None, help="Only the first N library models of each category."),
    library: Optional[Path] = _LIBRARY_OPT,
    backend: Optional[str] = typer.Option(None, help="osmesa or egl."),
) -> None:
    """A contact sheet of every model (default view: azimuth 30, elevation 15)."""
    from bindelta.assets.library import LibraryError, library_models
    from bindelta.assets.loaders import AssetError, list_models, load_model
    from bindelta.render.backend import RenderBackendError
    from bindelta.render.preview import models_sheet, parse_views

    try:
        view_list = parse_views(views)
        if models is not None:
            refs = list_models(models)
            loaded = []
            for ref in refs:
                try:
                    loaded.append(load_model(ref, frame=frame))
                except AssetError as exc:
                    typer.echo(f"skipped: {exc}", err=True)
            for lm in loaded:
                for w in lm.warnings:
                    typer.echo(f"warning: {w}", err=True)
            labels = [Path(lm.path).stem if "#" not in lm.path else Path(lm.path).name for lm in loaded]
        else:
            entries = library_models(_library(library), category=category, variants=per_category)
            loaded = [load_model(e.path, frame="pascal3d") for e in entries]
            labels = [f"{e.id}{' (test)' if e.split == 'test' else ''}" for e in entries]
        if not loaded:
            _fail("no usable models to draw")
        path = models_sheet(loaded, labels, out, views=view_list, size=size, backend=backend)
    except (ValueError, AssetError, LibraryError, RenderBackendError) as exc:
        _fail(str(exc))
    typer.echo(f"wrote {path} ({len(loaded)} models x {len(view_list)} views)")


# --------------------------------------------------------------------------- #
# render
# --------------------------------------------------------------------------- #
@app.command()
def render(
    category: str = typer.Option(..., help="A Pascal3D+ category, several (car,chair), or all."),
    n: int = typer.Option(..., help="Samples per category."),
    out: Path = typer.Option(..., help="Data folder: writes OUT/{category}/shard-*.tar and manifest.json."),
    models: Optional[Path] = typer.Option(None, help="Mesh file, folder, ShapeNetCore synset folder or Pascal3D+ CAD/ "
                                                     "(default: the bundled library). With --category all: a folder "
                                                     "holding {category}/, {synset}/ or {category}.mat."),
    frame: Optional[str] = typer.Option(None, help="Axes of --models files: pascal3d, shapenet or UP,FRONT (default by source)."),
    backgrounds: Optional[Path] = typer.Option(None, help="SUN397-style folder of photos (default: procedural clutter)."),
    size: int = typer.Option(224, help="Output image side in pixels."),
    seed: int = typer.Option(0, help="Seed: sample i depends only on (seed, category, i)."),
    workers: int = typer.Option(1, help="Local render processes (one GL context each)."),
    ray: Optional[str] = typer.Option(None, help="Run the shard tasks on a Ray cluster at this address ('local' starts one)."),
    shard_size: int = typer.Option(1000, help="Samples per shard."),
    save_masks: bool = typer.Option(False, help="Also write {key}.mask.png."),
    viewpoints: str = typer.Option("prior", help="prior (built-in), kde (fitted to --pascal3d) or uniform (SO(3))."),
    pascal3d: Optional[Path] = typer.Option(None, help="Pascal3D+ root: fit the viewpoint and truncation KDEs to VOC train."),
    preview: Optional[Path] = typer.Option(None, help="Write a labelled contact sheet of the first 64 samples (PNG)."),
    image_format: str = typer.Option("jpg", "--format", help="jpg or png."),
    supersample: int = typer.Option(1, help="Render at k x size and average (anti-aliasing)."),
    backend: Optional[str] = typer.Option(None, help="osmesa (CPU) or egl (GPU)."),
) -> None:
    """Render Render-for-CNN-style training images of CAD models, resumably, in shards."""
    from bindelta import CATEGORIES
    from bindelta.assets.library import LibraryError
    from bindelta.render.job import RenderConfig, RenderJobError, run_render_job

    cats = list(CATEGORIES) if category == "all" else [c.strip() for c in category.split(",") if c.strip()]
    config = RenderConfig(
        categories=cats, n=n, out=out, models=str(models) if models else None, frame=frame,
        backgrounds=str(backgrounds) if backgrounds else None, size=size, seed=seed, workers=workers,
        ray_address=ray, shard_size=shard_size, save_masks=save_masks, viewpoints=viewpoints,
        pascal3d=str(pascal3d) if pascal3d else None, image_format=image_format, supersample=supersample,
        backend=backend,
    )
    try:
        manifests = run_render_job(config)
    except (RenderJobError, LibraryError) as exc:
        _fail(str(exc))
    for c, m in manifests.items():
        typer.echo(f"{c}: {m['n']} samples in {len(m['shards'])} shards, {len(m['models'])} models -> {out / c}")
    if preview is not None:
        from bindelta.render.preview import dataset_preview

        path = dataset_preview(out / cats[0], preview)
        typer.echo(f"preview of the first 64 {cats[0]} samples: {path}")


# --------------------------------------------------------------------------- #
# data
# --------------------------------------------------------------------------- #
data_app = typer.Typer(help="Datasets: Pascal3D+ splits as released and rendered data.", no_args_is_help=True)
app.add_typer(data_app, name="data")
_SPLIT_OPT = typer.Option(..., help="imagenet-train, imagenet-val, pascal-train, pascal-val, train "
                                    "(= imagenet-train + imagenet-val + pascal-train), or rendered.")
_ROOT_OPT = typer.Option(None, help="Pascal3D+ root (default $BINDELTA_PASCAL3D), or the DATA folder for --split rendered.")
_CATEGORY_OPT = typer.Option(None, help="Only this category.")
_KEEP_DIFFICULT_OPT = typer.Option(False, help="Keep difficult objects in pascal-val (the paper's own code did).")
_STRICT_OPT = typer.Option(False, help="Fail on the first unreadable annotation or missing image.")
_MODELS_OPT = typer.Option(None, help="--split rendered: only samples of train or test models.")


def _load_data_split(split, root, category, keep_difficult, strict, models):
    """(samples as JSON dicts, skipped lines) of a Pascal3D+ split or of rendered data; skipped
    files are named on stderr."""
    cats = [category] if category else None
    if split == "rendered":
        from bindelta.data.rendered import RenderedDataError, load_rendered

        if root is None:
            _fail("--split rendered needs --root DATA (the folder bindelta render wrote)")
        try:
            return [s.to_json() for s in load_rendered(root, cats, models)], []
        except RenderedDataError as exc:
            _fail(str(exc))
    from bindelta.data.pascal3d import Pascal3DError, load_split

    try:
        result = load_split(root, split, cats, keep_difficult=keep_difficult, strict=strict)
    except Pascal3DError as exc:
        _fail(str(exc))
    for line in result.skipped:
        typer.echo(f"skipped: {line}", err=True)
    return [s.to_json() for s in result.samples], result.skipped


@data_app.command("summary")
def data_summary(
    split: str = _SPLIT_OPT,
    root: Optional[Path] = _ROOT_OPT,
    category: Optional[str] = _CATEGORY_OPT,
    keep_difficult: bool = _KEEP_DIFFICULT_OPT,
    strict: bool = _STRICT_OPT,
    models: Optional[str] = _MODELS_OPT,
    as_json: bool = typer.Option(False, "--json", help="Print {split, counts, total, skipped} as JSON."),
) -> None:
    """Objects per category and in total (pascal-val: beside the full release's standard counts)."""
    import json as _json

    from bindelta import CATEGORIES
    from bindelta.data.pascal3d import PASCAL_VAL_COUNTS

    samples, skipped = _load_data_split(split, root, category, keep_difficult, strict, models)
    counts = {c: 0 for c in ([category] if category else CATEGORIES)}
    for s in samples:
        counts[s["category"]] = counts.get(s["category"], 0) + 1
    if as_json:
        typer.echo(_json.dumps({"split": split, "counts": counts, "total": sum(counts.values()), "skipped": len(skipped)}))
        return
    standard = split == "pascal-val" and not keep_difficult
    typer.echo(f"{'category':<13}{'objects':>8}" + (f"{'release 1.1':>13}" if standard else ""))
    for c, n in counts.items():
        typer.echo(f"{c:<13}{n:>8}" + (f"{PASCAL_VAL_COUNTS[c]:>13}" if standard else ""))
    total = sum(counts.values())
    ref = sum(PASCAL_VAL_COUNTS[c] for c in counts)
    typer.echo(f"{'total':<13}{total:>8}" + (f"{ref:>13}" if standard else "") + f"   ({len(skipped)} skipped)")


@data_app.command("list")
def data_list(
    split: str = _SPLIT_OPT,
    root: Optional[Path] = _ROOT_OPT,
    category: Optional[str] = _CATEGORY_OPT,
    keep_difficult: bool = _KEEP_DIFFICULT_OPT,
    strict: bool = _STRICT_OPT,
    models: Optional[str] = _MODELS_OPT,
    as_json: bool = typer.Option(False, "--json", help="One JSON object per line."),
) -> None:
    """One line per object: id, category, image, box and viewpoint (--json adds the rotation)."""
    import json as _json

    samples, _ = _load_data_split(split, root, category, keep_difficult, strict, models)
    for s in samples:
        if as_json:
            typer.echo(_json.dumps(s))
        else:
            box = ",".join(f"{v:g}" for v in s["bbox"])
            typer.echo(f"{s['id']}  {s['category']}  a={s['azimuth']:.1f} e={s['elevation']:.1f} "
                       f"t={s['theta']:.1f} d={s['distance']:.2f}  box={box}  {s['image']}")


@data_app.command("jitter")
def data_jitter(
    split: str = typer.Option("train", help="A Pascal3D+ training split."),
    root: Optional[Path] = _ROOT_OPT,
    out: Path = typer.Option(..., help="Folder to write OUT/{category}/shard-*.tar (read back as --split rendered)."),
    variants: str = typer.Option("paper", help="paper (the authors' 90 per object) or a number of continuous draws."),
    category: Optional[str] = typer.Option(None, help="Only this category."),
    size: int = typer.Option(224, help="Crop side in pixels."),
    seed: int = typer.Option(0, help="Seed of the continuous draws."),
) -> None:
    """Offline 3D pose jitter: write each object's variants like the authors' released code."""
    from tqdm import tqdm

    from bindelta.data.offline import write_jitter_variants
    from bindelta.data.pascal3d import Pascal3DError, load_split

    if variants != "paper" and not variants.isdigit():
        _fail(f"--variants must be paper or a positive number (got {variants!r})")
    try:
        result = load_split(root, split, [category] if category else None)
    except Pascal3DError as exc:
        _fail(str(exc))
    for line in result.skipped:
        typer.echo(f"skipped: {line}", err=True)
    with tqdm(total=len(result.samples), unit="obj", file=sys.stderr) as bar:
        written = write_jitter_variants(result.samples, out, variants if variants == "paper" else int(variants),
                                        size=size, seed=seed, progress=bar.update)
    for c, n in written.items():
        typer.echo(f"{c}: {n} variants -> {out / c}")


# --------------------------------------------------------------------------- #
# train
# --------------------------------------------------------------------------- #
@app.command()
def train(
    model: Optional[str] = typer.Argument(None, help="One of the 11 models (bindelta train --list)."),
    list_models: bool = typer.Option(False, "--list", help="Print the 11 models, one line each."),
    list_backbones: bool = typer.Option(False, "--list-backbones", help="Print the feature networks and their weights."),
    rendered: Optional[Path] = typer.Option(None, help="Rendered data (bindelta render's --out); train models only."),
    pascal3d: Optional[Path] = typer.Option(None, help="Pascal3D+ root for the real training crops (split train)."),
    out: Optional[Path] = typer.Option(None, help="Run folder."),
    preset: str = typer.Option("quick", help="paper (ResNet-50, 224 px, the authors' epochs; for a GPU) or quick "
                                             "(EfficientNet-Lite0 at 64 px; a 2-core CPU, minutes)."),
    epochs: Optional[int] = typer.Option(None, help="Epochs (the learning rate drops by --lr-decay each epoch)."),
    steps_per_epoch: Optional[int] = typer.Option(None, help="Batches per epoch (default: the preset's; paper: the "
                                                             "authors' epoch)."),
    init_steps: Optional[int] = typer.Option(None, help="M_G, M_G+: steps of the M_S / M_S+ warm-up (default one epoch)."),
    alpha: Optional[str] = typer.Option(None, help="Weight of the regression term: a number, or 'adaptive' (the "
                                                   "authors' 1 / previous loss); default the paper's per model."),
    gamma: Optional[float] = typer.Option(None, help="M_P, M_P+: sharpness of the soft assignment (default 10, the "
                                                     "authors')."),
    kmeans: Optional[int] = typer.Option(None, help="K of the pose dictionary (default: the model's, "
                                                    "bindelta train --list)."),
    trials: int = typer.Option(1, help="Independent runs (seeds seed, seed+1, ...) into OUT/trial-k."),
    resume: bool = typer.Option(False, help="Continue the run in OUT (after a kill: the same result as uninterrupted)."),
    backbone: Optional[str] = typer.Option(None, help="Feature network (bindelta train --list-backbones)."),
    weights: Optional[Path] = typer.Option(None, help="ImageNet weights of the backbone (a state_dict file; default: "
                                                      "the bundled or cached ones)."),
    pretrained: bool = typer.Option(True, help="Start from ImageNet weights when they are here (--no-pretrained: "
                                               "random)."),
    size: Optional[int] = typer.Option(None, help="Input image side."),
    lr: Optional[float] = typer.Option(None, help="Adam learning rate."),
    lr_decay: Optional[float] = typer.Option(None, help="Learning-rate factor per epoch."),
    real_per_category: Optional[int] = typer.Option(None, help="Real images per category per batch."),
    rendered_per_category: Optional[int] = typer.Option(None, help="Rendered images per category per batch."),
    workers: Optional[int] = typer.Option(None, help="DataLoader workers (0: load in the training process)."),
    cache_images: Optional[bool] = typer.Option(None, help="Keep decoded renders in memory."),
    seed: int = typer.Option(0, help="Seed."),
    device: Optional[str] = typer.Option(None, help="cpu, cuda, cuda:1 (default: CUDA when present)."),
) -> None:
    """Train one of the paper's models (on one CPU/GPU, or many under torchrun)."""
    from bindelta.train.models import MODELS

    if list_models:
        for name, spec in MODELS.items():
            k = f"K {spec.K:<3}" if spec.K else "     "
            a = f"alpha {spec.alpha:g}" if spec.head == "bindelta" else ""
            typer.echo(f"{name:<5} {k} {a:<9} {spec.summary}")
        return
    if list_backbones:
        from bindelta.train.backbones import describe

        for row in describe():
            norm = f"mean {row['mean']} std {row['std']}"
            here = f"here: {row['here']}" if row["here"] else "not here"
            typer.echo(f"{row['name']:<20} {row['features']:>5}-d  {norm:<48} {row['weights']}; {here}")
        return
    if model is None or out is None:
        _fail("give a MODEL and --out RUN (bindelta train --list shows the models)")
    from bindelta.train.trainer import TrainConfig, TrainingError, train_trials

    alpha_value = None
    if alpha is not None:
        try:
            alpha_value = alpha if alpha == "adaptive" else float(alpha)
        except ValueError:
            _fail(f"--alpha {alpha!r}: give a number or 'adaptive'", code=2)
    try:
        cfg = TrainConfig.resolve(
            model, str(out), preset, rendered=str(rendered) if rendered else None,
            pascal3d=str(pascal3d) if pascal3d else None, epochs=epochs, steps_per_epoch=steps_per_epoch,
            init_steps=init_steps, alpha=alpha_value, gamma=gamma, kmeans=kmeans, backbone=backbone,
            weights=str(weights) if weights else None, pretrained=pretrained, size=size, lr=lr, lr_decay=lr_decay,
            real_per_category=real_per_category, rendered_per_category=rendered_per_category, workers=workers,
            cache_images=cache_images, seed=seed, device=device)
        paths = train_trials(cfg, trials=trials, resume=resume)
    except (TrainingError, KeyError, ValueError) as exc:
        _fail(str(exc).strip("'\""))
    for p in paths:
        typer.echo(f"checkpoint: {p}")


# --------------------------------------------------------------------------- #
# evaluate
# --------------------------------------------------------------------------- #
@app.command("eval")
def eval_(
    split: str = typer.Option(..., help="pascal-val (a Pascal3D+ root) or rendered (a DATA folder)."),
    root: Optional[Path] = typer.Option(None, help="Pascal3D+ root (default $BINDELTA_PASCAL3D) or DATA."),
    checkpoint: Path = typer.Option(..., help="Run folder (or one holding trial-k/ runs)."),
    out: Optional[Path] = typer.Option(None, help="Where to write metrics, tables, predictions and PNGs "
                                                  "(default RUN/eval-SPLIT)."),
    models: str = typer.Option("test", help="--split rendered: test (held-out models), train or all."),
    keep_difficult: bool = typer.Option(False, help="pascal-val: keep difficult objects."),
    top_k: int = typer.Option(3, help="Bins with probabilities per prediction (bin models)."),
    batch: int = typer.Option(64, help="Batch size."),
    pictures: bool = typer.Option(True, help="Write the PNGs."),
    as_json: bool = typer.Option(False, "--json", help="Print metrics.json to stdout."),
    device: Optional[str] = typer.Option(None, help="cpu or cuda."),
) -> None:
    """MedErr and Acc_pi/6 per category and mean, in the paper's layout (beside its numbers on pascal-val)."""
    import json as _json

    from bindelta.evaluate.evaluator import EvaluationError, evaluate_run

    try:
        m = evaluate_run(checkpoint, split, root, out, models=None if models == "all" else models,
                         keep_difficult=keep_difficult, batch=batch, top_k=top_k, device=device, pictures=pictures,
                         log=lambda msg: typer.echo(msg, err=True))
    except EvaluationError as exc:
        _fail(str(exc))
    table = m.pop("table")
    if as_json:
        typer.echo(_json.dumps(m))
    else:
        typer.echo(f"{m['model']} on {split}:")
        typer.echo(table, nl=False)
        if m.get("paper"):
            typer.echo(f"(paper rows: {m['paper']['citation']}, {m['paper']['source']}: K {m['paper']['K']}, "
                       f"alpha {m['paper']['alpha']}, as this run)")
        elif split == "pascal-val":
            typer.echo(f"(no published row was trained with this run's K {m.get('K')} and alpha {m.get('alpha')})")


@app.command()
def compare(
    runs: list[Path] = typer.Argument(..., help="Run folders evaluated with bindelta eval."),
    split: str = typer.Option("pascal-val", help="Which evaluation to compare (RUN/eval-SPLIT)."),
    out: Optional[Path] = typer.Option(None, help="Also write the tables (markdown) and the models figure here."),
) -> None:
    """One table across models (the paper's Table 1 and 2 layout; mean +- std over trials)."""
    from bindelta.evaluate.evaluator import EvaluationError, compare_runs

    try:
        typer.echo(compare_runs(runs, split, out), nl=False)
    except EvaluationError as exc:
        _fail(str(exc))


@app.command()
def report(
    runs: list[Path] = typer.Argument(..., help="Run folders evaluated with bindelta eval."),
    split: str = typer.Option("rendered", help="Which evaluation (RUN/eval-SPLIT)."),
    out: Path = typer.Option(..., help="The markdown file to write."),
) -> None:
    """A markdown report: each run's table and pictures, and a random-pose reference."""
    from bindelta.evaluate.report import write_report

    try:
        path = write_report(runs, split, out, commands=[f"bindelta {' '.join(sys.argv[1:])}"])
    except FileNotFoundError as exc:
        _fail(str(exc))
    typer.echo(f"report: {path}")
    typer.echo(path.read_text().split("## Against the random reference")[-1].strip())


@app.command("predict")
def predict_(
    image: Path = typer.Argument(..., help="A photo."),
    category: str = typer.Option(..., help="The object's category."),
    checkpoint: Path = typer.Option(..., help="Run folder."),
    bbox: Optional[str] = typer.Option(None, help="x1,y1,x2,y2 box of the object (pixels; default the whole image)."),
    top_k: int = typer.Option(3, help="Hypotheses to print (bin models)."),
    overlay: Optional[Path] = typer.Option(None, help="Write the photo with the CAD model drawn at the predicted pose."),
    as_json: bool = typer.Option(False, "--json", help="Print the prediction as JSON."),
) -> None:
    """The 3D pose of one object: azimuth, elevation, theta, axis-angle, R and the top-k hypotheses."""
    import json as _json

    from bindelta.evaluate.predict import PredictInputError, overlay as draw_overlay, predict_image
    from bindelta.train.checkpoint import CheckpointError

    try:
        result = predict_image(image, category, checkpoint, bbox, top_k)
    except (PredictInputError, CheckpointError) as exc:
        _fail(str(exc), code=2)
    if overlay is not None:
        draw_overlay(image, result, overlay)
    if as_json:
        typer.echo(_json.dumps(result))
        return
    typer.echo(f"{result['model']} {category}: azimuth {result['azimuth']:.1f}  elevation {result['elevation']:.1f}  "
               f"theta {result['theta']:.1f} (degrees)")
    typer.echo("axis-angle " + " ".join(f"{v:.4f}" for v in result["axis_angle"]))
    for row in result["rotation"]:
        typer.echo("R  " + " ".join(f"{v:8.4f}" for v in row))
    for j, h in enumerate(result.get("top_k", [])):
        typer.echo(f"hypothesis {j + 1}: bin {h['bin']:3d}  p={h['probability']:.3f}  azimuth {h['azimuth']:.1f}  "
                   f"elevation {h['elevation']:.1f}  theta {h['theta']:.1f}")
    if overlay is not None:
        typer.echo(f"overlay: {overlay}")


def main() -> None:
    """Entry point of the ``bindelta`` console script."""
    app()


if __name__ == "__main__":
    main()
