"""Pictures of fields and paths (matplotlib) and, later, meshcat replays."""
