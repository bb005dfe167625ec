"""setuptools hooks (the metadata is in pyproject.toml): build_py also writes the generated fmpc.v1
stubs (generate_stubs.py: protoc + grpc_python_plugin, no grpcio-tools), and sdist carries the
.proto files so that a wheel can be built from it.

The protos are looked up in $FMPC_PROTO_DIR, then ./proto (an sdist), then ../../proto (the
checkout).
"""
import os
import shutil
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import generate_stubs  # noqa: E402


def proto_dir() -> Path:
    """The directory holding fmpc/v1/*.proto."""
    candidates = [os.environ.get("FMPC_PROTO_DIR"), HERE / "proto", HERE.parent.parent / "proto"]
    for candidate in candidates:
        if candidate and list((Path(candidate) / generate_stubs.PACKAGE).glob("*.proto")):
            return Path(candidate)
    raise FileNotFoundError(
        "fmpc: no fmpc/v1/*.proto in $FMPC_PROTO_DIR, ./proto or ../../proto; "
        "build from the fractal-mpc checkout or set FMPC_PROTO_DIR")


class BuildPyWithStubs(build_py):
    """build_py, then the fmpc.v1 stubs into the build directory (the source tree when
    editable, where the editable install finds the package)."""

    def _stub_root(self) -> Path:
        return HERE if getattr(self, "editable_mode", False) else Path(self.build_lib)

    def run(self) -> None:
        super().run()
        generate_stubs.generate(proto_dir(), self._stub_root())

    def get_outputs(self, include_bytecode: bool = True) -> list:
        stubs = generate_stubs.expected_outputs(proto_dir(), self._stub_root())
        return list(super().get_outputs(include_bytecode)) + [str(p) for p in stubs]


class SdistWithProtos(sdist):
    """sdist that also carries proto/fmpc/v1/*.proto."""

    def make_release_tree(self, base_dir: str, files: list) -> None:
        super().make_release_tree(base_dir, files)
        source = proto_dir() / generate_stubs.PACKAGE
        target = Path(base_dir) / "proto" / generate_stubs.PACKAGE
        target.mkdir(parents=True, exist_ok=True)
        for proto in sorted(source.glob("*.proto")):
            shutil.copy2(proto, target / proto.name)


setup(packages=["fmpc"], package_data={"fmpc": ["py.typed"]},
      cmdclass={"build_py": BuildPyWithStubs, "sdist": SdistWithProtos})
