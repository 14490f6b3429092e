"""render/: offscreen rendering of CAD models in the Pascal3D+ camera convention.

Render for CNN's recipe, resumable and sharded:

- ``recipe``: Render for CNN's numbers (viewpoints, lights, truncation, backgrounds, materials):
  one SampleSpec per sample, drawn from (seed, category, index) alone;
- ``engine``: one sample: camera, lights, truncation crop, composite, encoding and its Label;
- ``job``: a rendering job: RenderConfig, Recipe, ShardTask, planning and resume, the writer;
- ``workers``: where shards render: this process, local processes or a Ray cluster;
- ``backend`` picks the OpenGL platform (OSMesa on the CPU, EGL on a GPU); ``offscreen``
  renders a mesh from a Pascal3D+ viewpoint through ``lean`` (pyrender with less Python work
  a frame); ``scene`` builds the scenes every picture uses; ``model_cache`` keeps models met
  before as pyrender arrays (a later job does not parse them);
- ``textures`` (--materials textured) and ``backgrounds`` (photos, procedural clutter);
- ``sheet`` tiles images into labelled contact sheets, ``preview`` draws a data folder's first
  samples and the library's models, ``testscene`` is the orientation box that ``bindelta info``
  and ``make demo`` render.
"""
