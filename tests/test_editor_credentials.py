"""The litellm editor fails at once, offline, on a missing API key or an unknown model."""

import socket
import time
from pathlib import Path

import pytest

from kintsugi.cli import main
from kintsugi.harness.credentials import check, CredentialError, permanent
from kintsugi.harness.editors import EditorError, make_editor

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("OPENAI_API_KEY", "ANTHROPIC_API_KEY", "GEMINI_API_KEY", "GOOGLE_API_KEY", "KINTSUGI_LITELLM_NO_PRECHECK")


@pytest.fixture
def offline(monkeypatch):
    for k in KEYS:
        monkeypatch.delenv(k, raising=False)

    def refuse(*a, **k):
        raise AssertionError("the credential check must not touch the network")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)


def test_missing_key_fails_at_once_and_names_the_variable(offline):
    t0 = time.perf_counter()
    with pytest.raises(EditorError, match="set OPENAI_API_KEY"):
        make_editor("litellm:gpt-4o")
    assert time.perf_counter() - t0 < 2.0


def test_missing_key_through_the_cli_within_two_seconds(offline, capsys, tmp_path):
    t0 = time.perf_counter()
    rc = main(["evolve", "--domain", "kitchen", "--kb", str(ROOT / "kb" / "examples" / "kitchen_scaffold.kb"), "--editor", "litellm:gpt-4o", "--focus", "dev", "--protect", "heldout", "--run-dir", str(tmp_path / "r")])
    took = time.perf_counter() - t0
    assert rc != 0 and took < 2.0, took
    assert "OPENAI_API_KEY" in capsys.readouterr().err


@pytest.mark.parametrize(
    "model, message",
    [
        ("gpt-4oo", "did you mean: gpt-4o"),
        ("claude-sonet-4-5", "did you mean: claude-sonnet-4-5"),
        ("foo/bar", "litellm does not know the model 'foo/bar'"),
        ("claude-sonnet-4-5", "set ANTHROPIC_API_KEY"),
        ("gemini/gemini-2.5-pro", "set GEMINI_API_KEY or GOOGLE_API_KEY"),
    ],
)
def test_unknown_models_and_other_providers(offline, model, message):
    with pytest.raises(EditorError, match=message.replace("(", r"\(")):
        make_editor(f"litellm:{model}")


def test_a_set_key_or_a_local_provider_passes(offline, monkeypatch):
    assert check("ollama/llama3") == "ollama"
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    assert check("gpt-4o") == "openai" and check("openai/gpt-4o") == "openai"
    monkeypatch.delenv("OPENAI_API_KEY")
    monkeypatch.setenv("KINTSUGI_LITELLM_NO_PRECHECK", "1")
    assert check("anything-at-all") == "unchecked"
    with pytest.raises(CredentialError):
        check("gpt-4o", environ={})


def test_mock_editor_needs_no_key(offline, tmp_path):
    p = tmp_path / "turns.jsonl"
    p.write_text('{"content": "hello"}\n')
    assert make_editor(f"mock:{p}").name == "mock"


def test_permanent_errors_are_not_retried():
    class AuthenticationError(Exception):
        pass

    class Sub(AuthenticationError):
        pass

    class InternalServerError(Exception):
        pass

    assert permanent(Sub("bad key")) and not permanent(InternalServerError("503"))


def test_api_base_needs_no_provider_key_and_sends_none(offline, monkeypatch):
    # without an API base the OpenAI key is still required ...
    with pytest.raises(EditorError, match="set OPENAI_API_KEY"):
        make_editor("litellm:openai/gemma-3-270m")
    # ... an unknown provider still fails with one ...
    with pytest.raises(EditorError, match="does not know the model 'foo/bar'"):
        make_editor("litellm:foo/bar", api_base="http://127.0.0.1:9/v1")
    # ... and a self-hosted server needs no key; the provider's key is never sent to it
    monkeypatch.setenv("KINTSUGI_LITELLM_API_BASE", "http://127.0.0.1:9/v1")
    editor = make_editor("litellm:openai/gemma-3-270m", timeout=3, max_turns=2)
    assert (editor.api_base, editor.timeout, editor.max_turns) == ("http://127.0.0.1:9/v1", 3, 2)
    import litellm

    seen = {}

    def capture(**kw):
        seen.update(kw)
        return litellm.ModelResponse(choices=[{"message": {"role": "assistant", "content": "hi"}}])

    monkeypatch.setattr(litellm, "completion", capture)
    monkeypatch.setenv("OPENAI_API_KEY", "sk-real-key-must-not-leave")
    editor._complete([{"role": "user", "content": "hi"}])
    assert seen["api_base"] == "http://127.0.0.1:9/v1" and seen["api_key"] == "no-key" and seen["tool_choice"] == "auto"
    monkeypatch.setenv("KINTSUGI_LITELLM_API_KEY", "server-key")
    editor._complete([{"role": "user", "content": "hi"}])
    assert seen["api_key"] == "server-key"
    assert editor.calls[-1]["priced"] is False and editor.calls[-1]["cost_usd"] == 0.0  # litellm has no price for it
    with pytest.raises(EditorError, match="timeout must be positive"):
        make_editor("litellm:openai/x", timeout=0)


def test_evolve_cli_api_base_and_an_editor_failure(monkeypatch, capsys, tmp_path):
    # --api-base waives the key check; the server refuses the request (a permanent error, not
    # retried): the run stops with exit 1, the message says why, and the run is written
    import json

    import litellm

    for k in KEYS:
        monkeypatch.delenv(k, raising=False)
    seen = []

    def refuse(**kw):
        seen.append(kw)
        raise litellm.exceptions.BadRequestError(message="Requested tokens exceed context window", model=kw["model"], llm_provider="openai")

    monkeypatch.setattr(litellm, "completion", refuse)
    rc = main(["evolve", "--domain", "kitchen", "--kb", str(ROOT / "kb" / "examples" / "kitchen_scaffold.kb"), "--editor", "litellm:openai/gemma-3-270m",
               "--api-base", "http://127.0.0.1:9/v1", "--llm-timeout", "2", "--max-turns", "3", "--focus", "smoke", "--protect", "seed:6-8", "--smoke", "1",
               "--rounds", "2", "--run-dir", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert rc == 1 and "OPENAI_API_KEY" not in err
    assert "round 1: the editor failed" in err and "exceed context window" in err
    assert len(seen) == 1 and seen[0]["timeout"] == 2 and seen[0]["api_base"] == "http://127.0.0.1:9/v1"
    man = json.loads((tmp_path / "r" / "manifest.json").read_text())
    assert man["editor_error"]["round"] == 1 and man["editor_accounting"]["calls"] == 0
    assert (tmp_path / "r" / "rounds.jsonl").read_text() == ""


def test_local_server_without_the_extra_says_what_to_install(monkeypatch, capsys):
    from kintsugi.harness import local_model

    monkeypatch.setattr(local_model, "missing_modules", lambda: ["llama_cpp", "uvicorn"])
    with pytest.raises(local_model.LocalModelError, match=r"needs llama_cpp, uvicorn: pip install -e '\.\[llm-local\]'"):
        local_model.LocalServer().start()
    assert local_model.main([]) == 1 and "llm-local" in capsys.readouterr().err
