"""What flies a session: the pilot, Level 1 and Level 2, the flight, the props' health,
the current, the planning worker."""
