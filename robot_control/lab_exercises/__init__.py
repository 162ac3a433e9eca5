"""Lab exercises: L8_admittance (the lab node) and L8_conf (its parameters)."""
