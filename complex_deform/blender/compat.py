"""Differences between the Blender versions the extension supports (4.2 to 5.x), one function each."""


# --- smooth transparency (image planes) ---------------------------------------
# EEVEE Next (Blender 4.2+) chooses transparency per material with
# ``surface_render_method`` ('DITHERED' grains semi-transparent pixels,
# 'BLENDED' blends them); EEVEE Legacy (before 4.2) had ``blend_method``
# ('BLEND').  Cycles blends alpha either way.

def use_blended_transparency(material) -> None:
    """Semi-transparent pixels of ``material`` blend smoothly in EEVEE (no dither grain)."""
    if hasattr(material, "surface_render_method"):  # Blender 4.2, 4.5, 5.x
        material.surface_render_method = "BLENDED"
    else:  # Blender before 4.2
        material.blend_method = "BLEND"
