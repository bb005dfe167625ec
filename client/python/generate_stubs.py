#!/usr/bin/env python3
"""Generates the fmpc.v1 message and gRPC stubs of the Python client with protoc.

    python3 generate_stubs.py --proto-dir ../../proto --out DIR

writes DIR/fmpc/v1/__init__.py and, per proto/fmpc/v1/NAME.proto, NAME_pb2.py, NAME_pb2.pyi
and NAME_pb2_grpc.py. DIR/fmpc gets no __init__.py: the package's own fmpc/__init__.py (in
client/python) extends its path, so PYTHONPATH=DIR:client/python imports both halves.

Needs protoc and grpc_python_plugin (Debian: protobuf-compiler, protobuf-compiler-grpc), not
grpcio-tools. Used by setup.py (build_py) and client/python/CMakeLists.txt.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
from pathlib import Path

PACKAGE = Path("fmpc") / "v1"
_DEFAULT_PROTO_DIR = Path(__file__).resolve().parent.parent.parent / "proto"


def find_tool(name: str, env: str, given: str | None = None) -> str:
    """The path of `name`: `given`, else $`env`, else the PATH, else /usr/bin."""
    if given:
        if not os.access(given, os.X_OK):
            raise FileNotFoundError(f"{name}: '{given}' is not an executable")
        return given
    for candidate in (os.environ.get(env), shutil.which(name), f"/usr/bin/{name}"):
        if candidate and os.access(candidate, os.X_OK):
            return candidate
    raise FileNotFoundError(
        f"{name} not found (set ${env} or install "
        f"{'protobuf-compiler' if name == 'protoc' else 'protobuf-compiler-grpc'})")


def proto_files(proto_dir: Path) -> list[Path]:
    """The fmpc/v1 .proto files under `proto_dir`, relative to it, sorted."""
    files = sorted(p.relative_to(proto_dir) for p in (proto_dir / PACKAGE).glob("*.proto"))
    if not files:
        raise FileNotFoundError(f"--proto-dir: no {PACKAGE}/*.proto under '{proto_dir}'")
    return files


def expected_outputs(proto_dir: Path, out_dir: Path) -> list[Path]:
    """The files generate() writes: OUT/fmpc/v1/__init__.py first, then per proto NAME_pb2.py,
    NAME_pb2.pyi and NAME_pb2_grpc.py."""
    outputs = [out_dir / PACKAGE / "__init__.py"]
    for proto in proto_files(proto_dir.resolve()):
        stem = out_dir / proto.with_suffix("")
        outputs += [Path(f"{stem}_pb2.py"), Path(f"{stem}_pb2.pyi"), Path(f"{stem}_pb2_grpc.py")]
    return outputs


def generate(proto_dir: Path, out_dir: Path, protoc: str | None = None,
             grpc_plugin: str | None = None) -> list[Path]:
    """Runs protoc over every fmpc/v1 proto; returns the files written under `out_dir`."""
    proto_dir = proto_dir.resolve()
    protos = proto_files(proto_dir)
    protoc = find_tool("protoc", "PROTOC", protoc)
    grpc_plugin = find_tool("grpc_python_plugin", "GRPC_PYTHON_PLUGIN", grpc_plugin)
    (out_dir / PACKAGE).mkdir(parents=True, exist_ok=True)
    command = [protoc, f"--proto_path={proto_dir}", f"--python_out={out_dir}",
               f"--pyi_out={out_dir}", f"--grpc_python_out={out_dir}",
               f"--plugin=protoc-gen-grpc_python={grpc_plugin}", *map(str, protos)]
    result = subprocess.run(command, capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"protoc failed (exit {result.returncode}): {result.stderr.strip()}")
    outputs = expected_outputs(proto_dir, out_dir)
    outputs[0].write_text('"""Generated fmpc.v1 messages and gRPC stubs (generate_stubs.py)."""\n')
    missing = [str(p) for p in outputs if not p.is_file()]
    if missing:
        raise RuntimeError(f"protoc did not write {', '.join(missing)}")
    return outputs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--proto-dir", type=Path, default=_DEFAULT_PROTO_DIR,
                        help="directory holding fmpc/v1/*.proto (default: %(default)s)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output root; the stubs land in OUT/fmpc/v1")
    parser.add_argument("--protoc", help="protoc binary (default: $PROTOC or the PATH)")
    parser.add_argument("--grpc-plugin",
                        help="grpc_python_plugin (default: $GRPC_PYTHON_PLUGIN or the PATH)")
    args = parser.parse_args(argv)
    try:
        generate(args.proto_dir, args.out, args.protoc, args.grpc_plugin)
    except (OSError, RuntimeError) as error:
        print(f"generate_stubs.py: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
