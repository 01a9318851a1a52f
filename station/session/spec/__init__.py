"""What a session is and what it leaves: its file, --set, the checks, the result."""
