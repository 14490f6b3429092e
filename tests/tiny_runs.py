"""Tiny training runs for the tests (tests import it as ``tiny_runs``): renders of three
categories at 32 px and a quick-preset config of ResNet-18 from random weights on them.

``tiny_config`` checkpoints at phase and epoch ends only (``checkpoint_every=100``: a
checkpoint of ResNet-18 with its Adam state is ~135 MB, most of a tiny run's time); the
tests of a kill inside an epoch ask for ``checkpoint_every=3`` themselves.
"""
from bindelta.train.trainer import TrainConfig

CATEGORIES = ["car", "bottle", "chair"]


def render_three_categories(library, out, n: int):
    """``n`` renders (32 px, one shard) of each of car, bottle and chair into ``out``."""
    from bindelta.render.job import RenderConfig, run_render_job

    run_render_job(RenderConfig(categories=CATEGORIES, n=n, size=32, out=out, library=str(library), shard_size=n),
                   progress_bar=False)
    return out


def tiny_config(tmp_path, model: str, data, **kw) -> TrainConfig:
    """A 2-epoch run of ``model`` (6 steps an epoch, a 6-step warm-up, batches of 12) on
    ``data`` into ``tmp_path/model``; ``kw`` overrides any TrainConfig field."""
    base = dict(rendered=str(data), backbone="resnet18", pretrained=False, size=32, steps_per_epoch=6, epochs=2,
                init_steps=6, lr=1e-3, lr_decay=1.0, workers=0, kmeans=8, checkpoint_every=100,
                rendered_per_category=4, categories=CATEGORIES)
    base.update(kw)
    return TrainConfig.resolve(model, str(tmp_path / model), "quick", **base)
