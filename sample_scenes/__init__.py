"""Sample scenes: procedural .blend files that reproduce the paper's figures.

``python sample_scenes/build.py --out out/scenes [name ...]`` builds them headlessly
with the installed extension; ``shapes`` and ``textures`` are plain NumPy, shared with
the docs' figures (``tools/render_figures.py``).
"""
