"""data/: datasets read from disk (Pascal3D+ release 1.1, rendered shards).

``pascal3d`` locates a Pascal3D+ root (``--root`` or ``$BINDELTA_PASCAL3D``) and
checks its layout (CONVENTIONS.md).
"""
