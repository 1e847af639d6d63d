"""The COLD twin: floor plans, tours, odometry and a renderer that writes the COLD layout."""
