"""Test-session settings: the CLIs' persistent compilation cache stays off, so that tests
neither read nor write the user's cache (``jaxnav.compile_cache``)."""

import os

os.environ["JAXNAV_COMPILATION_CACHE"] = "off"
