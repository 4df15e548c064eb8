"""From recordings to a gait report: angles, events, cycles, parameters, normal reference and scores."""

from .gait import AnalysisOptions, GaitAnalysis, analyse, analyse_table

__all__ = ["AnalysisOptions", "GaitAnalysis", "analyse", "analyse_table"]
