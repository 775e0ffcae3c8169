"""AlignADV's services: thin process shells over the core (`alignadv/`), talking over HTTP and Redis.

One folder per service (generator, predictor, evaluator, coordinator, learner), independent of each other
(an import-linter contract); what they share (settings, the FastAPI app factory and its error mapping,
HTTP clients with timeouts and retries, the evaluator pool's stream protocol) is `services.common`.
Every algorithm stays in `alignadv/`; `alignadv` never imports this package (it starts the services as
processes: `alignadv up`).
"""
