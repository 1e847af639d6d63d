"""The twin's camera frames: a scene's geometry per pixel, then its light.

- :mod:`.renderer`: :class:`~.renderer.Renderer`, the three stages of a frame, and
  :func:`~.renderer.encode_jpeg`;
- :mod:`.camera`: COLD's pinhole camera ray cast through the floor plan, per pixel a
  texel and a cell;
- :mod:`.boxes`: the furniture boxes in the camera's view, painted over its walls;
- :mod:`.shading`: light and sensor on that geometry;
- :mod:`.lighting`: COLD's three conditions as light maps on the plan's grid.
"""
