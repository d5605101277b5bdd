"""Pouring task: particle liquid, bottle, glass on a scale (structured-exploration paper, sec. IV).

Physics pieces (liquid, bottle, glass, scale, particles, scene) are listed in
this package's README.md; the Task and its teacher live in ``task.py`` and
``teacher.py``.
"""
