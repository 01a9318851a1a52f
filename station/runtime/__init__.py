"""The station at run time: the asyncio link, vehicle time, the command stream, Level 1 and 2."""
