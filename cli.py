"""bindelta's command line: a thin typer layer. Each command parses its options, calls one
library function of its stage and prints; no logic of its own.

Installed as the ``bindelta`` console script; ``python cli.py ...`` from a checkout works
the same. Every expected bad input or failure is a :class:`bindelta.errors.BindeltaError`:
:func:`main` prints it as one line (``error: ...``) and exits with its code (2: bad input,
1: the work failed). Anything else is a bug and keeps its traceback.
"""
from __future__ import annotations

import logging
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

from bindelta.errors import LIMIT_ERRNOS, BindeltaError, check_output, record_output, write_failure

app = typer.Typer(
    name="bindelta",
    help="Synthetic CAD renders and the bin & delta 3D pose estimators (Mahendran, Ali, Vidal, BMVC 2018).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


class _LineFormatter(logging.Formatter):
    """The library's log records as the CLI's lines: a warning as ``warning: ...``, the rest as
    they are (the library's messages are written as whole lines)."""

    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        return f"warning: {msg}" if record.levelno >= logging.WARNING else msg


#: set by -v: an error's line is followed by the chain of causes behind it
_VERBOSE = {"on": False}


def setup_logging(level: int = logging.INFO) -> None:
    """One stderr handler on the ``bindelta`` logger (the library logs through
    ``logging.getLogger(__name__)`` and never configures logging itself)."""
    logger = logging.getLogger("bindelta")
    for h in list(logger.handlers):
        if getattr(h, "_bindelta_cli", False):
            logger.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler._bindelta_cli = True
    handler.setFormatter(_LineFormatter())
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False


@app.callback()
def _root(
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Debug lines too, and an error's causes."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only warnings and errors."),
) -> None:
    """bindelta: render CAD models offscreen, train and evaluate bin & delta pose models."""
    _VERBOSE["on"] = verbose
    setup_logging(logging.DEBUG if verbose else logging.WARNING if quiet else logging.INFO)


def _echo_err(msg: str) -> None:
    typer.echo(msg, err=True)


def _image_file(option: str, path: Optional[Path], overwrite: bool = False, inputs=()) -> None:
    """Refuse, before any work, a picture to write that is not .png / .jpg, or whose path is
    an input, inside the CAD library, or a file bindelta did not write (bindelta.errors.check_output)."""
    if path is not None and path.suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise BindeltaError(f"{option} {path}: give a .png or .jpg file name")
    if path is not None:
        check_output(path, option, inputs, overwrite)


def _written(path: Optional[Path]) -> None:
    """Note an output file as bindelta's (so that the next run may replace it, and only it)."""
    if path is not None and Path(path).is_file():
        record_output(path)


_OVERWRITE = typer.Option(False, "--overwrite", help="Replace an existing output file that bindelta did not write.")


# --------------------------------------------------------------------------- #
# info
# --------------------------------------------------------------------------- #
@app.command()
def info(
    root: Optional[Path] = typer.Option(None, help="Pascal3D+ release 1.1 root (default: $BINDELTA_PASCAL3D)."),
    backend: Optional[str] = typer.Option(
        None, help="Offscreen OpenGL backend: osmesa (CPU) or egl (GPU). Default: $PYOPENGL_PLATFORM or osmesa."
    ),
    sheet: Optional[Path] = typer.Option(None, help="Also save a contact sheet of the test scene to this PNG."),
    overwrite: bool = _OVERWRITE,
) -> None:
    """Versions, the renderer backend (renders a test scene), torch devices, and data/weights locations.

    Exits non-zero, with the reason, when offscreen rendering does not work.
    """
    import platform

    from bindelta import __version__, package_versions
    from bindelta.data.pascal3d import DOWNLOAD_HINT, ENV_VAR, check_layout, resolve_root
    from bindelta.render.backend import RenderBackendError, select_backend
    from bindelta.render.testscene import check_offscreen

    _image_file("--sheet", sheet, overwrite)
    typer.echo(f"bindelta     {__version__}  (python {platform.python_version()}, {sys.platform})")
    dists = ("torch", "torchvision", "timm", "pyrender2", "PyOpenGL", "trimesh", "numpy", "scikit-learn")
    versions = package_versions(*dists)
    for dist in dists:
        typer.echo(f"{dist:<12} {versions[dist]}")
    render_error = None
    try:
        name = select_backend(backend)
        typer.echo(f"renderer     backend {name} (PYOPENGL_PLATFORM={name}; choose with --backend osmesa|egl)")
        typer.echo(f"offscreen    ok: {check_offscreen(name, sheet)}")
        _written(sheet)
    except RenderBackendError as exc:
        render_error = str(exc)
        typer.echo(f"offscreen    FAILED: {render_error}")

    import torch

    devices = ["cpu"]
    if torch.cuda.is_available():
        devices += [f"cuda:{i} ({torch.cuda.get_device_name(i)})" for i in range(torch.cuda.device_count())]
    typer.echo(f"torch        devices: {', '.join(devices)}  (CUDA build: {torch.version.cuda or 'none'}, "
               f"threads: {torch.get_num_threads()})")
    p3d = resolve_root(root)
    if p3d is None:
        typer.echo(f"pascal3d     not set: pass --root or set {ENV_VAR}. {DOWNLOAD_HINT}")
    elif not p3d.is_dir():
        typer.echo(f"pascal3d     {p3d}: no such folder")
    else:
        missing = [k for k, ok in check_layout(p3d).items() if not ok]
        typer.echo(f"pascal3d     {p3d}: {'layout ok' if not missing else 'missing ' + ', '.join(missing)}")
    from bindelta.train.backbones import describe

    for row in describe():
        if row["here"]:
            typer.echo(f"weights      {row['name']}: {row['weights']} ({row['here']})")
    typer.echo("weights      other backbones: --weights PATH or the torch hub cache (never downloaded; "
               "bindelta train --list-backbones)")
    if render_error:
        raise RenderBackendError(f"offscreen rendering does not work: {render_error}")


# --------------------------------------------------------------------------- #
# assets
# --------------------------------------------------------------------------- #
assets_app = typer.Typer(help="The bundled procedural CAD library (12 categories) and loading real CAD files.",
                         no_args_is_help=True)
app.add_typer(assets_app, name="assets")

_LIBRARY_OPT = typer.Option(None, help="Library folder (default: $BINDELTA_LIBRARY or assets/library).")


@assets_app.command("list")
def assets_list(
    category: Optional[str] = typer.Option(None, help="Only this category."),
    split: Optional[str] = typer.Option(None, help="Only train or test models."),
    library: Optional[Path] = _LIBRARY_OPT,
    as_json: bool = typer.Option(False, "--json", help="One JSON object per model."),
) -> None:
    """List the library's models: id, category, split, faces, kind (never writes)."""
    import json as _json

    from bindelta.assets.library import default_library_dir, listing

    models, variants, built = listing(library, category, split)
    if as_json:
        for m in models:
            typer.echo(_json.dumps({"id": m.id, "category": m.category, "split": m.split, "file": str(m.path),
                                    "faces": m.faces, "params": m.params}))
        return
    typer.echo(f"{'id':<18}{'category':<13}{'split':<7}{'faces':>7}  kind")
    for m in models:
        kind = m.params.get("style") or m.params.get("kind") or m.params.get("shape") or ""
        typer.echo(f"{m.id:<18}{m.category:<13}{m.split:<7}{m.faces:>7}  {kind}")
    n_train = sum(m.split == "train" for m in models)
    where = library or default_library_dir()
    typer.echo(f"{len(models)} models in {len({m.category for m in models})} categories ({n_train} train, "
               f"{len(models) - n_train} test); {variants} per category "
               + (f"in {where}" if built else f"(not built yet: bindelta assets build writes them to {where})"))


@assets_app.command("build")
def assets_build(
    variants: int = typer.Option(100, help="Models per category (model k is the same for any N)."),
    out: Optional[Path] = typer.Option(None, help="Where to write it (default: the library folder)."),
    check: bool = typer.Option(False, help="Rebuild in a temporary folder and compare with the files on disk."),
) -> None:
    """Regenerate the procedural library from code (deterministic, bit-for-bit)."""
    from bindelta.assets.library import LibraryError, build_library, check_library, default_library_dir, read_manifest

    target = out or default_library_dir()
    if check:
        bad = check_library(target)
        if bad:
            for line in bad:
                _echo_err(line)
            raise LibraryError(f"{len(bad)} models in {target} differ from a rebuild from code (listed above); "
                               f"run: bindelta assets build" + (f" --out {out}" if out else ""))
        typer.echo(f"{len(read_manifest(target)['models'])} models in {target}: bit-for-bit identical to a "
                   f"rebuild from code")
        return
    manifest = build_library(target, variants=variants)
    typer.echo(f"wrote {len(read_manifest(manifest.parent)['models'])} models ({variants} per category) and {manifest}")


@assets_app.command("sheet")
def assets_sheet(
    out: Path = typer.Option(..., help="PNG to write."),
    category: Optional[str] = typer.Option(None, help="Only this category (library models)."),
    views: str = typer.Option("default", help="Comma list of front, side, back, above, default (= 30:15) or AZ:EL[:THETA]."),
    models: Optional[Path] = typer.Option(None, help="Draw these model files instead (a file or folder), e.g. to check a frame."),
    frame: Optional[str] = typer.Option(None, help="Axes of --models files: pascal3d, shapenet, shapenet-v2 or UP,FRONT (e.g. +y,-z; FRONT may be none). Default: a frame file beside the model (frame: up=+Y front=-Z), else by source."),
    size: int = typer.Option(112, help="Tile size in pixels."),
    per_category: Optional[int] = typer.Option(None, help="Only the first N library models of each category."),
    library: Optional[Path] = _LIBRARY_OPT,
    backend: Optional[str] = typer.Option(None, help="osmesa or egl."),
    overwrite: bool = _OVERWRITE,
) -> None:
    """A contact sheet of every model (default view: azimuth 30, elevation 15)."""
    from bindelta.render.preview import sheet

    _image_file("--out", out, overwrite)
    path, n_models, n_views = sheet(out, models=models, frame=frame, library=library, category=category,
                                    per_category=per_category, views=views, size=size, backend=backend)
    _written(path)
    typer.echo(f"wrote {path} ({n_models} models x {n_views} views)")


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
                                                     "holding {category}/, {synset}/, {category}.mat or one folder a "
                                                     "model named {category}_NAME/ (the categories it holds)."),
    frame: Optional[str] = typer.Option(None, help="Axes of --models files: pascal3d, shapenet, shapenet-v2 or UP,FRONT (e.g. +y,-z; FRONT may be none). Default: a frame file beside the model (frame: up=+Y front=-Z), else by source."),
    variants: Optional[int] = typer.Option(None, help="The bundled library: only its first N models per category "
                                                      "(default all; a larger N builds them)."),
    backgrounds: Optional[Path] = typer.Option(None, help="SUN397-style folder of photos (default: procedural clutter)."),
    size: int = typer.Option(224, help="Output image side in pixels."),
    seed: int = typer.Option(0, help="Seed: sample i depends only on (seed, category, i)."),
    workers: int = typer.Option(1, help="Local render processes (one GL context each; at most the CPU count)."),
    force_workers: bool = typer.Option(False, help="Allow more --workers than CPUs."),
    ray: Optional[str] = typer.Option(None, help="Run the shard tasks on a Ray cluster at this address ('local' starts one)."),
    shard_size: int = typer.Option(1000, help="Samples per shard."),
    save_masks: bool = typer.Option(False, help="Also write {key}.mask.png."),
    viewpoints: str = typer.Option("prior", help="prior (built-in), kde (fitted to --pascal3d / --kde), uniform (SO(3)) or azimuth (every azimuth alike: elevation -5..35, theta N(0, 6))."),
    crop: str = typer.Option("truncated", help="truncated (Render for CNN's truncation crops, for training) or box "
                                               "(the object's tight box, as Pascal3D+ test crops)."),
    materials: str = typer.Option("as-is", help="as-is (each part's own material), random (part colours redrawn "
                                                "per sample: domain randomisation) or textured (random colours, "
                                                "then half the parts a procedural texture: noise, stripes, checker, "
                                                "or a window of a --backgrounds photo)."),
    single_colour: float = typer.Option(0.25, help="Under --materials random / textured, the share of samples "
                                                   "whose every part takes one colour and no texture, as a CAD file "
                                                   "without materials renders (0 to 1)."),
    symmetric_labels: str = typer.Option("canonical", help="canonical (a model with a rotational symmetry about its "
                                                           "up axis, a bottle or a dining table, is labelled at the "
                                                           "equivalent azimuth nearest 0, the image's only readable "
                                                           "one) or drawn (the azimuth rendered)."),
    pascal3d: Optional[Path] = typer.Option(None, help="Pascal3D+ root: fit the viewpoint and truncation KDEs to VOC "
                                                       "train first (written to OUT/pascal3d-kde/)."),
    kde: Optional[Path] = typer.Option(None, help="A folder of {category}.json KDE files (from an earlier --pascal3d)."),
    preview: Optional[Path] = typer.Option(None, help="Write a labelled contact sheet of the first 64 samples (PNG)."),
    image_format: str = typer.Option("jpg", "--format", help="jpg or png."),
    supersample: int = typer.Option(1, help="Render at k x size and average (anti-aliasing)."),
    backend: Optional[str] = typer.Option(None, help="osmesa (CPU) or egl (GPU)."),
    overwrite: bool = _OVERWRITE,
) -> None:
    """Render Render-for-CNN-style training images of CAD models, resumably, in shards."""
    from bindelta import CATEGORIES
    from bindelta.render.job import RenderConfig, run_render_job

    _image_file("--preview", preview, overwrite)
    cats = list(CATEGORIES) if category == "all" else [c.strip() for c in category.split(",") if c.strip()]
    if category == "all" and models is not None and Path(models).is_dir():
        # 'all' of a folder of one's own models: the categories it holds (ROOT/{category}/,
        # synset folders, {category}.mat, {category}_NAME/ model folders), said in one line
        from bindelta.assets.lookup import models_by_category

        held = models_by_category(Path(models))
        if not held:
            raise typer.BadParameter(f"{models}: no category's models there (looked for {{category}}/, ShapeNet synset "
                                     f"folders, {{category}}.mat and {{category}}_NAME/ folders)", param_hint="--models")
        if len(held) < len(cats):
            typer.echo(f"note: --category all: {models} holds models of {len(held)} categories: {', '.join(held)}",
                       err=True)
        cats = held
    if pascal3d is not None:
        from bindelta.data.pascal3d_fit import write_kde_files

        kde = write_kde_files(pascal3d, cats, out / "pascal3d-kde")
    config = RenderConfig(
        categories=cats, n=n, out=out, models=str(models) if models else None, frame=frame, variants=variants,
        backgrounds=str(backgrounds) if backgrounds else None, size=size, seed=seed, workers=workers,
        force_workers=force_workers, ray_address=ray, shard_size=shard_size, save_masks=save_masks,
        viewpoints=viewpoints, crop=crop, materials=materials, single_colour=single_colour,
        symmetric_labels=symmetric_labels,
        kde=str(kde) if kde else None,
        image_format=image_format, supersample=supersample,
        backend=backend,
    )
    manifests = run_render_job(config)
    for c, m in manifests.items():
        typer.echo(f"{c}: {m.n} samples in {len(m.shards)} shards, {len(m.models)} models -> {out / c}")
    if preview is not None:
        from bindelta.render.preview import dataset_preview

        path = dataset_preview(out / cats[0], preview)
        _written(path)
        typer.echo(f"preview of the first 64 {cats[0]} samples: {path}")


# --------------------------------------------------------------------------- #
# data
# --------------------------------------------------------------------------- #
data_app = typer.Typer(help="Datasets: Pascal3D+ splits as released and rendered data.", no_args_is_help=True)
app.add_typer(data_app, name="data")
def _split_selection(command):
    """Give ``command`` the six options that pick a split's objects (data summary and data list
    share them), passed to it as one dict ``selection``."""
    import functools
    import inspect

    options = {
        "split": (str, typer.Option(..., help="imagenet-train, imagenet-val, pascal-train, pascal-val, train "
                                             "(= imagenet-train + imagenet-val + pascal-train), or rendered.")),
        "root": (Optional[Path], typer.Option(None, help="Pascal3D+ root (default $BINDELTA_PASCAL3D), or the DATA "
                                                        "folder for --split rendered.")),
        "category": (Optional[str], typer.Option(None, help="Only this category.")),
        "keep_difficult": (bool, typer.Option(False, help="Keep difficult objects in pascal-val (the paper's own code "
                                                          "did).")),
        "strict": (bool, typer.Option(False, help="Fail on the first unreadable annotation, missing image or damaged "
                                                  "shard.")),
        "models": (Optional[str], typer.Option(None, help="--split rendered: only samples of train or test models.")),
    }
    own = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in inspect.signature(command).parameters.values()
           if p.name != "selection"]
    extra = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=opt, annotation=kind)
             for name, (kind, opt) in options.items()]

    @functools.wraps(command)
    def wrapper(**kw):
        from bindelta.data.catalog import load_samples

        sel = {name: kw.pop(name) for name in options}
        cats = [sel["category"]] if sel["category"] else None
        rows, skipped = load_samples(sel["split"], sel["root"], cats, sel["keep_difficult"], sel["strict"],
                                     sel["models"])
        return command(selection={**sel, "categories": cats, "rows": rows, "skipped": skipped}, **kw)

    wrapper.__signature__ = inspect.Signature(extra + own)
    return wrapper


@data_app.command("summary")
@_split_selection
def data_summary(
    selection: dict,
    as_json: bool = typer.Option(False, "--json", help="Print {split, counts, total, skipped} as JSON."),
) -> None:
    """Objects per category and in total (pascal-val: beside the full release's standard counts)."""
    import json as _json

    from bindelta.data.catalog import count_by_category, standard_counts

    counts = count_by_category(selection["rows"], selection["categories"])
    skipped = len(selection["skipped"])
    if as_json:
        typer.echo(_json.dumps({"split": selection["split"], "counts": counts, "total": sum(counts.values()),
                                "skipped": skipped}))
        return
    standard = standard_counts(selection["split"], selection["keep_difficult"])
    typer.echo(f"{'category':<13}{'objects':>8}" + (f"{'release 1.1':>13}" if standard else ""))
    for c, k in counts.items():
        typer.echo(f"{c:<13}{k:>8}" + (f"{standard[c]:>13}" if standard else ""))
    ref = f"{sum(standard[c] for c in counts):>13}" if standard else ""
    typer.echo(f"{'total':<13}{sum(counts.values()):>8}{ref}   ({skipped} skipped)")


@data_app.command("list")
@_split_selection
def data_list(
    selection: dict,
    as_json: bool = typer.Option(False, "--json", help="One JSON object per line."),
) -> None:
    """One line per object: id, category, image, box and viewpoint (--json adds the rotation)."""
    import json as _json

    for s in selection["rows"]:
        if as_json:
            typer.echo(_json.dumps(s))
        else:
            box = ",".join(f"{v:g}" for v in s["bbox"])
            typer.echo(f"{s['id']}  {s['category']}  a={s['azimuth']:.1f} e={s['elevation']:.1f} "
                       f"t={s['theta']:.1f} d={s['distance']:.2f}  box={box}  {s['image']}")


@data_app.command("verify")
def data_verify(
    root: Path = typer.Argument(..., help="A DATA folder (bindelta render's or bindelta data jitter's --out)."),
    category: Optional[str] = typer.Option(None, help="Only this category."),
) -> None:
    """Check every shard and member against the manifest's checksums; name each damaged one."""
    from bindelta.data.rendered import RenderedDataError, verify_data

    problems, checked = verify_data(root, [category] if category else None)
    for line in problems:
        typer.echo(line)
    summary = ", ".join(f"{c} {k}" for c, k in checked.items())
    if problems:
        raise RenderedDataError(f"{len(problems)} problem(s) in {root} (listed above); re-render those shards: run "
                                f"the same bindelta render command again, it replaces shards that fail the check")
    typer.echo(f"{root}: every shard and member matches its checksum (shards checked: {summary})")


@data_app.command("jitter")
def data_jitter(
    split: str = typer.Option("train", help="A Pascal3D+ training split."),
    root: Optional[Path] = typer.Option(None, help="Pascal3D+ root (default $BINDELTA_PASCAL3D)."),
    out: Path = typer.Option(..., help="Folder to write OUT/{category}/shard-*.tar (read back as --split rendered)."),
    variants: str = typer.Option("paper", help="paper (the authors' 90 per object) or a number of continuous draws."),
    category: Optional[str] = typer.Option(None, help="Only this category."),
    size: int = typer.Option(224, help="Crop side in pixels."),
    seed: int = typer.Option(0, help="Seed of the continuous draws."),
) -> None:
    """Offline 3D pose jitter: write each object's variants like the authors' released code."""
    from bindelta.data.offline import write_jitter_variants
    from bindelta.data.pascal3d import load_split

    if variants != "paper" and not (variants.isdigit() and int(variants) > 0):
        raise BindeltaError(f"--variants must be paper or a positive number (got {variants!r})")
    if size < 16 or seed < 0:
        raise BindeltaError(f"--size must be at least 16 and --seed 0 or more (got {size}, {seed})")
    result = load_split(root, split, [category] if category else None)
    for line in result.skipped:
        _echo_err(f"skipped: {line}")
    written = write_jitter_variants(result.samples, out, variants if variants == "paper" else int(variants),
                                    size=size, seed=seed)
    for c, k in written.items():
        typer.echo(f"{c}: {k} variants -> {out / c}")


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
    rendered_only: bool = typer.Option(False, "--rendered-only", help="--preset paper on renders alone (the paper "
                                                                      "trains on real and rendered images)."),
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
    freeze_stages: Optional[int] = typer.Option(None, help="Keep the backbone's stem and its first N stages of "
                                                           "blocks at their ImageNet weights (default 0: every "
                                                           "weight trains, as the authors)."),
    init_freeze_stages: Optional[int] = typer.Option(None, help="M_G / M_G+: keep the stem and first N stages fixed "
                                                                "in the M_S / M_S+ warm-up alone (default: as "
                                                                "--freeze-stages)."),
    size: Optional[int] = typer.Option(None, help="Input image side."),
    lr: Optional[float] = typer.Option(None, help="Adam learning rate."),
    lr_decay: Optional[float] = typer.Option(None, help="Learning-rate factor per epoch."),
    lr_ramp: Optional[int] = typer.Option(None, help="Steps over which the learning rate rises linearly at the start "
                                                     "of the main phase (default 0: none, as the paper)."),
    average_from: Optional[int] = typer.Option(None, help="Average the weights of every step from this main-phase "
                                                          "epoch on (0 is the first; stochastic weight averaging, "
                                                          "BatchNorm measured again; default: off, as the paper)."),
    real_per_category: Optional[int] = typer.Option(None, help="Real images per category per batch."),
    rendered_per_category: Optional[int] = typer.Option(None, help="Rendered images per category per batch."),
    workers: Optional[int] = typer.Option(None, help="DataLoader workers (0: load in the training process)."),
    cache_images: Optional[bool] = typer.Option(None, help="Keep decoded renders in memory."),
    augment: Optional[bool] = typer.Option(None, help="Photo-like augmentation of the renders: box jitter, colour, "
                                                      "blur, noise, JPEG (off by default)."),
    erase: Optional[float] = typer.Option(None, help="With --augment: the probability of Random Erasing a random "
                                                     "rectangle of each render (default 0: none)."),
    seed: int = typer.Option(0, help="Seed."),
    val: Optional[str] = typer.Option(None, help="Validation after each epoch: rendered (the held-out models' renders "
                                                 "of --rendered), pascal-val (with --pascal3d), none, or auto (the "
                                                 "default: rendered when the data has held-out models)."),
    val_every: Optional[int] = typer.Option(None, help="Also validate every N steps (default 0: at epoch ends only)."),
    val_limit: Optional[int] = typer.Option(None, help="Validation objects a category, at most (default 200)."),
    tensorboard: Optional[bool] = typer.Option(None, help="Write TensorBoard events to RUN/tb/ when tensorboard is "
                                                          "installed (default; --no-tensorboard: not)."),
    device: Optional[str] = typer.Option(None, help="cpu, cuda, cuda:1 (default: CUDA when present)."),
) -> None:
    """Train one of the paper's models (on one CPU/GPU, or many under torchrun)."""
    if list_models:
        from bindelta.train.models import MODELS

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
    given = dict(locals())
    if model is None or out is None:
        raise BindeltaError("give a MODEL and --out RUN (bindelta train --list shows the models)")
    from bindelta.train.trainer import TrainConfig, train_trials

    if alpha not in (None, "adaptive"):
        try:
            given["alpha"] = float(alpha)
        except ValueError:
            raise BindeltaError(f"--alpha {alpha!r}: give a number or 'adaptive'") from None
    # every option of this command that is a TrainConfig field, as given (None: the preset's)
    overrides = {k: v for k, v in given.items() if k in TrainConfig.__dataclass_fields__ and k not in ("model", "out")}
    overrides.update({k: str(overrides[k]) for k in ("rendered", "pascal3d", "weights") if overrides[k] is not None})
    cfg = TrainConfig.resolve(model, str(out), **overrides)
    for p in train_trials(cfg, trials=trials, resume=resume):
        typer.echo(f"checkpoint: {p}")


# --------------------------------------------------------------------------- #
# evaluate
# --------------------------------------------------------------------------- #
@app.command("eval")
def eval_(
    split: str = typer.Option(..., help="pascal-val (a Pascal3D+ root) or rendered (a DATA folder)."),
    root: Optional[Path] = typer.Option(None, help="Pascal3D+ root (default $BINDELTA_PASCAL3D) or DATA."),
    checkpoint: Path = typer.Option(..., help="Run folder (or one holding trial-k/ runs)."),
    which: str = typer.Option("last", help="last (checkpoint.pt: the end of training, as the paper) or best "
                                           "(best.pt: the lowest validation MedErr during training)."),
    out: Optional[Path] = typer.Option(None, help="Where to write metrics, tables, predictions and PNGs "
                                                  "(default RUN/eval-SPLIT, RUN/eval-SPLIT-best with --which best)."),
    models: str = typer.Option("test", help="--split rendered: test (held-out models), train or all."),
    keep_difficult: bool = typer.Option(False, help="pascal-val: keep difficult objects."),
    top_k: int = typer.Option(3, help="Bins with probabilities per prediction (bin models)."),
    tta: str = typer.Option("none", help="none (the paper's prediction) or mirror: also predict on the image "
                                         "flipped left-right and pool the two answers (bin models; not for boats)."),
    ensemble: list[Path] = typer.Option([], help="Another run folder of the same model (e.g. another training "
                                                 "seed), repeatable: its answers are pooled with the run's (bin "
                                                 "models; not the paper's)."),
    batch: int = typer.Option(64, help="Batch size."),
    pictures: bool = typer.Option(True, help="Write the PNGs."),
    as_json: bool = typer.Option(False, "--json", help="Print metrics.json to stdout."),
    device: Optional[str] = typer.Option(None, help="cpu or cuda."),
    overwrite: bool = _OVERWRITE,
) -> None:
    """MedErr and Acc_pi/6 per category and mean, in the paper's layout (beside its numbers on pascal-val)."""
    import json as _json

    from bindelta.evaluate.evaluator import evaluate_run

    m = evaluate_run(checkpoint, split, root, out, models=None if models == "all" else models,
                     keep_difficult=keep_difficult, batch=batch, top_k=top_k, device=device, pictures=pictures,
                     overwrite=overwrite, which=which, tta=tta, ensemble=ensemble)
    table = m.pop("table")
    if as_json:
        typer.echo(_json.dumps(m))
        return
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
    overwrite: bool = _OVERWRITE,
) -> None:
    """One table across models (the paper's Table 1 and 2 layout; mean +- std over trials)."""
    from bindelta.evaluate.evaluator import compare_runs

    typer.echo(compare_runs(runs, split, out, overwrite=overwrite), nl=False)


@app.command()
def report(
    runs: list[Path] = typer.Argument(..., help="Run folders evaluated with bindelta eval."),
    split: str = typer.Option("rendered", help="Which evaluation (RUN/eval-SPLIT)."),
    out: Path = typer.Option(..., help="The markdown file to write."),
    overwrite: bool = _OVERWRITE,
) -> None:
    """A markdown report: each run's table and pictures beside the two references."""
    from bindelta.evaluate.report import write_report

    def a_report(p: Path) -> bool:  # one bindelta report wrote, before outputs were listed
        return p.read_text(errors="replace").startswith("# bindelta report")

    check_output(out, "--out", overwrite=overwrite, ours=a_report)
    # a write the machine refuses is one line at main(), as for every command
    path, margins = write_report(runs, split, out, commands=[f"bindelta {' '.join(sys.argv[1:])}"])
    _written(path)
    typer.echo(f"report: {path}")
    for line in margins:
        typer.echo(line)


@app.command("predict")
def predict_(
    image: Path = typer.Argument(..., help="A photo."),
    category: str = typer.Option(..., help="The object's category."),
    checkpoint: Path = typer.Option(..., help="Run folder."),
    bbox: Optional[str] = typer.Option(None, help="x1,y1,x2,y2 box of the object (pixels; default the whole image)."),
    top_k: int = typer.Option(3, help="Hypotheses to print (bin models)."),
    tta: str = typer.Option("none", help="none, or mirror: also predict on the crop flipped left-right and pool "
                                         "the two answers (bin models; not for boats)."),
    ensemble: list[Path] = typer.Option([], help="Another run folder of the same model (e.g. another training "
                                                 "seed), repeatable: its answers are pooled with the checkpoint's, "
                                                 "as eval --ensemble (bin models; not the paper's)."),
    overlay: Optional[Path] = typer.Option(None, help="Write the photo with the CAD model drawn at the predicted pose."),
    as_json: bool = typer.Option(False, "--json", help="Print the prediction as JSON."),
    overwrite: bool = _OVERWRITE,
) -> None:
    """The 3D pose of one object: azimuth, elevation, theta, axis-angle, R and the top-k hypotheses."""
    import json as _json

    from bindelta.evaluate.predict import overlay as draw_overlay
    from bindelta.evaluate.predict import predict_image

    _image_file("--overlay", overlay, overwrite, inputs=(image,))
    result = predict_image(image, category, checkpoint, bbox, top_k, tta=tta, ensemble=ensemble)
    if overlay is not None:
        draw_overlay(image, result, overlay)
        _written(overlay)
    if as_json:
        typer.echo(_json.dumps(result))
        return
    typer.echo(f"{result['model']} {category}: azimuth {result['azimuth']:.1f}  elevation {result['elevation']:.1f}  "
               f"theta {result['theta']:.1f} (degrees)")
    typer.echo("axis-angle " + " ".join(f"{v:.4f}" for v in result["axis_angle"]))
    if result.get("ensemble"):
        typer.echo(f"pooled with {len(result['ensemble'])} more model(s): {', '.join(result['ensemble'])} "
                   f"(the hypotheses below are the checkpoint's own)")
    for row in result["rotation"]:
        typer.echo("R  " + " ".join(f"{v:8.4f}" for v in row))
    for j, h in enumerate(result.get("top_k", [])):
        typer.echo(f"hypothesis {j + 1}: bin {h['bin']:3d}  p={h['probability']:.3f}  azimuth {h['azimuth']:.1f}  "
                   f"elevation {h['elevation']:.1f}  theta {h['theta']:.1f}")
    if overlay is not None:
        typer.echo(f"overlay: {overlay}")


def main() -> None:
    """Entry point of the ``bindelta`` console script: a BindeltaError is one line and its exit code.

    Python warnings raised on the way (a library's RuntimeWarning about NaN vertices, torch's
    note on pickle protocols) are held back: when the command ends in a BindeltaError the
    user sees that one line and nothing before it; otherwise the warnings are printed as
    the command ends, as Python would have printed them.
    """
    import warnings

    outcome = None
    with warnings.catch_warnings(record=True) as caught:  # the filters in force stay as they are
        try:
            app()
        except BaseException as exc:  # noqa: BLE001 - SystemExit ends every command; a bug keeps its traceback
            outcome = exc
    if isinstance(outcome, OSError) and outcome.errno in LIMIT_ERRNOS:  # a machine's limit, not a bug
        outcome = write_failure(outcome.filename or "a file", outcome)
    if isinstance(outcome, BindeltaError):
        typer.echo(f"error: {' '.join(str(outcome).split())}", err=True)
        if _VERBOSE["on"] and outcome.__cause__ is not None:  # -v: what was behind it (`raise ... from exc`)
            import traceback

            traceback.print_exception(outcome.__cause__, file=sys.stderr)
        sys.exit(outcome.exit_code)
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno, w.file, w.line)
    if outcome is not None:
        raise outcome


if __name__ == "__main__":
    main()
