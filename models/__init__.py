"""The twin's MuJoCo scenes, shipped inside the wheel as the package ``lasertwin.models``.

The folder stays at the repository's top (one folder per model, as MuJoCo Menagerie does); the
build maps it onto ``lasertwin.models`` (setup.py), and :mod:`lasertwin.physics.robot` finds it with
:mod:`importlib.resources`, so an installed wheel runs from any folder.
"""
