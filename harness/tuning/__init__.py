"""Loop analysis and tuning of the joint velocity PIDs."""
