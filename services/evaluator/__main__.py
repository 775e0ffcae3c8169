"""`python -m services.evaluator`: one evaluator worker process (see `services.evaluator.main`)."""

from services.evaluator.main import main

if __name__ == "__main__":
    raise SystemExit(main())
