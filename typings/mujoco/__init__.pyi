# MuJoCo's Python API (MjModel, MjData, MjSpec, mj_* functions, mjt* enums) lives in pybind11
# extension modules that ship no type information, so pyright cannot see a single name of it
# (about 100 "not a known attribute of module" warnings). This stub keeps every name of the
# package and types it as Any; everything else stays checked.
from typing import Any

def __getattr__(name: str) -> Any: ...
