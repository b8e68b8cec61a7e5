"""Local models through Ollama: client, VLM semantic backend, LLM feedback writer.

- ``config``: :class:`~dqaf_tui.llm.config.OllamaSettings` (host, models, timeouts, options);
- ``client``: the ollama client wrapper (retries, structured answers, timings);
- ``health``: is the server up, are the models there, does the VLM take images;
- ``semantic``: :class:`~dqaf_tui.llm.semantic.VlmProgress` (``vlm:<model>``);
- ``feedback``: :class:`~dqaf_tui.llm.feedback.LlmFeedback` (``llm:<model>``);
- ``fallback``: ``with_fallback`` per stage, the fallback log;
- ``guard``: the episode deadline shared by both stages, the per-server circuit breaker;
- ``selection``: ``select_model_backends`` chooses the stages at start-up.

Nothing is imported here, so importing the package costs nothing.
"""
