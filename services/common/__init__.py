"""What the services share: settings, the FastAPI app factory, HTTP clients, the evaluator-pool protocol."""
