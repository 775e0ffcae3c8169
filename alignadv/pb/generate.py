"""Generate the protobuf Python code from proto/alignadv.proto with grpcio-tools.

`python -m alignadv.pb.generate [OUT_DIR]` (`make proto`) writes alignadv_pb2.py and alignadv_pb2.pyi
(default: this package). The generated files are committed; tests/unit/wire/test_proto_drift.py
regenerates them into a temporary folder and fails if they differ from the committed ones. A
developer tool: nothing at run time imports it, and it must never import anything but `alignadv.errors`.
"""

from __future__ import annotations

import sys
from pathlib import Path

from alignadv.errors import AlignADVError

PROTO_DIR = Path(__file__).resolve().parents[2] / "proto"
PROTO_FILE = PROTO_DIR / "alignadv.proto"
PB_DIR = Path(__file__).resolve().parent


def generate(out_dir: Path = PB_DIR) -> list[Path]:
    """Run protoc; returns the written files."""
    from grpc_tools import protoc  # dev dependency, only needed to regenerate

    out_dir.mkdir(parents=True, exist_ok=True)
    args = ["protoc", f"-I{PROTO_DIR}", f"--python_out={out_dir}", f"--pyi_out={out_dir}", str(PROTO_FILE)]
    if protoc.main(args) != 0:
        raise AlignADVError(f"protoc failed on {PROTO_FILE}")
    return [out_dir / "alignadv_pb2.py", out_dir / "alignadv_pb2.pyi"]


if __name__ == "__main__":
    for path in generate(Path(sys.argv[1]) if len(sys.argv) > 1 else PB_DIR):
        print(path)
