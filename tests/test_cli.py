"""The command line as a user runs it: the console script and `python cli.py` as processes, and
the commands through the console script's main in this process (tests/cli_runner.py)."""
import os
import subprocess
import sys
import sysconfig
from pathlib import Path
from cli_runner import run_cli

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
    out = run_cli(["info", "--sheet", str(tmp_path / "s.png")])
    assert out.returncode == 0, out.stdout + out.stderr
    for word in ("torch", "torchvision", "pyrender2", "PyOpenGL", "trimesh", "offscreen    ok", "pascal3d", "weights"):
        assert word in out.stdout
    assert (tmp_path / "s.png").is_file()


def test_info_reports_pascal3d_layout(tmp_path):
    (tmp_path / "Annotations").mkdir()
    out = run_cli(["info", "--root", str(tmp_path)])
    assert out.returncode == 0
    assert "missing Images" in out.stdout


def test_info_fails_with_one_line_on_a_bad_backend():
    out = run_cli(["info", "--backend", "vulkan"])
    assert out.returncode != 0
    errors = [l for l in out.stderr.splitlines() if l.strip()]
    assert len(errors) == 1 and "use one of osmesa, egl" in errors[0]


def test_assets_list_build_check_and_sheet(library, tmp_path):
    env = {"BINDELTA_LIBRARY": library}
    out = run_cli(["assets", "list"], env)
    assert out.returncode == 0, out.stderr
    rows = [l.split() for l in out.stdout.splitlines()[1:-1]]
    from bindelta import CATEGORIES

    for cat in CATEGORIES:
        mine = [r for r in rows if r[1] == cat]
        assert len(mine) >= 10 and {r[2] for r in mine} == {"train", "test"}
    out = run_cli(["assets", "build", "--check"], env)
    assert out.returncode == 0 and "bit-for-bit identical" in out.stdout, out.stdout + out.stderr
    sheet = tmp_path / "sheet.png"
    out = run_cli(["assets", "sheet", "--out", str(sheet), "--category", "bottle", "--views", "front,above",
                   "--size", "48"], env)
    assert out.returncode == 0, out.stderr
    from PIL import Image

    w, h = Image.open(sheet).size
    assert w > 8 * 48 and h > 48 * 2  # 10 bottles x 2 views


def test_assets_errors_are_one_line(library, tmp_path):
    env = {"BINDELTA_LIBRARY": library}
    out = run_cli(["assets", "list", "--category", "horse"], env)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "valid: aeroplane" in out.stderr
    out = run_cli(["assets", "sheet", "--out", tmp_path / "x.png", "--models", tmp_path / "none" / "model.obj"], env)
    assert out.returncode == 2 and "no such file" in out.stderr


def test_quiet_and_verbose_set_what_the_library_logs(tmp_path):
    """The library logs (logging.getLogger(__name__)); the CLI's one handler prints its lines:
    -q keeps warnings only, -v adds an error's cause after its one line."""
    data = tmp_path / "D" / "car"
    data.mkdir(parents=True)
    (data / "manifest.json").write_text("{]")
    args = ["data", "summary", "--split", "rendered", "--root", str(tmp_path / "D")]
    plain = run_cli([*args])
    assert plain.returncode == 2 and plain.stderr.count("\n") == 1 and "unreadable manifest" in plain.stderr
    loud = run_cli(["-v", *args])
    assert loud.returncode == 2 and loud.stderr.startswith("error: ") and "unreadable manifest" in loud.stderr
    assert "ShardError" in loud.stderr and "Traceback" in loud.stderr  # the cause, chained (raise ... from exc)
    said = run_cli(["assets", "build", "--out", str(tmp_path / "L1"), "--variants", "1"])
    quiet = run_cli(["-q", "assets", "build", "--out", str(tmp_path / "L2"), "--variants", "1"])
    assert said.returncode == quiet.returncode == 0, said.stderr + quiet.stderr
    assert "[   0/12] aeroplane" in said.stderr and "aeroplane" not in quiet.stderr
