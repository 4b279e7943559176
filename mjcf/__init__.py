"""The robots' MJCF files (data): Sliding Star's ``scene.xml`` and ``sliding_star.xml``, and the
generated robots in ``robots/``. See this folder's README.md for the parameters and their sources."""
