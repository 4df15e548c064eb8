"""From recordings to a gait report: angles, events, cycles, parameters, normal reference and scores.

The entry point is analysis.gait.analyse. Nothing is imported here, so that the CLI can read
analysis.options without loading scipy.
"""
