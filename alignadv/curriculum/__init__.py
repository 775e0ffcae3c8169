"""The capability-aligned curriculum (paper §4.4): the self-expanding scenario library, samplers, the trigger.

`library.ScenarioLibrary` is the interface (in-memory `MemoryLibrary` here; the Redis one in the services
issue); `samplers` holds the paper's sampling strategies over it (uniform, static, history, capability), each
also the gymnasium envs' reset hook (`sim.sampler.ScenarioSampler`). No service library is imported here.
"""
