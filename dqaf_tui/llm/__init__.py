"""Local models through Ollama: client, VLM semantic backend, LLM feedback writer."""
