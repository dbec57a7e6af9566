"""Behaviour vocabularies derived from one long motion (PDBV)."""
