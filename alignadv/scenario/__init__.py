"""Scenario types, ScenarioNet import/export, procedural synthesis, codec, datasets, rendering."""
