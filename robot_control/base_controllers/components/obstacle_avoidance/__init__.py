"""Artificial potential-field planner (lab 8, section 3)."""
