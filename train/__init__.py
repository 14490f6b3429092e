"""train/: the feature network, per-category pose heads and the trainer.

- ``models``: the table of the paper's 11 models (ModelSpec) and PoseNet; ``backbones``: the
  feature-network registry; ``weights``: where ImageNet weights are looked for (never
  downloaded); ``heads``: the per-category heads;
- ``losses``: the loss terms (equations 1-12) and the targets from the pose dictionary;
  ``predict``: the prediction rule of every model (and --tta mirror's pooling);
- ``trainer``: TrainConfig, setup, train_one_epoch, validate, train; ``validation``: the
  held-out set, predict_all, scores; ``monitor``: metrics.jsonl, TensorBoard, progress;
- ``checkpoint``: save, read (weights_only) and load_model; ``averaging``: --average-from's
  weight average (stochastic weight averaging).
"""
