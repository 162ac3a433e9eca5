"""Lab 8's exercises, one file per family; ``registry.py`` maps each exercise id to its class."""
