"""The station's engine: watch the recordings tree, assess live and after each episode, store."""
