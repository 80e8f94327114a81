"""The bundled lessons (JSON files, docs/LESSONS.md), installed as the package ``formation_lessons``.

Find the folder with ``app.lessons.reading.lessons_dir()``; this file only makes the folder a package so
that the lessons ship in the wheel.
"""
