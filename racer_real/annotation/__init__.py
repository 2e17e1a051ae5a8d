"""Language labels for every step: offline templates (default) or an OpenAI-compatible LLM."""
