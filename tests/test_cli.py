"""The command line as a user runs it: the console script and `python cli.py`."""
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

BINDELTA = str(Path(sys.executable).parent / "bindelta")


def run(args, **kw):
    return subprocess.run(args, capture_output=True, text=True, timeout=300, **kw)


def test_console_script_help():
    out = run([BINDELTA, "--help"])
    assert out.returncode == 0, out.stderr
    assert "info" in out.stdout


def test_python_cli_py_help_from_checkout():
    out = run([sys.executable, "cli.py", "--help"], cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert "info" in out.stdout


def test_python_cli_py_works_without_installation():
    """`python cli.py` loads the checkout as the bindelta package when it is not installed."""
    site = sysconfig.get_paths()["purelib"]
    env = dict(os.environ, PYTHONPATH=site)  # -S: no .pth files, so no editable install
    out = run([sys.executable, "-S", "cli.py", "--help"], cwd=REPO, env=env)
    assert out.returncode == 0, out.stderr
    assert "info" in out.stdout


def test_info_renders_offscreen(tmp_path):
    out = run([BINDELTA, "info", "--sheet", str(tmp_path / "s.png")])
    assert out.returncode == 0, out.stdout + out.stderr
    for word in ("torch", "torchvision", "pyrender2", "PyOpenGL", "trimesh", "offscreen    ok", "pascal3d", "weights"):
        assert word in out.stdout
    assert (tmp_path / "s.png").is_file()


def test_info_reports_pascal3d_layout(tmp_path):
    (tmp_path / "Annotations").mkdir()
    out = run([BINDELTA, "info", "--root", str(tmp_path)])
    assert out.returncode == 0
    assert "missing Images" in out.stdout


def test_info_fails_with_one_line_on_a_bad_backend():
    out = run([BINDELTA, "info", "--backend", "vulkan"])
    assert out.returncode != 0
    errors = [l for l in out.stderr.splitlines() if l.strip()]
    assert len(errors) == 1 and "use one of osmesa, egl" in errors[0]
