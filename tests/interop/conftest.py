"""The interop tests: headless matplotlib; each library skips (naming the extra) where it is missing."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
