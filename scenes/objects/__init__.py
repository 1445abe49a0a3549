"""Object geometry: parts (geoms), procedural shapes, mesh loading and the built-in catalog."""
