"""Where pretrained (ImageNet) backbone weights come from: a file the user gives
(``--weights PATH``, a torchvision state_dict) or the torch hub cache when it
already holds them. Nothing is ever downloaded: these machines have no internet."""
from __future__ import annotations

from pathlib import Path


def hub_checkpoint_dir() -> Path:
    """torch hub's checkpoint folder (``$TORCH_HOME/hub/checkpoints``), where torchvision caches weights."""
    import torch.hub

    return Path(torch.hub.get_dir()) / "checkpoints"


def cached_weights_file(arch: str) -> Path | None:
    """The cached ImageNet weights file of torchvision model ``arch`` (e.g. 'resnet50'), or None.

    Looks only for the file name of the architecture's default torchvision weights
    (e.g. ``resnet50-11ad3fa6.pth``) in :func:`hub_checkpoint_dir`.
    """
    from torchvision.models import get_model_weights

    try:
        weights = get_model_weights(arch).DEFAULT
    except (ValueError, KeyError):
        return None
    path = hub_checkpoint_dir() / Path(weights.url).name
    return path if path.is_file() else None
