"""The capability-aligned curriculum (paper §4.4): the self-expanding scenario library, samplers, the trigger.

`library.ScenarioLibrary` is the interface (in-memory `MemoryLibrary` here; the Redis one in the services
issue). No service library is imported at this package's import.
"""
