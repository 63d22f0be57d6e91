"""Fail fast before a litellm editor starts: a model litellm does not know, or a provider
whose API key is not set, is an error at once that says what to do -- not five retries
over half a minute ending in ``InternalServerError``.

Nothing here imports litellm (importing it takes seconds); the model table is litellm's
own offline cost map (``model_prices_and_context_window_backup.json``), read as JSON.
Set ``KINTSUGI_LITELLM_NO_PRECHECK=1`` to skip the check (a self-hosted deployment
configured through litellm's own environment variables, say).

A self-hosted OpenAI-compatible server (llama-cpp-python, vLLM, a litellm proxy) is named
with ``api_base`` (``kintsugi evolve --api-base URL``, or ``KINTSUGI_LITELLM_API_BASE``):
the request then never goes to the provider, so the provider's key is not required and the
model name after the provider prefix is the server's own (``openai/<alias>``); the prefix
must still be one litellm routes. Without ``api_base`` nothing changes.
"""

from __future__ import annotations

import difflib
import functools
import importlib.util
import json
import os
from pathlib import Path

#: provider -> environment variables litellm reads its key from (any one is enough)
PROVIDER_KEYS: dict[str, tuple[str, ...]] = {
    "openai": ("OPENAI_API_KEY",),
    "text-completion-openai": ("OPENAI_API_KEY",),
    "anthropic": ("ANTHROPIC_API_KEY",),
    "gemini": ("GEMINI_API_KEY", "GOOGLE_API_KEY"),
    "mistral": ("MISTRAL_API_KEY",),
    "groq": ("GROQ_API_KEY",),
    "deepseek": ("DEEPSEEK_API_KEY",),
    "together_ai": ("TOGETHERAI_API_KEY", "TOGETHER_API_KEY"),
    "openrouter": ("OPENROUTER_API_KEY", "OR_API_KEY"),
    "cohere": ("COHERE_API_KEY",),
    "cohere_chat": ("COHERE_API_KEY",),
    "xai": ("XAI_API_KEY",),
    "fireworks_ai": ("FIREWORKS_AI_API_KEY", "FIREWORKS_API_KEY"),
    "deepinfra": ("DEEPINFRA_API_KEY",),
    "perplexity": ("PERPLEXITYAI_API_KEY", "PERPLEXITY_API_KEY"),
    "azure": ("AZURE_API_KEY", "AZURE_OPENAI_API_KEY"),
}
#: providers that need no key (local servers) or authenticate another way (cloud SDKs)
NO_KEY = {"ollama", "ollama_chat", "vllm", "hosted_vllm", "lm_studio", "llamafile", "bedrock", "bedrock_converse", "vertex_ai", "sagemaker", "huggingface", "custom_openai"}


class CredentialError(Exception):
    """Raised with a message that names what to set; the editor wraps it in its own error."""


@functools.lru_cache(maxsize=1)
def model_table() -> dict[str, dict]:
    spec = importlib.util.find_spec("litellm")
    if spec is None or not spec.submodule_search_locations:
        raise CredentialError("litellm is not installed: pip install -e '.[harness]' (or pip install litellm)")
    path = Path(list(spec.submodule_search_locations)[0]) / "model_prices_and_context_window_backup.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return {}
    return {k: v for k, v in data.items() if isinstance(v, dict) and k != "sample_spec"}


def provider_of(model: str) -> str | None:
    """The provider litellm would route ``model`` to, or None when it would not know."""
    table = model_table()
    entry = table.get(model)
    if entry is not None and entry.get("litellm_provider"):
        return str(entry["litellm_provider"])
    head, sep, rest = model.partition("/")
    if sep and (head in PROVIDER_KEYS or head in NO_KEY or any(str(v.get("litellm_provider")) == head for v in table.values())):
        return head
    return None


def check(model: str, environ=None, api_base: str | None = None) -> str:
    """The provider of ``model``; raises :class:`CredentialError` when the model is unknown
    or its provider's key is not set. With ``api_base`` (a self-hosted server) only the
    provider prefix is checked."""
    env = os.environ if environ is None else environ
    if env.get("KINTSUGI_LITELLM_NO_PRECHECK"):
        return "unchecked"
    table = model_table()
    if not table:  # no offline table to check against: let litellm decide
        return "unchecked"
    provider = provider_of(model)
    if provider is None:
        close = difflib.get_close_matches(model, list(table), n=3, cutoff=0.75)
        hint = f" (did you mean: {', '.join(close)}?)" if close else ""
        raise CredentialError(
            f"litellm does not know the model {model!r}{hint}; give a known model (e.g. gpt-4o, "
            "claude-sonnet-4-5, gemini/gemini-2.5-pro) or a provider prefix (ollama/llama3, openrouter/...); "
            "KINTSUGI_LITELLM_NO_PRECHECK=1 skips this check"
        )
    if api_base:  # the server named there answers, not the provider: no provider key, any model name
        return provider
    bare = model.partition("/")[2] if "/" in model and model not in table else model
    if provider in PROVIDER_KEYS and model not in table and bare not in table and f"{provider}/{bare}" not in table:
        close = difflib.get_close_matches(bare, [k.partition("/")[2] if "/" in k else k for k, v in table.items() if v.get("litellm_provider") == provider], n=3, cutoff=0.75)
        if close:
            raise CredentialError(f"{provider} has no model {bare!r} in litellm's table (did you mean: {', '.join(dict.fromkeys(close))}?); KINTSUGI_LITELLM_NO_PRECHECK=1 skips this check")
    keys = PROVIDER_KEYS.get(provider)
    if keys and not any(env.get(k) for k in keys):
        names = " or ".join(keys)
        raise CredentialError(f"the model {model} needs an API key for {provider}: set {names} (for example `export {keys[0]}=...`) and run again")
    if provider == "azure" and not (env.get("AZURE_API_BASE") or env.get("AZURE_OPENAI_ENDPOINT")):
        raise CredentialError("the azure provider needs AZURE_API_BASE (the deployment's endpoint) as well as AZURE_API_KEY")
    return provider


#: exceptions (by class name) that a retry cannot fix
PERMANENT = {"AuthenticationError", "PermissionDeniedError", "NotFoundError", "BadRequestError", "UnsupportedParamsError", "ContextWindowExceededError", "ContentPolicyViolationError"}


def permanent(e: Exception) -> bool:
    return any(c.__name__ in PERMANENT for c in type(e).__mro__)
