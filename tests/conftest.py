"""Shared test settings: hypothesis writes no example database into the repo."""
from hypothesis import settings

settings.register_profile("ci", database=None, deadline=None, print_blob=True)
settings.load_profile("ci")
