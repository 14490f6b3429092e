"""train/: the feature network, per-category pose heads and the trainer.

``weights`` says where pretrained backbone weights are looked for (never downloaded).
"""
