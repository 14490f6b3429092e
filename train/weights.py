"""Where pretrained (ImageNet) backbone weights come from: a file the user gives
(``--weights PATH``, a torchvision state_dict) or the torch hub cache when it
already holds them. Nothing is ever downloaded: these machines have no internet."""
from __future__ import annotations

from pathlib import Path


def hub_checkpoint_dir() -> Path:
    """torch hub's checkpoint folder (``$TORCH_HOME/hub/checkpoints``), where torchvision caches weights."""
    import torch.hub

    return Path(torch.hub.get_dir()) / "checkpoints"


def torchvision_weights(arch: str) -> list:
    """The ImageNet weights torchvision publishes for ``arch``, oldest first (e.g. resnet50:
    IMAGENET1K_V1, IMAGENET1K_V2); [] when torchvision has none."""
    from torchvision.models import get_model_weights

    try:
        return list(get_model_weights(arch))
    except (ValueError, KeyError):
        return []


def cached_weights_file(arch: str) -> Path | None:
    """The cached ImageNet weights file of torchvision model ``arch`` (e.g. 'resnet50'), or None.

    Looks for the file name of each of the architecture's torchvision weights in
    :func:`hub_checkpoint_dir`, the oldest first: IMAGENET1K_V1 (``resnet50-0676ba61.pth``)
    before IMAGENET1K_V2 (``resnet50-11ad3fa6.pth``). V1 is what the paper started from: the
    authors' ``featureModels.py`` (line 17) builds ``models.resnet50(pretrained=True)``, which in the
    torchvision of 2018 was the only set of ImageNet weights, later named IMAGENET1K_V1.
    """
    for weights in torchvision_weights(arch):
        path = hub_checkpoint_dir() / Path(weights.url).name
        if path.is_file():
            return path
    return None


def weights_name(arch: str, path: Path) -> str | None:
    """torchvision's name of the weights file ``path`` of ``arch`` (e.g. 'IMAGENET1K_V1'), by file name."""
    for weights in torchvision_weights(arch):
        if Path(weights.url).name == Path(path).name:
            return weights.name
    return None

