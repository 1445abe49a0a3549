"""The console scripts (``[project.scripts]`` -> :mod:`teleograsp.cli.entrypoints`) and the
commands that assemble a twin or a real rig from every layer below: ``grasping``
(:mod:`.grasping`), ``teleograsp-twin`` (:mod:`.twin`), ``teleograsp-robot-server``
(:mod:`.robot_server`), ``teleograsp-calibrate`` (:mod:`.calibrate`)."""
