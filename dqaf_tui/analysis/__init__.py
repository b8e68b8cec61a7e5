"""Telemetry metrics, segments, calibration, score, progress, evidence and the assessment pipeline."""
