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


def main() -> None:
    """Entry point of the ``bindelta`` console script."""
    app()


if __name__ == "__main__":
    main()
