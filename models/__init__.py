"""MJCF models of the test rig (package data; see README.md in this folder)."""
