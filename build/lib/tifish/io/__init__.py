"""Readers and writers of the tifish file formats (SPEC.md sections 2-4), all validated."""
