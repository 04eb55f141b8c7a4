"""Runnable MJCF scenes (package data)."""
