"""Telemetry metrics, segments, calibration, score, progress, evidence, the pipeline."""
