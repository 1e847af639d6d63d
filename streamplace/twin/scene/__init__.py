"""What the twin's camera sees in a floor plan, before light: textures, furniture, doorways
and the run-to-run changes.

- :mod:`.build`: :class:`~.build.Scene` and :func:`~.build.build_scene`, one look per room
  fixed by the lab and the room label;
- :mod:`.furniture`: what stands in a room of each COLD category, and where;
- :mod:`.textures`: procedural, tileable textures;
- :mod:`.variation`: what differs between two drives through one building.
"""
