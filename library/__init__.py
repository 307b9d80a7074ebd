"""The shipped clip library (package data): real motion capture with provenance."""
