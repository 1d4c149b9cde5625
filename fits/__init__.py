"""Subjects, objectives, metrics, fitting and cohorts."""
