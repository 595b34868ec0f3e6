"""Recordings as first-class artifacts: read (recording), verify, inspect (stats, plots),
export and republish.  Everything but `republish` is free of rclpy plumbing; `verify` uses
rclpy's serializer only, to compare bytes."""
