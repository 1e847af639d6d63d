"""Floor plans of the twin: where the rooms, walls, doorways, lamps and windows are.

- :mod:`.grid`: :class:`~.grid.FloorPlan`, the occupancy grid every later stage reads;
- :mod:`.grown`: plans grown around real COLD trajectories (``places.lst``), with
  :mod:`.rectilinear` (rooms as unions of boxes of cells) and :mod:`.fittings` (lamps and
  windows);
- :mod:`.building`: one building per COLD lab part, from all its label files;
- :mod:`.procedural`: COLD-like labs from a seed;
- :mod:`.outline`: a plan's walls and room names for the viewer's map.
"""
