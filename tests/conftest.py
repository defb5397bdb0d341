import os
import tempfile

os.environ.setdefault("MPLBACKEND", "Agg")
# The compiled-code cache of a test session is its own (a fresh machine's, cold at the start),
# never the user's ~/.cache/auv_symbolic; subprocesses inherit it. AUV_SYMBOLIC_CACHE_DIR set by
# the caller wins (e.g. to rerun the suite warm).
if "AUV_SYMBOLIC_CACHE_DIR" not in os.environ:
    os.environ["AUV_SYMBOLIC_CACHE_DIR"] = tempfile.mkdtemp(prefix="auv_symbolic_test_cache_")
