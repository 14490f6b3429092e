"""assets/: CAD models in the Pascal3D+ object frame (z up, front -y, centred, unit diagonal).

- ``shapes`` and ``categories``: the procedural parts and the generators of the 12 categories'
  kinds; ``library``: the bundled library built from them (deterministic, bit for bit);
- ``loaders``: real CAD files (OBJ, GLB, PLY, STL, OFF, Pascal3D+ .mat) and their frames;
- ``lookup``: a category's models, from the library or a user's ``--models`` (ModelRef);
  ``check_cache``: what checking a model file found, kept by its bytes (not parsed again).
"""
