"""``tools/course.py`` loaded as the module ``course`` (tools/ is not a package)."""

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def load():
    if "course" not in sys.modules:
        spec = importlib.util.spec_from_file_location("course", REPO / "tools" / "course.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules["course"] = module
        spec.loader.exec_module(module)
    return sys.modules["course"]
