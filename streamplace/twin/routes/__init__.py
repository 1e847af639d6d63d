"""Where the twin's robot drives, and when: a route through a floor plan, its timing and the
odometry a real robot would have logged along it.

- :mod:`.roadmap`: the doors of a plan, a PRM over the floor and RRT* inside rooms;
- :mod:`.tour`: COLD's standard and extended paths through a plan, planned on the roadmap;
- :mod:`.motion`: a path driven at COLD's speeds and sampled at its camera's rate;
- :mod:`.redrive`: another run along a recorded real path;
- :mod:`.odometry`: drifting wheel odometry alongside a true path.
"""
