"""The evaluator service (see services/__init__.py): worker processes of the `evaluators` consumer group that
run the experts' batched verdicts on evaluator-pool jobs. `python -m services.evaluator --name w1`; the protocol
and the client are `services.common.eval_pool`; nothing runs at import."""
