# Make the repository importable when the package is not installed (e.g. a bare `pytest tests/cpp`).
import sys
from pathlib import Path

_ROOT = str(Path(__file__).resolve().parents[2])
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)
