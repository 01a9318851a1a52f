"""The strategic planner of the paper (Sections 2-5): IO-free, numpy and scipy only."""
