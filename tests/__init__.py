"""The tests, laid out as the library: ``tests/planners/test_boots.py`` tests
``boots_trl/planners/boots.py``, ``tests/envs/`` tests ``envs/`` (``boots_trl.envs``), recipe
smoke tests sit in ``tests/recipes/``. Each folder is a package, so that files of the same
name (``test_config.py``) coexist; shared helpers are imported as ``tests.<folder>.helpers``."""
