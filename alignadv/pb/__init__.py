"""Generated protobuf code of `proto/alignadv.proto` (`alignadv_pb2`), committed and drift-checked.

A leaf: it imports only `google.protobuf` and must never import anything of `alignadv`; never edit
`alignadv_pb2.py` / `.pyi` by hand: `make proto` (`python -m alignadv.pb.generate`) regenerates them,
and tests/unit/wire/test_proto_drift.py fails when they are stale. Core types convert to and from
these messages in one place, `alignadv.scenario.codec`.
"""
