"""Readers and writers of motion clip files."""
