"""What a run tells while it trains: metrics.jsonl, TensorBoard events and a progress bar.

``RUN/metrics.jsonl`` gets one JSON line a step (phase, model, epoch, step, the global
step, every loss term, lr, img/s), one at each epoch's end (mean loss, seconds) and one a
validation (``"val"``: the set's name, the mean and per-category MedErr and Acc_pi/6, its
seconds). With the ``tensorboard`` package installed (``pip install bindelta[tensorboard]``)
and ``--no-tensorboard`` not given, the same scalars go to ``RUN/tb/`` (``loss/TERM``,
``lr``, ``img_per_s``, ``val/mederr_deg``, ``val/acc``, ``val/mederr_deg/CATEGORY``) with
the global step as x, and once an epoch a grid of validation images with the predicted
and the true pose drawn (:func:`bindelta.train.validation.draw_axes`).

Progress: a tqdm bar a phase on a terminal (steps, img/s over the last 50 steps, the
phase's and the run's time left); plain lines every 10 steps when stderr is not a
terminal (CI, logs), the same facts.
"""
from __future__ import annotations

import json
import logging
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)


#: a step record's keys that are not scalars to plot
STEP_KEYS = ("phase", "model", "epoch", "step", "global_step")
#: TensorBoard tags of the scalars that are not loss terms (the others: loss/TERM)
TAGS = {"loss": "loss/total", "lr": "lr", "img_per_s": "img_per_s", "alpha": "alpha"}


def tensorboard_writer(folder: Path, purge_step: int | None):
    """A SummaryWriter into ``folder`` (events after ``purge_step`` dropped: a resumed run
    rewrites what came after its checkpoint), or None when tensorboard is not installed."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # the optional extra is not installed
        return None
    return SummaryWriter(str(folder), purge_step=purge_step)


def duration(seconds: float) -> str:
    """'1 h 02 min', '3 min 05 s' or '12 s'."""
    s = int(round(max(seconds, 0)))
    if s >= 3600:
        return f"{s // 3600} h {s % 3600 // 60:02d} min"
    if s >= 60:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s} s"


class RunLog:
    """metrics.jsonl, TensorBoard and progress of one run (rank 0; other ranks get none).

    ``total_steps``: the run's optimiser steps in all phases; ``done``: those already taken
    (a resumed run), for the time left."""

    def __init__(self, out: Path, total_steps: int, done: int, tensorboard: bool):
        self.metrics = open(out / "metrics.jsonl", "a")
        self.tb = tensorboard_writer(out / "tb", purge_step=done or None) if tensorboard else None
        self.total, self.done = total_steps, done
        self.times: deque = deque(maxlen=51)  # (time, images) of the last steps
        self.bar = None
        self.tty = sys.stderr.isatty()

    # -- per phase and step -------------------------------------------------------------
    def start_phase(self, name: str, model: str, epoch: int, epochs: int, steps: int, first: int) -> None:
        self.label = f"[{name} {model}] epoch {epoch + 1}/{epochs}"
        self.phase_steps, self.times = steps, deque(maxlen=51)
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=steps, initial=first, desc=self.label, unit="step", file=sys.stderr,
                            dynamic_ncols=True, leave=True)

    def rate(self) -> tuple[float, float]:
        """(img/s, s a step) over the last 50 steps (0, 0 before two)."""
        if len(self.times) < 2:
            return 0.0, 0.0
        (t0, _), (t1, _) = self.times[0], self.times[-1]
        images = sum(n for _, n in list(self.times)[1:])
        return images / max(t1 - t0, 1e-9), (t1 - t0) / (len(self.times) - 1)

    def step(self, record: dict, global_step: int, images: int, step: int) -> None:
        self.times.append((time.perf_counter(), images))
        self.done = global_step + 1
        rate, per_step = self.rate()
        record = {**record, "global_step": global_step, "img_per_s": round(rate, 2)}
        self.metrics.write(json.dumps(record) + "\n")
        if self.tb is not None:
            for key, value in record.items():
                if key not in STEP_KEYS:
                    self.tb.add_scalar(TAGS.get(key, f"loss/{key}"), float(value), global_step)
        left_phase = duration((self.phase_steps - step - 1) * per_step) if per_step else "?"
        left_run = duration((self.total - self.done) * per_step) if per_step else "?"
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix_str(f"loss {record['loss']:.4f}, {rate:.1f} img/s, run {left_run} left", refresh=False)
        elif step % 10 == 0 or step + 1 == self.phase_steps:
            log.info("  %s step %d/%d loss %.4f  %.1f img/s  %s left in the phase, %s in the run", self.label,
                     step + 1, self.phase_steps, record["loss"], rate, left_phase, left_run)

    def end_phase_epoch(self, record: dict) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        self.metrics.write(json.dumps(record) + "\n")
        self.metrics.flush()

    # -- validation -----------------------------------------------------------------------
    def validation(self, record: dict, global_step: int, grid: np.ndarray | None) -> None:
        self.metrics.write(json.dumps(record) + "\n")
        self.metrics.flush()
        line = (f"  validation on {record['val']} ({record['n']} objects, {record['seconds']:.1f} s): mean MedErr "
                f"{record['mederr_deg']:.2f} deg, Acc_pi/6 {record['acc']:.3f}"
                + (" (best so far: best.pt)" if record.get("best") else ""))
        if self.bar is not None:
            self.bar.write(line, file=sys.stderr)
        else:
            log.info("%s", line)
        if self.tb is not None:
            self.tb.add_scalar("val/mederr_deg", record["mederr_deg"], global_step)
            self.tb.add_scalar("val/acc", record["acc"], global_step)
            for c, v in record["per_category"].items():
                self.tb.add_scalar(f"val/mederr_deg/{c}", v["mederr_deg"], global_step)
            if grid is not None:
                self.tb.add_image("val/poses", grid, global_step, dataformats="HWC")  # thick: predicted, thin: true
            self.tb.flush()

    def average_validation(self, record: dict) -> None:
        """The validation of --average-from's averaged weights after the last epoch: its own
        metrics line (key ``val_average``, so that the curve of the last weights' validations
        stays as it is), a printed line and a TensorBoard scalar."""
        self.metrics.write(json.dumps(record) + "\n")
        self.metrics.flush()
        log.info("  validation of the mean of the last %d steps' weights on %s (%d objects): mean MedErr %.2f deg, "
                 "Acc_pi/6 %.3f", record["steps_averaged"], record["val_average"], record["n"], record["mederr_deg"],
                 record["acc"])
        if self.tb is not None:
            self.tb.add_scalar("val/mederr_deg_averaged_weights", record["mederr_deg"], record["global_step"])
            self.tb.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        self.metrics.close()
        if self.tb is not None:
            self.tb.close()
