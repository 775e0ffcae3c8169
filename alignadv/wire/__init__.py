"""Process-boundary messages and their conversion to core types (the layer above the core packages).

Today it holds `wire.codec`, the Scenario / AdversarialVariant codec re-exported from
`alignadv.scenario.codec`; the services' request and response models land here. The generated
protobuf classes are `alignadv.pb`. The core packages (scenario, sim, expert, rl, ...) never import
this package; it may import them.
"""
