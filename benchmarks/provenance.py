"""Where a benchmark's figures come from: the commit they were made at (for results files)."""
from __future__ import annotations

import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent


def commit(where: Path | None = None) -> str:
    """The short hash of HEAD of the checkout holding ``where`` (default: this one), with
    " with uncommitted changes" when tracked files differ (results files under
    benchmarks/results/ aside: they are what the runs write, not what they measure, and a
    run that follows another before its file is committed measures the same code)."""
    where = where or HERE
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=where, capture_output=True, text=True,
                              check=True).stdout.strip()
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=where, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":(exclude)benchmarks/results"], cwd=top, capture_output=True, text=True).stdout.strip()
        return head + (" with uncommitted changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def command_line() -> str:
    """This run's command as a shell line, ``python benchmarks/NAME.py ARGS (at COMMIT)``."""
    import shlex
    import sys

    return shlex.join(["python", "benchmarks/" + Path(sys.argv[0]).name, *sys.argv[1:]]) + f" (at {commit()})"


def machine() -> str:
    """The machine in a few words: CPU model, cores, memory, GPU (e.g. '2-core Intel Xeon ..., 24 GB, no GPU')."""
    import os

    cpu = "unknown CPU"
    try:
        info = dict(li.split(":", 1) for li in Path("/proc/cpuinfo").read_text().split("\n\n")[0].splitlines()
                    if ":" in li)
        info = {k.strip(): v.strip() for k, v in info.items()}
        flags = info.get("flags", "").split()
        # the widest vector instructions, which decide the CPU kernels torch runs and so the float
        # rounding of a training run: two processors of one name can differ here, and the same
        # code and seed then train to other weights (docs/benchmarks.md, the demo)
        isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
        cpu = f"{info.get('model name', cpu)} (family {info.get('cpu family', '?')} model {info.get('model', '?')}, {isa})"
    except (OSError, ValueError):
        pass
    mem = ""
    try:
        kb = int(next(li for li in Path("/proc/meminfo").read_text().splitlines() if li.startswith("MemTotal")).split()[1])
        mem = f", {kb / 1024 ** 2:.0f} GB"
    except (OSError, StopIteration, ValueError):
        pass
    gpu = "no GPU"
    try:
        out = subprocess.run(["nvidia-smi", "--query-gpu=name", "--format=csv,noheader"], capture_output=True,
                             text=True, timeout=10)
        if out.returncode == 0 and out.stdout.strip():
            gpu = out.stdout.strip().splitlines()[0]
    except (OSError, subprocess.SubprocessError):
        pass
    return f"{os.cpu_count()}-core {cpu}{mem}, {gpu}"


def write_results(name: str, figures: dict, table: list[tuple], header: tuple, seconds: float,
                  note: str = "") -> Path:
    """Write ``benchmarks/results/NAME.json`` (the figures, with the command, commit, machine,
    date and wall time) and ``NAME.md`` (one Markdown table of ``header`` and ``table`` rows,
    under the same provenance). Returns the JSON's path."""
    import json
    import sys
    import time

    out = HERE / "results"
    out.mkdir(exist_ok=True)
    record = {"figures": figures, "command": " ".join(["benchmarks/" + Path(sys.argv[0]).name, *sys.argv[1:]]),
              "commit": commit(), "machine": machine(), "date": time.strftime("%Y-%m-%d"),
              "wall_seconds": round(seconds, 1)}
    (out / f"{name}.json").write_text(json.dumps(record, indent=1) + "\n")
    lines = [f"# {name} (written by benchmarks/{Path(sys.argv[0]).name})", "",
             f"`{record['command']}` at {record['commit']}, {record['machine']}, {record['date']}, "
             f"{record['wall_seconds']} s.", ""]
    if note:
        lines += [note, ""]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in table]
    (out / f"{name}.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / name}.json and .md")
    return out / f"{name}.json"
