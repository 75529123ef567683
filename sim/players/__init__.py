"""Scripted players: human-like hand motion through the same command interface as a person's device."""
