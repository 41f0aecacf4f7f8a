"""Recorders: sinks that turn a run's snapshots into files and live views."""
