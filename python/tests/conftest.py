import pathlib
import sys

# The worked examples are imported by the tests as they are run by hand.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / "examples"))
