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
