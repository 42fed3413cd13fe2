"""Committed regression baselines (package data)."""
