"""Careless use: nothing of the user's is deleted, one writer per folder, checksums that check,
and one line (exit 2 for bad input, 1 for a failure) for every bad input. The README's
reliability table lists these cases."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from bindelta.errors import FolderLock, LockError
from cli_runner import run_cli

BINDELTA = str(Path(sys.executable).parent / "bindelta")


def run(args, env=None):
    """``bindelta ARGS`` in this process (tests/cli_runner.py: the console script's main, its
    exit code and streams, without a new process's ~5 s of imports)."""
    return run_cli(args, env)


def run_process(args, env=None):
    """``bindelta ARGS`` as a new process: for what only a fresh process shows."""
    return subprocess.run([BINDELTA, *map(str, args)], capture_output=True, text=True, timeout=600,
                          env={**os.environ, **(env or {})})


def one_line(out, code: int, *words):
    """The command failed with ``code`` and said one error line holding every word."""
    errors = [line for line in out.stderr.splitlines() if line.startswith("error:")]
    assert out.returncode == code, (out.returncode, out.stderr[-2000:])
    assert len(errors) == 1 and "Traceback" not in out.stderr, out.stderr[-2000:]
    for w in words:
        assert w in errors[0], (w, errors[0])
    return errors[0]


@pytest.fixture(scope="module")
def data(library, tmp_path_factory):
    """20 car renders in 2 shards, and a tiny trained R_G run on them."""
    base = tmp_path_factory.mktemp("rel")
    env = {"BINDELTA_LIBRARY": str(library)}
    assert run(["render", "--category", "car", "--n", "20", "--size", "32", "--shard-size", "10", "--out",
                base / "D"], env).returncode == 0
    out = run(["train", "R_G", "--rendered", base / "D", "--out", base / "rg", "--steps-per-epoch", "2", "--epochs", "1",
               "--size", "32", "--backbone", "resnet18", "--no-pretrained", "--rendered-per-category", "4"], env)
    assert out.returncode == 0, out.stderr
    Image.new("RGB", (64, 48), (90, 90, 90)).save(base / "photo.jpg")
    return base, env


def user_files(folder: Path) -> dict:
    (folder / "sub").mkdir(parents=True, exist_ok=True)
    (folder / "thesis.txt").write_text("three years of work")
    (folder / "sub" / "data.csv").write_text("1,2,3\n")
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def still_there(folder: Path, files: dict):
    assert {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()} == files


# --------------------------------------------------------------------------- #
# never delete what a user did not make
# --------------------------------------------------------------------------- #
def test_a_folder_of_the_users_files_is_never_replaced(library, tmp_path):
    mine = tmp_path / "mine"
    files = user_files(mine)
    out = run(["assets", "list", "--library", mine])  # a listing: never writes
    assert out.returncode == 0 and "not built yet" in out.stdout
    still_there(mine, files)
    one_line(run(["assets", "build", "--out", mine]), 2, "holds files bindelta did not make", "refusing")
    still_there(mine, files)
    one_line(run(["render", "--category", "car", "--n", "2", "--out", tmp_path / "d"], {"BINDELTA_LIBRARY": str(mine)}),
             2, "refusing to replace it")
    still_there(mine, files)
    a_file = tmp_path / "lib.txt"
    a_file.write_text("mine")
    one_line(run(["assets", "build", "--out", a_file]), 2, "exists and is not a folder")
    assert a_file.read_text() == "mine"
    # a library bindelta made is replaced, and only that
    built = tmp_path / "built"
    assert run(["assets", "build", "--out", built, "--variants", "1"]).returncode == 0
    assert (built / ".bindelta-library").is_file()
    assert run(["assets", "build", "--out", built, "--variants", "2"]).returncode == 0
    assert len(json.loads((built / "manifest.json").read_text())["models"]) == 24


# --------------------------------------------------------------------------- #
# one writer per folder
# --------------------------------------------------------------------------- #
def test_folder_lock_names_the_holder_and_a_dead_holder_is_taken_over(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c",
                               "import sys, time; from bindelta.errors import FolderLock\n"
                               f"l = FolderLock({str(tmp_path / 'out')!r}, 'test holder'); l.__enter__()\n"
                               "print('locked', flush=True); time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    with pytest.raises(LockError, match=rf"is being written by pid {holder.pid} on .*test holder"):
        with FolderLock(tmp_path / "out"):
            pass
    holder.kill()  # kill -9: no cleanup ran
    holder.wait()
    with FolderLock(tmp_path / "out"):  # the lock of a dead process is simply taken over
        with FolderLock(tmp_path / "out"):  # and a process may nest its own
            pass


def test_a_second_render_into_the_same_folder_gets_one_line(library, tmp_path):
    env = {**os.environ, "BINDELTA_LIBRARY": str(library)}
    args = [BINDELTA, "render", "--category", "car", "--n", "3000", "--size", "64", "--shard-size", "20",
            "--out", str(tmp_path / "C")]
    first = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and not list((tmp_path / "C" / "car").glob("shard-*.tar")):
        time.sleep(0.1)
    second = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    first.kill()
    first.wait()
    one_line(second, 1, f"is being written by pid {first.pid}")


def test_render_workers_die_with_their_parent(library, tmp_path):
    env = {**os.environ, "BINDELTA_LIBRARY": str(library)}
    proc = subprocess.Popen([BINDELTA, "render", "--category", "car", "--n", "3000", "--size", "64", "--shard-size",
                             "20", "--workers", "2", "--out", str(tmp_path / "W")], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def children():
        out = subprocess.run(["ps", "-eo", "pid,ppid"], capture_output=True, text=True).stdout.split("\n")[1:]
        return [int(p) for p, pp in (line.split() for line in out if line.strip()) if int(pp) == proc.pid]

    deadline = time.time() + 120
    while time.time() < deadline and not list((tmp_path / "W" / "car").glob("shard-*.tar")):
        time.sleep(0.1)
    workers = children()
    assert len(workers) >= 2
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.time() + 15
    alive = workers
    while time.time() < deadline and alive:
        alive = [w for w in alive if Path(f"/proc/{w}").exists() and "Z" not in Path(f"/proc/{w}/stat").read_text().split()[2]]
        time.sleep(0.2)
    assert not alive, alive


# --------------------------------------------------------------------------- #
# checksums that check
# --------------------------------------------------------------------------- #
def flip_member(folder: Path, shard: int, suffix: str, nbytes: int = 40, at: int = 100) -> str:
    m = json.loads((folder / "manifest.json").read_text())
    s = m["shards"][shard]
    name, off, size, _ = [x for x in s["members"] if x[0].endswith(suffix)][1]
    p = folder / s["file"]
    b = bytearray(p.read_bytes())
    for i in range(nbytes):
        b[off + min(at, size - nbytes) + i] ^= 0xFF
    p.write_bytes(bytes(b))
    return name


def test_damaged_shards_are_named_skipped_or_refused(data, tmp_path):
    import shutil

    base, env = data
    bad = tmp_path / "D"
    shutil.copytree(base / "D", bad)
    jpg = flip_member(bad / "car", 0, ".jpg")  # a same-size bit flip inside a JPEG
    label = flip_member(bad / "car", 1, ".json", nbytes=1, at=2)  # a label that is no longer UTF-8 JSON
    out = run(["data", "verify", bad])
    line = one_line(out, 2, "2 problem(s)")
    assert jpg in out.stdout and label in out.stdout and "shard-000000.tar" in out.stdout and line
    assert run(["data", "verify", base / "D"]).returncode == 0
    out = run(["data", "summary", "--split", "rendered", "--root", bad, "--json"])
    assert out.returncode == 0 and json.loads(out.stdout)["total"] == 18 and jpg in out.stderr
    one_line(run(["data", "summary", "--split", "rendered", "--root", bad, "--strict"]), 2, jpg)
    # training skips them too, naming them
    out = run(["train", "R_G", "--rendered", bad, "--out", tmp_path / "r", "--steps-per-epoch", "1", "--epochs", "1",
               "--size", "32", "--backbone", "resnet18", "--no-pretrained", "--rendered-per-category", "2"], env)
    assert out.returncode == 0 and jpg in out.stderr
    # a missing or truncated shard, a manifest that is not ours
    (bad / "car" / "shard-000001.tar").unlink()
    out = run(["data", "summary", "--split", "rendered", "--root", bad, "--json"])
    assert out.returncode == 0 and "shard-000001.tar: missing" in out.stderr
    (tmp_path / "E" / "car").mkdir(parents=True)
    (tmp_path / "E" / "car" / "manifest.json").write_text("{}")
    one_line(run(["data", "summary", "--split", "rendered", "--root", tmp_path / "E"]), 2, "not a bindelta manifest")
    one_line(run(["train", "R_G", "--rendered", tmp_path / "E", "--out", tmp_path / "r2"]), 2, "not a bindelta manifest")


def test_render_resume_replaces_a_shard_that_fails_its_checksum(library, tmp_path):
    from bindelta.render.job import RenderConfig, run_render_job

    def job(out):
        return run_render_job(RenderConfig(categories=["car"], n=10, size=32, shard_size=5, out=out,
                                           library=str(library)), progress_bar=False)

    job(tmp_path / "a")
    job(tmp_path / "ref")
    flip_member(tmp_path / "a" / "car", 0, ".jpg")  # same size, other bytes
    job(tmp_path / "a")
    for name in ("shard-000000.tar", "shard-000001.tar"):
        assert (tmp_path / "a" / "car" / name).read_bytes() == (tmp_path / "ref" / "car" / name).read_bytes()


def test_assets_check_compares_the_files(tmp_path):
    lib = tmp_path / "lib"
    assert run(["assets", "build", "--out", lib, "--variants", "1"]).returncode == 0
    assert run(["assets", "build", "--out", lib, "--check"]).returncode == 0
    for obj in sorted(lib.glob("*/*.obj"))[:2]:
        obj.write_text(obj.read_text().replace("v ", "v  ", 1))
    out = run(["assets", "build", "--out", lib, "--check"])
    one_line(out, 2, "2 models", "differ from a rebuild")
    assert "aeroplane_000" in out.stderr and "bicycle_000" in out.stderr


# --------------------------------------------------------------------------- #
# training never reports success on a bad result
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("option,words", [
    (["--lr", "inf"], "--lr must be a positive number"),
    (["--epochs", "0"], "--epochs must be at least 1"),
    (["--steps-per-epoch", "0"], "--steps-per-epoch must be at least 1"),
    (["--kmeans", "0"], "--kmeans must be at least 2"),
    (["--trials", "0"], "--trials must be at least 1"),
    (["--lr-decay", "-1"], "--lr-decay must be in (0, 1]"),
    (["--lr-ramp", "-1"], "--lr-ramp must be 0 or more steps"),
    (["--alpha", "nan"], "--alpha must be a number >= 0"),
    (["--alpha", "big"], "give a number or 'adaptive'"),
    (["--size", "0"], "--size must be at least 16"),
    (["--rendered-per-category", "0"], "--rendered-per-category must be at least 1"),
    (["--freeze-stages", "-1"], "--freeze-stages must be 0 or more stages"),
    (["--init-freeze-stages", "-1"], "--init-freeze-stages must be 0 or more stages"),
    (["--freeze-stages", "8"], "--freeze-stages 8: efficientnet_lite0 has 7 stages after its stem; give 0 to 7"),
    (["--device", "cuda:7"], "no such CUDA device"),
    (["--backbone", "vgg"], "unknown --backbone 'vgg'"),
    (["--weights", "/nonexistent.pth"], "no such file"),
])
def test_train_options_out_of_range_are_one_line_and_write_nothing(data, tmp_path, option, words):
    base, env = data
    one_line(run(["train", "M_G+", "--rendered", base / "D", "--out", tmp_path / "r", *option], env), 2, words)
    assert not (tmp_path / "r" / "checkpoint.pt").exists()


def test_non_finite_weights_stop_the_run_and_no_such_checkpoint_is_written(data, tmp_path, monkeypatch):
    from bindelta.train.checkpoint import read_checkpoint
    from bindelta.train.trainer import TrainConfig, TrainingFailure, train

    base, _ = data
    real_step = torch.optim.Adam.step
    calls = {"n": 0}

    def poisoned(self, *a, **k):
        out = real_step(self, *a, **k)
        calls["n"] += 1
        if calls["n"] == 6:  # the last step of the last epoch: its checkpoint would hold NaN
            with torch.no_grad():
                self.param_groups[0]["params"][0].fill_(float("nan"))
        return out

    monkeypatch.setattr(torch.optim.Adam, "step", poisoned)
    cfg = TrainConfig.resolve("R_G", str(tmp_path / "r"), "quick", rendered=str(base / "D"), backbone="resnet18",
                              pretrained=False, size=32, steps_per_epoch=3, epochs=2, rendered_per_category=2,
                              checkpoint_every=100, categories=["car"])
    with pytest.raises(TrainingFailure, match="became non-finite.*the last good checkpoint is kept at") as info:
        train(cfg)
    assert info.value.exit_code == 1
    state = read_checkpoint(tmp_path / "r")
    assert state["epoch"] == 1 and not state["finished"]  # the end of the first epoch, before the poison
    assert all(torch.isfinite(v).all() for v in state["model"].values() if v.is_floating_point())


# --------------------------------------------------------------------------- #
# one line for every bad input
# --------------------------------------------------------------------------- #
def test_render_bad_input_is_one_line(library, tmp_path, reference_dir):
    env = {"BINDELTA_LIBRARY": str(library)}
    base = ["render", "--category", "car", "--n", "4", "--size", "32"]
    (tmp_path / "afile").write_text("x")
    one_line(run([*base, "--out", tmp_path / "afile"], env), 2, "exists and is not a folder")
    one_line(run([*base, "--out", "/proc/bindelta/none"], env), 2, "cannot write there")
    one_line(run([*base, "--out", tmp_path / "d", "--seed", "-1"], env), 2, "--seed must be 0 or more")
    one_line(run([*base, "--out", tmp_path / "d", "--preview", tmp_path / "p.xyz"], env), 2, "give a .png or .jpg")
    one_line(run(["render", "--category", "car", "--n", "4", "--size", "0", "--out", tmp_path / "d"], env), 2,
             "--size must be at least 8")
    fake = tmp_path / "bg"
    fake.mkdir()
    for k in range(2):
        (fake / f"{k}.jpg").write_text("not a photo")
    one_line(run([*base, "--out", tmp_path / "d", "--backgrounds", fake], env), 2, "none of its 2 photos")
    t0 = time.time()
    one_line(run([*base, "--out", tmp_path / "d", "--ray", "127.0.0.1:1"], env), 2, "no Ray cluster answers")
    assert time.time() - t0 < 60
    out = run([*base, "--out", tmp_path / "w", "--workers", "100"], env)
    assert out.returncode == 0 and f"using {os.cpu_count()}" in out.stderr
    mat = tmp_path / "cad.mat"
    import scipy.io

    cad = np.empty((1, 2), dtype=[("vertices", "O"), ("faces", "O")])
    box = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    cad[0, 0] = cad[0, 1] = (box, np.array([[1, 2, 3], [2, 3, 4]], float))
    scipy.io.savemat(mat, {"car": cad})
    one_line(run([*base, "--out", tmp_path / "m", "--models", f"{mat}#5"], env), 2, "has 2 models (#1 to #2), no #5")


def test_train_eval_predict_bad_input_is_one_line(data, tmp_path):
    base, env = data
    (tmp_path / "afile").write_text("x")
    one_line(run(["train", "R_G", "--rendered", base / "D", "--out", tmp_path / "afile"], env), 2,
             "exists and is not a folder")
    torch.save({"model": {}}, tmp_path / "noconfig.pt")
    one_line(run(["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", tmp_path / "noconfig.pt"]), 2,
             "no checkpoint.pt")
    photo = base / "photo.jpg"
    one_line(run(["predict", photo, "--category", "car", "--checkpoint", tmp_path / "noconfig.pt"]), 2,
             "not a bindelta checkpoint (no config)")

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'pwned'}",))

    torch.save({"model": Evil(), "config": {}}, tmp_path / "evil.pt")
    line = one_line(run(["predict", photo, "--category", "car", "--checkpoint", tmp_path / "evil.pt"]), 2,
                    "loads safely")
    assert "weights_only=False" not in line and not (tmp_path / "pwned").exists()
    ck = torch.load(base / "rg" / "checkpoint.pt", weights_only=True)
    del ck["sha256"]  # as a checkpoint of an older bindelta, with no checksum to catch the NaN first
    next(v for v in ck["model"].values() if v.is_floating_point()).fill_(float("nan"))
    (tmp_path / "nan").mkdir()
    torch.save(ck, tmp_path / "nan" / "checkpoint.pt")
    one_line(run(["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", tmp_path / "nan"]), 2,
             "not finite")
    rg = base / "rg"
    one_line(run(["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", rg, "--batch", "0"]), 2,
             "--batch and --top-k must be at least 1")
    one_line(run(["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", rg, "--out",
                  tmp_path / "afile"]), 2, "exists and is not a folder")
    one_line(run(["predict", photo, "--category", "car", "--checkpoint", rg, "--top-k", "-3"]), 2,
             "--top-k must be at least 1")
    one_line(run(["predict", photo, "--category", "car", "--checkpoint", rg, "--overlay", tmp_path / "x.xyz"]), 2,
             "give a .png or .jpg")
    one_line(run(["predict", photo, "--category", "chair", "--checkpoint", rg]), 2, "trained on car")
    one_line(run(["predict", photo, "--category", "car", "--checkpoint", rg, "--bbox", "100,100,200,200"]), 2,
             "entirely outside")
    out = run(["predict", photo, "--category", "car", "--checkpoint", rg, "--bbox", "-10,5,30,40", "--json"])
    assert out.returncode == 0 and "clipped to 0,5,30,40" in out.stderr
    assert json.loads(out.stdout)["bbox"] == [0.0, 5.0, 30.0, 40.0]


def test_a_huge_photo_is_refused_before_it_is_decoded(monkeypatch, tmp_path):
    from bindelta.evaluate import predict as P

    Image.new("RGB", (200, 100)).save(tmp_path / "big.png")
    monkeypatch.setattr(P, "MAX_PIXELS", 10_000)
    with pytest.raises(P.PredictInputError, match="200x100 pixels is more than"):
        P.open_photo(tmp_path / "big.png")



# --------------------------------------------------------------------------- #
# second pass (issue 24): checksummed checkpoints, manifests checked before they are
# trusted, resume by settings not path spellings, no warning before the one line
# --------------------------------------------------------------------------- #
def _largest_stored_tensor(path: Path) -> tuple[int, int]:
    """(data offset, size) in the file of the largest tensor storage of a torch.save zip."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        info = max((i for i in z.infolist() if "/data/" in i.filename), key=lambda i: i.file_size)
    with open(path, "rb") as f:
        f.seek(info.header_offset + 26)
        name_len, extra_len = int.from_bytes(f.read(2), "little"), int.from_bytes(f.read(2), "little")
    return info.header_offset + 30 + name_len + extra_len, info.file_size


def test_a_flipped_bit_in_a_checkpoint_is_one_line_and_exit_1(data, tmp_path):
    base, env = data
    run_dir = tmp_path / "copy"
    run_dir.mkdir()
    (run_dir / "checkpoint.pt").write_bytes((base / "rg" / "checkpoint.pt").read_bytes())
    ok = run(["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", run_dir, "--no-pictures"], env)
    assert ok.returncode == 0, ok.stderr  # an intact copy evaluates
    offset, size = _largest_stored_tensor(run_dir / "checkpoint.pt")
    raw = bytearray((run_dir / "checkpoint.pt").read_bytes())
    raw[offset + size // 2] ^= 0x10  # one bit of one weight
    (run_dir / "checkpoint.pt").write_bytes(bytes(raw))
    for args in (["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", run_dir, "--no-pictures"],
                 ["predict", base / "photo.jpg", "--category", "car", "--checkpoint", run_dir]):
        one_line(run(args, env), 1, "do not match the checksum", "restore it from a copy or retrain")
    one_line(run(["train", "R_G", "--rendered", base / "D", "--out", run_dir, "--resume"], env), 1,
             "do not match the checksum")


@pytest.mark.parametrize("edit, words", [
    (lambda e: e["members"][0].__setitem__(1, -100), "are not inside the shard"),
    (lambda e: e["members"][0].__setitem__(2, 10 ** 15), "are not inside the shard"),
    (lambda e: e.__setitem__("file", "/etc/passwd"), "not a plain file name in the folder"),
    (lambda e: e["members"][0].__setitem__(0, "../../x.jpg"), "not a plain file name"),
    (lambda e: e.__setitem__("bytes", "many"), "not a whole number"),
])
def test_a_manifest_is_checked_before_it_is_trusted(data, tmp_path, edit, words):
    """An edited manifest (offsets, sizes, paths out of the folder) is one line in data
    verify, eval and train, before any byte is read through it."""
    import shutil

    base, env = data
    shutil.copytree(base / "D", tmp_path / "D")
    path = tmp_path / "D" / "car" / "manifest.json"
    m = json.loads(path.read_text())
    edit(m["shards"][0])
    path.write_text(json.dumps(m))
    out = run(["data", "verify", tmp_path / "D"], env)
    assert out.returncode != 0 and "Traceback" not in out.stderr and words in out.stdout + out.stderr, out
    one_line(run(["eval", "--split", "rendered", "--root", tmp_path / "D", "--checkpoint", base / "rg",
                  "--out", tmp_path / "ev"], env), 2, words)
    one_line(run(["train", "R_G", "--rendered", tmp_path / "D", "--out", tmp_path / "t", "--steps-per-epoch", "1",
                  "--epochs", "1", "--size", "32", "--backbone", "resnet18", "--no-pretrained"], env), 2, words)


def test_resume_compares_settings_not_path_spellings(data, tmp_path, monkeypatch):
    """A run copied elsewhere (cp -a) resumes there, and absolute or relative spellings of
    the same data folder are the same setting; another data folder is not."""
    import shutil

    base, env = data
    args = ["--steps-per-epoch", "2", "--epochs", "2", "--size", "32", "--backbone", "resnet18", "--no-pretrained",
            "--rendered-per-category", "4"]
    monkeypatch.chdir(base)
    out = run(["train", "R_G", "--rendered", "D", "--out", tmp_path / "a", "--steps-per-epoch", "2", "--epochs", "1",
               *args[4:]], env)
    assert out.returncode == 0, out.stderr
    shutil.copytree(tmp_path / "a", tmp_path / "moved", symlinks=True)
    (tmp_path / "moved" / ".bindelta.lock").unlink(missing_ok=True)
    out = run(["train", "R_G", "--rendered", base / "D", "--out", tmp_path / "moved", "--resume",
               "--steps-per-epoch", "2", "--epochs", "1", *args[4:]], env)
    assert out.returncode == 0 and "already finished" in out.stderr, out.stderr
    shutil.copytree(base / "D", tmp_path / "D2")
    one_line(run(["train", "R_G", "--rendered", tmp_path / "D2", "--out", tmp_path / "moved", "--resume",
                  "--steps-per-epoch", "2", "--epochs", "1", *args[4:]], env), 2, "other settings (rendered)")


def test_no_warning_is_printed_before_the_one_line(data, tmp_path):
    """A pickle payload (torch warns about it), a mesh with NaN vertices (numpy warns): the
    user sees the one error line and nothing before it."""
    base, env = data

    class Evil:
        def __reduce__(self):
            return (os.system, ("true",))

    torch.save({"model": Evil(), "config": {}}, tmp_path / "evil.pt")
    out = run_process(["predict", base / "photo.jpg", "--category", "car", "--checkpoint", tmp_path / "evil.pt"], env)
    one_line(out, 2, "loads safely")
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    (tmp_path / "nan.obj").write_text("v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 2 3 4\n")
    out = run_process(["render", "--category", "car", "--n", "2", "--size", "32", "--models", tmp_path / "nan.obj",
               "--out", tmp_path / "r"], env)
    # the product's own "warning: skipped model" line names the file; no Python warning with its source line
    assert out.returncode == 2 and "Warning" not in out.stderr, out.stderr
    assert [l.split(":")[0] for l in out.stderr.strip().splitlines()] == ["warning", "error"], out.stderr


def test_eval_says_what_it_left_out(data, pascal3d_release, tmp_path):
    """A car-only run on a Pascal3D+ root that also holds a chair, and an unreadable
    annotation: eval says both, with counts, and writes them to metrics.json."""
    base, env = data
    root, _ = pascal3d_release
    out = run(["eval", "--split", "pascal-val", "--root", root, "--checkpoint", base / "rg", "--out", tmp_path / "ev",
               "--no-pictures"], env)
    assert out.returncode == 0, out.stderr
    assert "left out 1 test objects of categories this run has no heads for (chair 1)" in out.stderr, out.stderr
    assert "left out 1 images or annotations that could not be read" in out.stderr, out.stderr
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert m["left_out"]["categories"] == {"chair": 1} and len(m["left_out"]["unreadable"]) == 1
    assert "left out 1 test objects" in (tmp_path / "ev" / "table.md").read_text()


def test_no_file_of_the_users_is_overwritten(data, library, tmp_path):
    """An output that exists and bindelta did not write is refused (or needs --overwrite); an
    output never equals an input; nothing is written inside the CAD library."""
    base, env = data
    photo = tmp_path / "photo.jpg"
    photo.write_bytes((base / "photo.jpg").read_bytes())
    before = photo.read_bytes()
    one_line(run(["predict", photo, "--category", "car", "--checkpoint", base / "rg", "--overlay", photo], env), 2,
             "is also an input")
    assert photo.read_bytes() == before
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "table.md").write_text("my notes")
    (mine / "metrics.json").write_text('{"mine": 1}')
    one_line(run(["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", base / "rg", "--out", mine,
                  "--no-pictures"], env), 2, "was not written by bindelta", "--overwrite")
    assert (mine / "table.md").read_text() == "my notes"
    one_line(run(["render", "--category", "car", "--n", "2", "--out", library / "car" / "renders"], env), 2,
             "inside the CAD library")
    for args in (["report", base / "rg", "--out", mine / "table.md"],
                 ["assets", "sheet", "--category", "car", "--per-category", "1", "--out", mine / "sheet.png"],
                 ["render", "--category", "car", "--n", "2", "--size", "32", "--out", tmp_path / "r",
                  "--preview", mine / "sheet.png"]):
        (mine / "sheet.png").write_bytes(b"my picture")
        one_line(run(args, env), 2, "was not written by bindelta")
        assert (mine / "sheet.png").read_bytes() == b"my picture" and (mine / "table.md").read_text() == "my notes"
    # bindelta's own outputs are replaced on the next run, and --overwrite replaces the user's
    out = tmp_path / "ev"
    for _ in range(2):
        assert run(["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", base / "rg", "--out", out,
                    "--no-pictures"], env).returncode == 0
    sheet = tmp_path / "s.png"
    for _ in range(2):
        assert run(["assets", "sheet", "--category", "car", "--per-category", "1", "--size", "32", "--out", sheet],
                   env).returncode == 0
    (mine / "sheet.png").write_bytes(b"my picture")
    assert run(["assets", "sheet", "--category", "car", "--per-category", "1", "--size", "32", "--out",
                mine / "sheet.png", "--overwrite"], env).returncode == 0


@pytest.fixture
def tiny_disk(tmp_path):
    """A 2 MB tmpfs (root can mount one here, as in CI); skipped where mounting is not allowed."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("cannot mount a 2 MB tmpfs here (needs root and mount rights) for the full-disk cases")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_full_disk_is_one_line_and_leaves_no_tmp(data, library, tiny_disk):
    base, env = data
    out = run(["render", "--category", "car", "--n", "600", "--size", "64", "--shard-size", "50", "--out",
               tiny_disk / "D"], env)
    one_line(out, 1, "cannot write it", "resume")
    assert not list(tiny_disk.rglob("*.tmp")), list(tiny_disk.rglob("*"))
    assert (tiny_disk / "D" / "car" / "shard-000000.tar").is_file()  # what was written stays
    for p in tiny_disk.rglob("*.tar"):
        p.unlink()
    out = run(["train", "R_G", "--rendered", base / "D", "--out", tiny_disk / "run", "--steps-per-epoch", "1",
               "--epochs", "1", "--size", "32", "--backbone", "resnet18", "--no-pretrained"], env)
    one_line(out, 1, "cannot write it")
    assert not list(tiny_disk.rglob("*.tmp")), list(tiny_disk.rglob("*"))


def test_machine_limits_are_one_line(data, tmp_path, monkeypatch):
    """A read-only run folder under eval and report, compare --out a file, a symlink loop as
    --out: one line each (root ignores chmod, so the read-only folder is a write refused with
    EROFS, as a read-only mount refuses it)."""
    import errno
    import pathlib

    from bindelta.errors import BindeltaError
    from bindelta.evaluate.evaluator import evaluate_run

    base, env = data
    real_write = pathlib.Path.write_text

    def read_only(self, *a, **k):
        if str(self).startswith(str(tmp_path / "ro")):
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real_write(self, *a, **k)

    evaluate_run(base / "rg", "rendered", base / "D", None, pictures=False)  # RUN/eval-rendered
    monkeypatch.setattr(pathlib.Path, "write_text", read_only)
    with pytest.raises(BindeltaError, match="cannot write there .Read-only file system") as e:
        evaluate_run(base / "rg", "rendered", base / "D", tmp_path / "ro", pictures=False)
    assert e.value.exit_code == 1
    (tmp_path / "ro").mkdir(exist_ok=True)
    monkeypatch.setattr(sys, "argv", ["bindelta", "report", str(base / "rg"), "--split", "rendered",
                                      "--out", str(tmp_path / "ro" / "report.md")])
    from bindelta import cli

    with pytest.raises(SystemExit) as done:
        cli.main()
    assert done.value.code == 1 and not (tmp_path / "ro" / "report.md").exists()
    monkeypatch.undo()
    (tmp_path / "afile").write_text("x")
    one_line(run(["compare", base / "rg", "--split", "rendered", "--out", tmp_path / "afile"], env), 2,
             "exists and is not a folder")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    for args in (["eval", "--split", "rendered", "--root", base / "D", "--checkpoint", base / "rg", "--out",
                  tmp_path / "loop", "--no-pictures"],
                 ["report", base / "rg", "--split", "rendered", "--out", tmp_path / "loop"],
                 ["render", "--category", "car", "--n", "2", "--out", tmp_path / "loop"]):
        out = run(args, env)
        assert out.returncode in (1, 2) and len([l for l in out.stderr.splitlines() if l.startswith("error:")]) == 1 \
            and "Traceback" not in out.stderr, out.stderr


@pytest.mark.parametrize("args, words", [
    (["render", "--category", "car", "--n", str(10 ** 20), "--size", "64"], "needs at least"),
    (["train", "R_G", "--size", "100000", "--backbone", "resnet18", "--no-pretrained"], "a training step of"),
    (["train", "R_G", "--rendered-per-category", "100000", "--backbone", "resnet18", "--no-pretrained"],
     "a training step of 100000 images"),
    (["assets", "build", "--variants", str(10 ** 11)], "needs at least"),
])
def test_sizes_are_checked_before_the_work(data, tmp_path, args, words):
    """Jobs that cannot fit the machine's memory or disk: one line, exit 2, within seconds."""
    base, env = data
    if args[0] == "render":
        args = args + ["--out", tmp_path / "D"]
    elif args[0] == "train":
        args = args + ["--rendered", base / "D", "--out", tmp_path / "run"]
    else:
        args = args + ["--out", tmp_path / "lib"]
    t0 = time.time()
    one_line(run(args, env), 2, words)
    assert time.time() - t0 < 120
    assert not (tmp_path / "run" / "checkpoint.pt").exists() and not list(tmp_path.rglob("*.tar"))
