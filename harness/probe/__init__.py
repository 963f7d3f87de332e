"""Probing a converter FMU on a test bench: its conventions and scaling, and a datasheet."""
