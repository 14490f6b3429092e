"""data/: datasets read from disk (Pascal3D+ release 1.1, rendered shards) and what training draws.

- ``pascal3d``: a Pascal3D+ root (``--root`` or ``$BINDELTA_PASCAL3D``) read as released, its
  splits and filters (CONVENTIONS.md); ``pascal3d_fit``: the viewpoint and truncation KDEs
  handed to render as files;
- ``rendered``: what ``bindelta render`` wrote (shards.py's Manifest and Label);
- ``jitter``: the paper's 3D pose jitter; ``offline``: its variants written to disk;
- ``dictionary``: the K-Means pose dictionary; ``datasets``: the datasets and the batches
  balanced over categories; ``augment``: photo-like augmentation;
- ``catalog``: every split by one name (``bindelta data list / summary``).
"""
