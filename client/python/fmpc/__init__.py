"""Python client of fmpc-server (the fmpc.v1 gRPC API). Start with `fmpc.Client`.

The generated messages and stubs are the subpackage `fmpc.v1` (common_pb2, historian_pb2,
models_pb2, control_pb2 and their *_pb2_grpc); `pip install` generates them, and so does
`generate_stubs.py --out DIR` for use from a build tree (PYTHONPATH=DIR:client/python).
"""
from pkgutil import extend_path

# fmpc.v1 may live in another directory on sys.path (the build tree's stubs): every fmpc
# directory on sys.path is searched, in sys.path order, so PYTHONPATH=STUBS:client/python takes
# STUBS/fmpc/v1 even if an editable install left stubs in client/python/fmpc/v1.
_portions = extend_path([], __name__)
__path__ = _portions + [p for p in __path__ if p not in _portions]
del _portions

from fmpc.client import DEFAULT_SERVER, Client, FmpcError, values_by_tag  # noqa: E402

__version__ = "0.1.0"
__all__ = ["Client", "FmpcError", "values_by_tag", "DEFAULT_SERVER"]
