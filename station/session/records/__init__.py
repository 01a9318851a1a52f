"""What a session records and shows: its folder, session.mcap, the live view, the
pictures, the terminal."""
