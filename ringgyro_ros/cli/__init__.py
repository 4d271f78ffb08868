"""Command-line tools (thin: argument parsing and file I/O around the physics)."""
