"""Procedural naturalistic scenario synthesis: the embedded default data set (DESIGN.md, paper Sec. 5).

Entry point: `generate.synthesize(n, seed)` / `generate.iter_synthesize(SynthConfig, workers)`.
Pipeline: `families/` build a road `network.Network` (lanes, routes, signals, spawn sources) from
`paths` primitives; `tables` compiles it; `spawn` lays out agents (`agents` populations) and every
random draw; `traffic` simulates at 10 Hz (`following`, `idm`, `conflicts`, `mobil`, `signals`),
many scenarios at once (`batch`); `record` writes the Scenario; `splits` and `gallery` serve the CLI.
Nothing here does I/O except `gallery.main`, which renders PNGs where it is told.
"""
