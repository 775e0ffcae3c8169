"""Wire formats: protobuf messages of proto/alignadv.proto and their conversion to core types."""
