"""Locosim's base controllers for fixed-base manipulators (lab 8, UR5)."""
