"""Tests never touch the user's cache folder: representation images go to one temporary cache."""

import os
import tempfile

os.environ.setdefault("NATURAL_CONTROL_CACHE", tempfile.mkdtemp(prefix="natural-control-test-cache-"))
