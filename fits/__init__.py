"""Subjects, objectives, metrics, fitting and cohorts."""
from .subject import Subject, TARGET_KINDS, TARGET_SI_UNITS, GRF_UNITS, POWER_UNITS, CURVE_AXES
from .metrics import (SPATIOTEMPORAL_OUTPUTS, abs_relative_error, adjusted_r2, err_sim_summary,
                      errors_table, normalised_time, relative_error, resample_curve,
                      spatiotemporal_errors, symmetry_ratio, symmetry_ratios)
from .identifiability import identifiability, relative_jacobian
from .datasets import (heeled_literature, literature_sources, literature_subject, stroke_cohort,
                       stroke_subject_id, stroke_table, thesis_error_tables, thesis_errors,
                       thesis_heeled_results)
from .objective import FitObjective
from .multistart import sample_starts
from .fit import FitResult, add_fit_parser, fit, fit_dict

__all__ = [
    "Subject", "TARGET_KINDS", "TARGET_SI_UNITS", "GRF_UNITS", "POWER_UNITS", "CURVE_AXES",
    "SPATIOTEMPORAL_OUTPUTS", "abs_relative_error", "adjusted_r2", "err_sim_summary",
    "errors_table", "normalised_time", "relative_error", "resample_curve",
    "spatiotemporal_errors", "symmetry_ratio", "symmetry_ratios",
    "identifiability", "relative_jacobian",
    "heeled_literature", "literature_sources", "literature_subject", "stroke_cohort",
    "stroke_subject_id", "stroke_table", "thesis_error_tables", "thesis_errors",
    "thesis_heeled_results",
    "FitObjective", "sample_starts", "FitResult", "add_fit_parser", "fit", "fit_dict",
]
