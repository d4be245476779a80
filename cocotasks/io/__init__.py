"""Readers and writers for the COCO-Tasks file formats (SPEC §4)."""
