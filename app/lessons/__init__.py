"""Lessons: guided exercises that check the student's own design (issue 26; docs/LESSONS.md).

model (the file format), quantities (what a check may name), edits (design edits on a preset),
reading (files, bundled lessons), evaluate (the checks on a design), checking (`lesson check`)."""
