"""render/: offscreen rendering of CAD models in the Pascal3D+ camera convention.

``backend`` picks the OpenGL platform (OSMesa on the CPU, EGL on a GPU),
``offscreen`` renders a mesh from a Pascal3D+ viewpoint, ``sheet`` tiles images into
labelled contact sheets, ``testscene`` is the orientation box that ``bindelta info``
and ``make demo`` render.
"""
