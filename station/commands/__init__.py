"""scamp-station's commands: each one's arguments and what it runs (`main` dispatches)."""
