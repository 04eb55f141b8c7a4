"""Controller plug-ins."""
