"""teleograsp: the project's own package, the floor and the roof of the house.

- :mod:`teleograsp.core` (the floor): errors, the value types (``RGBDFrame``,
  ``CameraIntrinsics``, ``Grasp``), rigid transforms, versioned-file I/O, safe text. It imports
  nothing of ours, so every other package can build on it.
- :mod:`teleograsp.bench` and :mod:`teleograsp.cli` (the roof): the benchmark and the console
  scripts, which compose ``robots``, ``scenes``, ``grasping`` and ``webteleop``.

Layers (``lint-imports`` checks them, function-level imports included): ``teleograsp.bench`` /
``teleograsp.cli`` -> ``webteleop`` -> ``grasping`` -> ``scenes`` -> ``robots`` ->
``teleograsp.core``. See docs/ARCHITECTURE.md.
"""
