"""Certified workspaces and maps of cable robots: wrench-feasible workspace, kinematic sensitivity."""
