"""System identification of the actuator and the damper from measured records (issue 22)."""
